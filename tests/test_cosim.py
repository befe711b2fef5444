"""The co-simulation stack end to end: real processes over real Zenoh, checked in the MCAP log
with a plain MCAP reader (no project code to decode)."""
import json
import os
import re
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import NonSeekingReader, make_reader
from mcap_protobuf.decoder import DecoderFactory

from services.cosim.launcher import launch, lowlatency
from services.scene import SceneError, load_scene
from services.assemble.run import build_run
from sph_engine.solver import advance


def read_log(path, indexed=True):
    """(topic -> [(sequence, log_time, decoded)], metadata) with only mcap + mcap-protobuf-support."""
    out, meta = {}, {}
    with open(path, "rb") as f:
        # a torn file (no footer) is read front to back, as mcap's docs advise
        reader = (make_reader if indexed else NonSeekingReader)(f, decoder_factories=[DecoderFactory()])
        it = reader.iter_decoded_messages(log_time_order=False) if not indexed else reader.iter_decoded_messages()
        try:
            for schema, channel, message, decoded in it:
                out.setdefault(channel.topic, []).append((message.sequence, message.log_time, decoded))
        except Exception:
            if indexed:  # a torn file (killed writer) ends in a partial record: stop there
                raise
        if indexed:
            for m in reader.iter_metadata():
                meta.update(m.metadata)
    return out, meta


def topic(log, name):
    return next(v for k, v in log.items() if k.endswith(name))


@pytest.mark.parametrize("low", ["1", "0"])  # the launcher's router low-latency, or ordinary
def test_end_to_end_every_step_once_in_order(tmp_path, monkeypatch, low):
    monkeypatch.setenv("DITCH_ZENOH_LOWLATENCY", low)
    res = launch("floating-cube-2d", {"sph.dp": 1.0, "time.end": 0.3}, out_dir=str(tmp_path), quiet=True)
    assert res.ok, res.message
    assert res.components == ["recorder", "sph", "body"]
    log, meta = read_log(res.log)
    states, loads = topic(log, "/body/state"), topic(log, "/sph/loads")
    n = res.progress["steps"]
    assert [s for s, _, _ in states] == list(range(n + 1))
    assert [m.step for _, _, m in states] == list(range(n + 1))
    assert [m.step for _, _, m in loads] == list(range(n))
    assert all(m.source == "sph" and m.dt > 0 for _, _, m in loads)
    t0 = states[0][1]
    assert all(abs((lt - t0) * 1e-9 - m.sim_time) < 1e-6 for _, lt, m in states)
    assert {"scene", "git_commit", "run_id", "version.numba"} <= set(meta)
    assert "floating-cube-2d" in meta["scene"]
    assert topic(log, "/sph/particles")  # Foxglove PointCloud frames
    assert all(k.startswith(f"ditch/{res.run_id}/") for k in log)
    # after the stop the recorder waited for each service's last message on both of its
    # sessions, not its whole grace; over one ordinary session it waits the grace out
    assert ended(res) == ("byes" if low == "1" else "grace")
    assert [m.command for _, _, m in topic(log, "/launcher/control")][-1] == "stop"


def ended(res) -> str:
    """How the recorder's drain after the stop ended (its last log line but one)."""
    text = (Path(res.log).parent / "recorder.log").read_text()
    return re.search(r'"ended": "([a-z ]+)"', text).group(1)


@pytest.mark.parametrize("method, integrator", [("dbc", "symplectic"), ("mdbc", "symplectic"),
                                                ("dbc", "verlet")])
def test_cosim_trajectory_equals_in_process(tmp_path, method, integrator):
    # through the water impact at t = 0.32 s; mDBC takes the body geometry over the link too;
    # a one-evaluation integrator exchanges the loads at n once per step, as the symplectic
    # scheme exchanges those at n+1/2
    over = {"sph.dp": 0.08, "time.end": 0.4, "boundary.method": method,
            "sph.integrator": integrator}
    run = build_run(load_scene("cube-drop-2d", over))
    advance(run, 0.4)
    ref = run.bodies[0].state
    res = launch("cube-drop-2d", over, out_dir=str(tmp_path), quiet=True)
    assert res.ok, res.message
    s = res.final_state
    x = np.array([s.position.x, s.position.y, s.position.z])
    v = np.array([s.velocity.x, s.velocity.y, s.velocity.z])
    assert s.step == run.step
    assert np.allclose(x, ref.x, rtol=1e-9, atol=0) and np.allclose(v, ref.v, rtol=1e-9, atol=1e-12)


def test_rotor_runs_only_when_the_scene_has_one(tmp_path):
    scene = rotor_scene(tmp_path, "cube-drop-2d", 0.5)
    over = {"sph.dp": 0.08, "time.end": 0.1}
    run = build_run(load_scene(scene, over))
    advance(run, 0.1)
    res = launch(scene, over, out_dir=str(tmp_path), quiet=True)
    assert res.ok, res.message
    assert res.components == ["recorder", "sph", "body", "rotor"]
    z = res.final_state.position.z
    assert z == pytest.approx(run.bodies[0].state.x[2], rel=1e-9)
    # half the weight carried: the free fall is at g/2
    t = res.final_state.sim_time
    assert z == pytest.approx(2.25 - 0.25 * 9.81 * t * t, abs=1e-9)
    log, _ = read_log(res.log)
    assert all(m.source == "rotor" for _, _, m in topic(log, "/rotor/loads"))
    assert ended(res) == ("byes" if lowlatency() else "grace")  # the rotor's bye too
    # where a step's time goes: each process's CPU per step, in the summary
    cpu = [line for line in res.message.splitlines() if line.startswith("cpu/step")]
    assert len(cpu) == 1, res.message
    for comp in ("recorder", "sph", "body", "rotor", "launcher and router"):
        assert re.search(rf"\b{comp} \d+\.\d{{3}}\b", cpu[0]), cpu[0]


def test_bad_scene_is_refused_before_any_process(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[tank]\nsize = [1.0, 1.0]\n")
    with pytest.raises(SceneError, match="fluid: missing"):
        launch(str(bad), out_dir=str(tmp_path / "out"), quiet=True)
    assert not (tmp_path / "out").exists()


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is not alive
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except OSError:
        return False


def rotor_scene(tmp_path, base="floating-cube-2d", fraction=0.3, model="constant-fraction",
                extra=""):
    """A built-in scene with a rotor added."""
    src = os.path.join(os.path.dirname(__file__), "..", "services", "scene", "scenes", f"{base}.toml")
    f = tmp_path / f"{base}-{model}.toml"
    f.write_text(open(src).read().replace(f'name = "{base}"', f'name = "{base}-rotor"')
                 + f'\n[rotor]\nmodel = "{model}"\nfraction = {fraction}\n{extra}')
    return str(f)


def _steps_on_disk(log_file) -> int:
    """Body states the recorder has flushed so far (the file is still being written)."""
    if not log_file.is_file():
        return 0
    try:
        log, _ = read_log(log_file, indexed=False)
    except Exception:
        return 0
    return len(next((v for k, v in log.items() if k.endswith("/body/state")), []))


def _run_and_hurt(tmp_path, victim, sig, deadline_s=10.0):
    out = tmp_path / victim
    box = {}
    scene = rotor_scene(tmp_path) if victim == "rotor" else "floating-cube-2d"
    th = threading.Thread(target=lambda: box.update(res=launch(
        scene, {"sph.dp": 1.0, "time.end": 30.0}, out_dir=str(out), quiet=True,
        deadline_s=deadline_s)))
    th.start()
    pids, hurt = None, False
    try:
        t_end = time.monotonic() + 60
        while time.monotonic() < t_end and pids is None:
            files = list(out.glob("*/pids.json"))
            if files:
                pids = json.loads(files[0].read_text())
            time.sleep(0.1)
        assert pids, "the launcher did not start its services"
        # well into the run: the recorder has flushed at least 20 body states. Start-up takes
        # 2 s on a quiet machine with a warm numba cache and minutes on a loaded one compiling
        # (the launcher allows 300 s for the first step), so a fixed wait would hit step 0.
        log_file = next(out.glob("*/pids.json")).with_name("run.mcap")  # the recorder makes it
        t_end = time.monotonic() + 300
        while time.monotonic() < t_end and _steps_on_disk(log_file) < 20 and th.is_alive():
            time.sleep(0.2)
        assert _steps_on_disk(log_file) >= 20, "the run did not reach step 20"
        os.kill(pids[victim], sig)
        hurt = True
        t_kill = time.monotonic()
        th.join(60)
        elapsed = time.monotonic() - t_kill
    finally:
        if not hurt and pids:  # the test failed before the kill: leave no run behind
            for pid in pids.values():
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            th.join(30)
    res = box["res"]
    return res, elapsed, pids


@pytest.mark.parametrize("victim", ["sph", "body", "recorder", "rotor"])
def test_kill_9_stops_the_run_naming_the_service(tmp_path, victim):
    res, elapsed, pids = _run_and_hurt(tmp_path, victim, signal.SIGKILL)
    assert not res.ok and res.failed == victim, res.message
    assert victim in res.message
    assert elapsed < 5.0
    assert not any(_alive(p) for p in pids.values())
    log, _ = read_log(res.log, indexed=victim != "recorder")
    steps = [m.step for _, _, m in topic(log, "/body/state")]
    assert steps == list(range(len(steps))) and len(steps) > 10


def test_hung_service_misses_the_deadline(tmp_path):
    res, elapsed, pids = _run_and_hurt(tmp_path, "body", signal.SIGSTOP, deadline_s=2.0)
    assert not res.ok and res.failed == "body" and "deadline" in res.message, res.message
    assert elapsed < 2.0 + 5.0
    assert not any(_alive(p) for p in pids.values())
    log, _ = read_log(res.log)
    steps = [m.step for _, _, m in topic(log, "/body/state")]
    assert steps == list(range(len(steps)))


def test_two_runs_at_once_do_not_meet(tmp_path):
    results = {}

    def one(name):
        results[name] = launch("floating-cube-2d", {"sph.dp": 1.0, "time.end": 0.2},
                               out_dir=str(tmp_path / name), quiet=True)

    ths = [threading.Thread(target=one, args=(n,)) for n in ("a", "b")]
    for t in ths:
        t.start()
    for t in ths:
        t.join(120)
    a, b = results["a"], results["b"]
    assert a.ok and b.ok and a.run_id != b.run_id
    for r in (a, b):
        log, _ = read_log(r.log)
        assert all(k.startswith(f"ditch/{r.run_id}/") for k in log)
        steps = [m.step for _, _, m in topic(log, "/body/state")]
        assert steps == list(range(r.progress["steps"] + 1))


def test_services_can_use_a_zenoh_router(tmp_path):
    """The multi-host layout: every process is a client of a router the user runs."""
    import zenoh
    from services.cosim import transport
    port = transport.free_port()
    router = zenoh.open(transport.config(listen=[transport.endpoint(port)], mode="router"))
    try:
        res = launch("floating-cube-2d", {"sph.dp": 1.0, "time.end": 0.1}, out_dir=str(tmp_path),
                     quiet=True, router=transport.endpoint(port))
    finally:
        router.close()
    assert res.ok, res.message
    log, _ = read_log(res.log)
    assert [m.step for _, _, m in topic(log, "/body/state")] == list(range(res.progress["steps"] + 1))


def test_every_session_scouts_nothing_and_a_router_waits_for_no_scouting():
    """Loopback only, explicit endpoints: multicast and gossip scouting off in every mode, and
    the launcher's router with Zenoh's scouting delay 0 (its default, 500 ms, made every
    router's open, so every run's start, half a second longer: benchmarks/startup.py). A peer
    keeps the default: its open waits up to that long for its connect endpoints."""
    from services.cosim import transport
    for mode in ("router", "peer", "client"):
        c = transport.config(listen=["tcp/127.0.0.1:1"], mode=mode)
        assert json.loads(c.get_json("scouting/multicast/enabled")) is False, mode
        assert json.loads(c.get_json("scouting/gossip/enabled")) is False, mode
    delay = {mode: json.loads(transport.config(listen=["tcp/127.0.0.1:1"], mode=mode)
                              .get_json("scouting/delay")) for mode in ("router", "peer")}
    assert delay == {"router": 0, "peer": None}
    c = transport.config(router="tcp/127.0.0.1:2")  # joining a user's router: a client
    assert json.loads(c.get_json("mode")) == "client"
