"""The launcher: owns a run. Starts only the processes the scene needs, hosts the Zenoh router
they connect to (loopback, free port), starts the run when every service is alive, shows
progress, and aborts the whole run within seconds when a service dies or misses a step deadline,
naming it. Children die with the launcher (they set PR_SET_PDEATHSIG first thing, services/cosim/worker.py), so
no orphan is left.
"""
import json
import os
import queue
import secrets
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import zenoh

import schemas

from . import keys, transport
from ..assemble.progress import Progress
from ..assemble.provenance import git_commit, versions
from ..scene import Scene, load_scene, scene_to_dict, to_toml

STOP_GRACE_S = 5.0


@dataclass
class RunResult:
    ok: bool
    run_id: str
    log: Path
    components: list
    message: str = ""
    failed: str = ""          # the component that failed, if any
    unstable: bool = False    # the fluid solve stopped on its stability guard
    last_step: int = -1
    wall_s: float = 0.0
    progress: dict = field(default_factory=dict)
    final_state: object = None


def components_of(scene: Scene) -> list:
    comps = ["recorder", "sph"]
    if scene.bodies:
        comps.append("body")
    if scene.rotor is not None:
        comps.append("rotor")
    return comps


class Monitor:
    """What the launcher hears: liveliness, step messages, progress (callbacks only queue)."""

    def __init__(self, session, run_id: str):
        self.events = queue.Queue()
        self.last = {"state": -1, "sph": -1, "rotor": -1}
        self.activity = time.monotonic()
        self.progress = None
        self.final_state = None
        self.lock = threading.Lock()
        ks = keys.key
        self.subs = [
            session.liveliness().declare_subscriber(f"{keys.PREFIX}/{run_id}/alive/*",
                                                    self._alive, history=True),
            session.declare_subscriber(ks(run_id, "body", "state"), self._step("state", schemas.BodyState)),
            session.declare_subscriber(ks(run_id, "sph", "loads"), self._step("sph", schemas.Loads)),
            session.declare_subscriber(ks(run_id, "rotor", "loads"), self._step("rotor", schemas.Loads)),
            session.declare_subscriber(ks(run_id, "sph", "progress"), self._progress),
        ]

    def _alive(self, sample):
        comp = str(sample.key_expr).rsplit("/", 1)[-1]
        self.events.put(("alive" if sample.kind == zenoh.SampleKind.PUT else "gone", comp))

    def _step(self, name, cls):
        def cb(sample):
            msg = schemas.decode(cls, bytes(sample.payload.to_bytes()))
            with self.lock:
                self.last[name] = msg.step
                self.activity = time.monotonic()
                if name == "state":
                    self.final_state = msg
        return cb

    def _progress(self, sample):
        msg = schemas.decode(schemas.Progress, bytes(sample.payload.to_bytes()))
        with self.lock:
            self.progress = msg
            self.activity = time.monotonic()
        if msg.done:
            self.events.put(("done", msg.message))

    def waiting_on(self, comps) -> str:
        """Who holds up the step protocol (serial explicit: state k -> loads k -> state k+1)."""
        with self.lock:
            s, f, r = self.last["state"], self.last["sph"], self.last["rotor"]
        if "body" not in comps:
            return "sph"
        if f < s:
            return "sph"
        if "rotor" in comps and r < s:
            return "rotor"
        return "body"


def launch(scene_name: str, overrides=None, out_dir: str = "out", deadline_s: float = 10.0,
           first_step_timeout_s: float = 300.0, router: str = "", stream=sys.stderr,
           quiet: bool = False) -> RunResult:
    """Run a scene as co-simulation processes; returns when the run has ended either way."""
    overrides = overrides or {}
    scene = load_scene(scene_name, overrides)  # a bad scene is refused before any process
    comps = components_of(scene)
    run_id = "r" + secrets.token_hex(4)
    run_dir = Path(out_dir) / f"{scene.name}-{run_id}"
    run_dir.mkdir(parents=True, exist_ok=True)
    log = run_dir / "run.mcap"
    say = (lambda *a: None) if quiet else (lambda msg: print(msg, file=stream, flush=True))
    say(f"run {run_id}: scene {scene.name}; processes: {', '.join(comps)}; log {log}")

    port = transport.free_port()
    if router:
        conf = transport.config(router=router)
        connect = router
    else:
        conf = transport.config(listen=[transport.endpoint(port)], mode="router")
        connect = transport.endpoint(port)
    session = zenoh.open(conf)
    mon = Monitor(session, run_id)
    control = keys.step_publisher(session, keys.key(run_id, "launcher", "control"))
    epoch_ns = time.time_ns()
    base = {"run_id": run_id, "connect": "" if router else connect, "router": router,
            "scene": scene_name, "overrides": overrides, "deadline_s": deadline_s,
            "first_step_timeout_s": first_step_timeout_s, "epoch_ns": epoch_ns,
            "parent_pid": os.getpid()}
    metadata = {"scene": to_toml(scene_to_dict(scene)), "run_id": run_id,
                "git_commit": git_commit(), "schema_version": schemas.SCHEMA_VERSION,
                **{f"version.{k}": v for k, v in versions().items()}}
    procs = {}
    t_start = time.monotonic()
    result = RunResult(ok=False, run_id=run_id, log=log, components=comps)

    def spawn(comp):
        cfg = dict(base, log=str(log), metadata=metadata) if comp == "recorder" else base
        errf = open(run_dir / f"{comp}.log", "w")
        # OpenMP threads of the SPH process spin ~1 ms after each parallel loop by default; on
        # a small machine that spin starves the body process the SPH is waiting for
        env = dict(os.environ)
        env.setdefault("GOMP_SPINCOUNT", "20000")
        procs[comp] = (subprocess.Popen([sys.executable, "-m", "services.cosim.worker", comp, json.dumps(cfg)],
                                        stdout=errf, stderr=subprocess.STDOUT, cwd=os.getcwd(),
                                        env=env), errf)

    def tail(comp, n=5):
        try:
            lines = (run_dir / f"{comp}.log").read_text().strip().splitlines()
            return " | ".join(lines[-n:])
        except OSError:
            return ""

    def stop_all(command, reason):
        control.put(schemas.encode(schemas.RunControl(command=command, reason=reason, run_id=run_id)))
        deadline = time.monotonic() + (STOP_GRACE_S if command == "stop" else 2.0)
        # the recorder goes last, so it sees every other message
        for comp in [c for c in comps if c != "recorder"] + ["recorder"]:
            p, _ = procs.get(comp, (None, None))
            if p is None:
                continue
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                if comp == "recorder":
                    p.send_signal(signal.SIGTERM)
                    try:
                        p.wait(timeout=2.0)
                        continue
                    except subprocess.TimeoutExpired:
                        pass
                p.kill()
                p.wait()
        for p, f in procs.values():
            f.close()

    def fail(comp, why):
        result.failed, result.message = comp, why
        with mon.lock:
            result.last_step = max(mon.last.values())
        say(f"\nditch: run aborted: {why}")
        stop_all("abort", why)

    try:
        for comp in comps:  # recorder first: it must hear everything
            spawn(comp)
        (run_dir / "pids.json").write_text(json.dumps({c: p.pid for c, (p, _) in procs.items()}))
        alive = set()
        t0 = time.monotonic()
        while alive != set(comps):
            for comp, (p, _) in procs.items():
                if p.poll() is not None:
                    fail(comp, f"service '{comp}' exited with code {p.returncode} before the start: {tail(comp)}")
                    return result
            if time.monotonic() - t0 > 120.0:
                missing = ", ".join(sorted(set(comps) - alive))
                fail(missing, f"service(s) {missing} did not come up within 120 s")
                return result
            try:
                kind, comp = mon.events.get(timeout=0.1)
                if kind == "alive":
                    alive.add(comp)
            except queue.Empty:
                pass
        control.put(schemas.encode(schemas.RunControl(command="start", run_id=run_id)))
        mon.activity = time.monotonic()
        bar = Progress(scene.time.end, stream, label="") if not quiet else None
        started_stepping = False
        while True:
            try:
                kind, what = mon.events.get(timeout=0.1)
            except queue.Empty:
                kind, what = None, None
            if kind == "gone" and what in comps:
                p = procs[what][0]
                time.sleep(0.05)
                code = p.poll()
                fail(what, f"service '{what}' vanished at step {max(mon.last.values())}"
                     + (f" (exit code {code}): {tail(what)}" if code is not None else " (liveliness lost)"))
                return result
            if kind == "done":
                if what.startswith(("error", "unstable")):
                    result.unstable = what.startswith("unstable")
                    fail("sph", f"service 'sph' stopped: {what}")
                    return result
                break
            for comp, (p, _) in procs.items():
                if p.poll() is not None:
                    fail(comp, f"service '{comp}' exited with code {p.returncode} at step "
                               f"{max(mon.last.values())}: {tail(comp)}")
                    return result
            with mon.lock:
                idle = time.monotonic() - mon.activity
                prog = mon.progress
                started_stepping = started_stepping or mon.last["state"] >= 1 or (
                    prog is not None and prog.step >= 1)
            limit = deadline_s if started_stepping else first_step_timeout_s
            if idle > limit:
                who = mon.waiting_on(comps)
                fail(who, f"service '{who}' missed the step deadline ({limit:g} s without "
                          f"progress) at step {max(mon.last.values())}")
                return result
            if bar is not None and prog is not None:
                bar(SimpleNamespace(t=prog.sim_time, step=prog.step))
        if bar is not None:
            bar.done()
        stop_all("stop", "finished")
        with mon.lock:
            prog = mon.progress
            result.final_state = mon.final_state
            result.last_step = max(mon.last.values())
        result.ok = True
        result.message = prog.message if prog else ""
        result.progress = {"steps": prog.step, "sim_time": prog.sim_time, "wall_s": prog.wall_s,
                           "particles": prog.particles} if prog else {}
        return result
    finally:
        result.wall_s = time.monotonic() - t_start
        for p, f in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
        for sub in mon.subs:
            try:
                sub.undeclare()
            except Exception:
                pass
        session.close()
