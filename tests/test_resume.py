"""Checkpoint and resume (issue 15): every process of a run killed with kill -9 mid-run, then
`ditch resume RUN_DIR`, gives the same trajectory as the run never interrupted, bit for bit,
with a rotor model that has memory; the log segments read as one; the previous checkpoint stays
until the next one is complete; bad resumes get exit 2 and a message."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from services.assemble import checkpoint
from services.cli import main
from services.cosim.launcher import launch
from services.logs.info import info
from services.logs.read import records
from services.scene.model import CheckpointConfig

ROOT = Path(__file__).parents[1]

# A rotor model with memory: its thrust spools up call by call, so a resume that forgot its
# state (or restored it wrongly) changes the trajectory.
SPOOL = '''
import numpy as np

class Spool:
    def initialise(self, params):
        self.calls, self.history = 0, np.zeros(3)

    def step(self, t, dt, state, env):
        self.calls += 1
        self.history = np.roll(self.history, 1)
        self.history[0] = t
        return (0.0, 0.0, env.weight * min(0.6, 0.002 * self.calls)), (0.0, 0.0, 0.0)

    def save_state(self):
        return {"calls": self.calls, "history": self.history}

    def restore_state(self, s):
        self.calls, self.history = s["calls"], s["history"]
        assert isinstance(self.history, np.ndarray)
'''


# probes of every kind, every 7 steps (so that some samples fall between checkpoints)
PROBES = """
[probes]
every = 7
[[probes.pressure]]
name = "floor"
position = [7.0, 2.0]
[[probes.pressure]]
name = "keel"
body = 0
position = [0.0, -5.0]
[[probes.gauge]]
name = "left"
position = [5.0]
[[probes.section]]
name = "left half"
body = 0
axis = "x"
min = -5.0
max = 0.0
"""


@pytest.fixture
def spool_scene(tmp_path):
    (tmp_path / "spool_rotor.py").write_text(SPOOL)
    src = (ROOT / "services" / "scene" / "scenes" / "floating-cube-2d.toml").read_text()
    f = tmp_path / "spool.toml"
    f.write_text(src.replace('name = "floating-cube-2d"', 'name = "spool"')
                 + '\n[rotor]\nmodel = "spool_rotor:Spool"\n\n[checkpoint]\nevery_steps = 100\n'
                 + PROBES)
    return f


def _env(tmp_path):
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), str(tmp_path)]))


def _step_channels(run_dir):
    recs, _ = records(run_dir)
    out = {}
    for suffix in ("/body/state", "/sph/loads", "/rotor/loads", "/sph/monitors", "/sph/particles",
                   "/sph/pressure_probes", "/sph/wave_gauges", "/sph/section_loads"):
        rs = [r for r in recs if r.topic.endswith(suffix)]
        out[suffix] = ([r.sequence for r in rs], [r.msg for r in rs])
    return out


def _same(a, b):
    """Messages equal field by field, ignoring the checkpoint flag (a resumed segment's first
    state is not itself a new checkpoint)."""
    for m in (a, b):
        if hasattr(m, "checkpoint"):
            m.checkpoint = False
    return a.SerializeToString() == b.SerializeToString()


def test_kill_9_of_every_process_then_resume_equals_the_run_never_interrupted(tmp_path, spool_scene):
    env = _env(tmp_path)
    sets = {"sph.dp": 1.0, "time.end": 6.0}
    args = [f"--set=sph.dp={sets['sph.dp']}", f"--set=time.end={sets['time.end']}"]
    # the uninterrupted run
    ref = subprocess.run([sys.executable, "-m", "services.cli", "run", str(spool_scene), *args,
                          "--out", str(tmp_path / "ref")], env=env, capture_output=True, text=True,
                         timeout=300)
    assert ref.returncode == 0, ref.stderr
    # the same run, killed with kill -9 (launcher and services) once it has committed its
    # second checkpoint (the log flushed past it)
    p = subprocess.Popen([sys.executable, "-m", "services.cli", "run", str(spool_scene), *args,
                          "--out", str(tmp_path / "cut")], env=env, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        t0 = time.monotonic()
        run_dir = None
        while time.monotonic() - t0 < 240:
            dirs = list((tmp_path / "cut").glob("spool-*"))
            if dirs and (checkpoint.committed(dirs[0], ["sph", "body", "rotor"]) or 0) >= 200:
                run_dir = dirs[0]
                break
            time.sleep(0.05)
        assert run_dir is not None, "no second checkpoint"
        pids = json.loads((run_dir / "pids.json").read_text())
    finally:
        os.killpg(p.pid, signal.SIGKILL)  # the launcher; its children die with it
        p.wait()
    for pid in pids.values():
        os.kill(pid, signal.SIGKILL) if _alive(pid) else None
    time.sleep(0.5)
    assert not any(_alive(pid) for pid in pids.values())
    recs, complete = records(run_dir / "run.mcap")
    assert not complete  # torn by the kill
    k = checkpoint.committed(run_dir, ["sph", "body", "rotor"])
    assert k >= 200
    res = subprocess.run([sys.executable, "-m", "services.cli", "resume", str(run_dir)], env=env,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert f"at step {k} " in res.stdout and (run_dir / "run.resume1.mcap").is_file()
    a = _step_channels(next((tmp_path / "ref").glob("spool-*")))
    b = _step_channels(run_dir)
    for suffix, (seq_a, msgs_a) in a.items():
        seq_b, msgs_b = b[suffix]
        assert seq_a, f"{suffix}: no messages"
        assert seq_a == seq_b, suffix  # every step once, in order, across the segments
        bad = [s for s, x, y in zip(seq_a, msgs_a, msgs_b) if not _same(x, y)]
        assert not bad, f"{suffix}: differs at steps {bad[:5]}"
    assert len(a["/body/state"][0]) > k + 500  # the resumed part is a real part of the run
    text = info(run_dir)
    assert "segments  2" in text and f"resumed at step {k}" in text


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except OSError:
        return False


def test_the_previous_checkpoint_stays_until_the_next_is_complete(tmp_path):
    comps = ["sph", "body"]
    for c in comps:
        checkpoint.save(tmp_path, 100, c, {"a": np.arange(3.0)}, {"t": 0.1})
    checkpoint.save(tmp_path, 200, "sph", {"a": np.arange(3.0)}, {"t": 0.2})
    assert checkpoint.commit(tmp_path, comps) == 100
    assert checkpoint.committed(tmp_path, comps) == 100
    assert (checkpoint.step_dir(tmp_path, 100) / "body.npz").is_file()
    checkpoint.save(tmp_path, 200, "body", {"a": np.arange(3.0)}, {"t": 0.2})
    # complete, but the log is on disk only to step 150: not yet
    assert checkpoint.commit(tmp_path, comps, 100, upto=150) == 100
    assert checkpoint.step_dir(tmp_path, 100).exists()
    assert checkpoint.commit(tmp_path, comps, 100, upto=200) == 200
    assert not checkpoint.step_dir(tmp_path, 100).exists()
    latest = json.loads((tmp_path / "checkpoint" / "latest.json").read_text())
    assert latest["step"] == 200 and latest["sim_time"] == 0.2
    arrays, got = checkpoint.load(tmp_path, 200, "body")
    assert got["t"] == 0.2 and np.array_equal(arrays["a"], np.arange(3.0))
    assert not list((tmp_path / "checkpoint").rglob(".*.tmp"))  # no half-written file left


def test_commit_waits_for_the_frames_sent_before_the_cut(tmp_path):
    comps = ["sph"]
    checkpoint.save(tmp_path, 100, "sph", {}, {"t": 0.1, "frames_sent_segment": 7})
    assert checkpoint.commit(tmp_path, comps, None, upto=500, frames=6) is None
    assert checkpoint.commit(tmp_path, comps, None, upto=500, frames=7) == 100


def test_sets_newer_than_the_resume_step_are_discarded(tmp_path):
    for k in (100, 200, 300):
        checkpoint.save(tmp_path, k, "sph", {}, {"t": k / 1000})
    checkpoint.discard_after(tmp_path, 200)
    assert checkpoint.complete_steps(tmp_path, ["sph"]) == [100, 200]


def _segment(path, steps, resume_step=None):
    """A small log segment of body states (the recorder's writer)."""
    import schemas
    from services.cosim.recorder import McapLog
    meta = {"run_id": "rseg"} | ({"resume.step": resume_step} if resume_step is not None else {})
    log = McapLog(path, meta)
    for k in steps:
        log.write("ditch/rseg/body/state", schemas.encode(schemas.BodyState(step=k, sim_time=k)),
                  k, k, schemas.BodyState)
    log.close()


def test_segments_join_at_the_earliest_later_start_and_an_empty_one_cuts_nothing(tmp_path):
    _segment(tmp_path / "run.mcap", range(0, 40))
    _segment(tmp_path / "run.resume1.mcap", range(30, 60), resume_step=30)
    (tmp_path / "run.resume2.mcap").write_bytes(b"")   # killed before its header was on disk
    _segment(tmp_path / "run.resume3.mcap", range(50, 70), resume_step=50)
    recs, complete = records(tmp_path)
    steps = [r.msg.step for r in recs if r.topic.endswith("/body/state")]
    assert steps == list(range(70)) and complete
    _segment(tmp_path / "run.resume4.mcap", range(20, 25), resume_step=20)  # went back to 20
    steps = [r.msg.step for r in records(tmp_path / "run.mcap")[0]]
    assert steps == list(range(25))


def test_a_torn_checkpoint_file_is_reported_not_loaded(tmp_path):
    checkpoint.save(tmp_path, 10, "sph", {"a": np.arange(3.0)}, {"t": 0.1})
    f = checkpoint.step_dir(tmp_path, 10) / "sph.npz"
    f.write_bytes(f.read_bytes()[:50])
    with pytest.raises(checkpoint.CheckpointError, match="sph.npz"):
        checkpoint.load(tmp_path, 10, "sph")


def test_the_schedule_by_steps_and_by_wall_time(monkeypatch):
    s = checkpoint.Schedule(CheckpointConfig(every_steps=50, every_minutes=0))
    assert [k for k in range(1, 160) if s.due(k) and not s.taken()] == [50, 100, 150]
    r = checkpoint.Schedule(CheckpointConfig(every_steps=50, every_minutes=0), start_step=100)
    assert not r.due(100) and r.due(150)  # never the step it resumed from
    clock = [1000.0]
    monkeypatch.setattr(checkpoint.time, "monotonic", lambda: clock[0])
    w = checkpoint.Schedule(CheckpointConfig(every_steps=0, every_minutes=2))
    assert not w.due(5)
    clock[0] += 121
    assert w.due(6) and w.due(6)  # decided once, asked again by the other party
    w.taken()
    assert not w.due(7)
    # with a body the cut is decided a step ahead and told it: the clock passing its mark
    # between that decision and the save must not make the fluid save alone
    a = checkpoint.Schedule(CheckpointConfig(every_steps=0, every_minutes=1))
    assert not a.due(11)            # RemoteBody.advance: step 11 is no cut
    clock[0] += 61
    assert not a.cut_now(11, decided_ahead=True)   # so the save at 11 does not happen
    assert a.cut_now(12, decided_ahead=False) and a.pending == 12  # (fluid alone: decide now)


def test_a_bad_resume_is_exit_2_naming_the_problem(tmp_path, capsys):
    assert main(["resume", str(tmp_path / "nope")]) == 2
    assert "no such run folder" in capsys.readouterr().err
    res = launch("floating-cube-2d", {"sph.dp": 1.0, "time.end": 0.05,
                                      "checkpoint.every_minutes": 0}, out_dir=str(tmp_path),
                 quiet=True)
    assert res.ok, res.message
    data = res.log.read_bytes()  # as if it had been killed: a torn log, no checkpoint taken
    res.log.write_bytes(data[:len(data) // 2])
    assert main(["resume", str(res.log.parent)]) == 2
    assert "no complete checkpoint" in capsys.readouterr().err
    assert main(["resume", str(tmp_path)]) == 2
    assert "not the folder of a run" in capsys.readouterr().err


def test_a_run_still_going_is_not_resumed(tmp_path, capsys):
    import threading
    box = {}
    th = threading.Thread(target=lambda: box.update(res=launch(
        "floating-cube-2d", {"sph.dp": 1.0, "time.end": 4.0, "checkpoint.every_steps": 50},
        out_dir=str(tmp_path), quiet=True)))
    th.start()
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 120 and not list(tmp_path.glob("*/checkpoint/latest.json")):
            time.sleep(0.05)
        run_dir = next(tmp_path.glob("*/checkpoint/latest.json")).parents[1]
        assert main(["resume", str(run_dir)]) == 2
        assert "the run is still going" in capsys.readouterr().err
    finally:
        th.join(300)
    assert box["res"].ok
    assert not (run_dir / "run.resume1.mcap").exists()
    assert main(["resume", str(run_dir)]) == 2  # and once it has finished, there is no more
    assert "the run finished" in capsys.readouterr().err
    (run_dir / "resume.lock").write_text(str(os.getpid()))  # another resume holds it
    assert main(["resume", str(run_dir)]) == 2


def test_a_fluid_only_run_resumes_to_the_same_state(tmp_path):
    """No body: the SPH service alone decides and saves; kill -9, resume, same particles."""
    env = _env(tmp_path)
    args = ["--set=sph.dp=0.1", "--set=time.end=3.0", "--set=checkpoint.every_steps=100",
            "--set=time.output_every=0.05"]
    ref = subprocess.run([sys.executable, "-m", "services.cli", "run", "dam-break-2d", *args,
                          "--out", str(tmp_path / "ref")], env=env, capture_output=True,
                         text=True, timeout=300)
    assert ref.returncode == 0, ref.stderr
    p = subprocess.Popen([sys.executable, "-m", "services.cli", "run", "dam-break-2d", *args,
                          "--out", str(tmp_path / "cut")], env=env, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        t0 = time.monotonic()
        run_dir = None
        while time.monotonic() - t0 < 240 and p.poll() is None:
            dirs = list((tmp_path / "cut").glob("dam-break-2d-*"))
            if dirs and (checkpoint.committed(dirs[0], ["sph"]) or 0) >= 200:
                run_dir = dirs[0]
                break
            time.sleep(0.05)
        assert run_dir is not None, "no committed checkpoint before the end"
    finally:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()
    time.sleep(0.5)
    res = subprocess.run([sys.executable, "-m", "services.cli", "resume", str(run_dir)], env=env,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    a = _step_channels(next((tmp_path / "ref").glob("dam-break-2d-*")))
    b = _step_channels(run_dir)
    for suffix in ("/sph/monitors", "/sph/particles"):
        (sa, ma), (sb, mb) = a[suffix], b[suffix]
        assert sa == sb and sa, suffix
        assert all(_same(x, y) for x, y in zip(ma, mb)), suffix
