"""The launcher: owns a run. Starts only the processes the scene needs, hosts the Zenoh router
they connect to (loopback, free port), starts the run when every service is alive, shows
progress, and aborts the whole run within seconds when a service dies or misses a step deadline,
naming it. Children die with the launcher (they set PR_SET_PDEATHSIG first thing,
services/cosim/worker.py), so no orphan is left.

    launch()            the run: scene, router, Stack of processes, start barrier, supervision
    Stack               spawn / tail / exited / stop_all of the service processes
    Monitor             what the launcher hears (liveliness, steps, progress)
    wait_for_services   the start barrier
    supervise           deadlines, vanished or failed services, the end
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

from . import auth, keys, transport
from .logfile import log_segments
from .participant import CPU_MARK, StepClock, read_cpu_line
from ..assemble import checkpoint
from ..assemble.progress import Progress
from ..assemble.provenance import git_commit, versions
from ..scene import Scene, load_scene, scene_to_dict, to_toml

STOP_GRACE_S = 5.0
SEGMENT_MARK = "=== ditch:"  # a service log's line where a resumed run's part begins
SCENE_FILE = "scene.toml"   # the resolved scene of a run, in its folder (what resume loads)
RUN_FILE = "run.json"       # the run's clock and components (written once, at the start)


@dataclass
class Resume:
    """Where a resumed run starts: its folder, the checkpoint step and time, the log segment
    it writes and the one it continues, and the log clock of the first segment."""
    run_dir: Path
    step: int
    sim_time: float
    segment: str
    previous: str
    epoch_ns: int
    run_id: str
    tls: bool = False


def _is_our_service(pid) -> bool:
    """A live (not zombie) process of one of our services with that pid."""
    try:
        with open(f"/proc/{int(pid)}/cmdline", "rb") as f:
            cmd = f.read()
        with open(f"/proc/{int(pid)}/stat") as f:
            state = f.read().rsplit(")", 1)[-1].split()[0]
    except (OSError, ValueError, IndexError):
        return False
    return b"services.cosim.worker" in cmd and state != "Z"


def resume_plan(run_dir) -> Resume:
    """How to continue the run in run_dir from its newest committed checkpoint; raises
    checkpoint.CheckpointError saying what is missing or why not. Takes the folder's resume
    lock (`release` gives it up)."""
    from .logfile import _Scan
    run_dir = Path(run_dir)
    for f in (SCENE_FILE, RUN_FILE):
        if not (run_dir / f).is_file():
            raise checkpoint.CheckpointError(f"{run_dir}: no {f}: not the folder of a run by "
                                             f"`ditch run` (or one from before resume existed)")
    try:
        info = json.loads((run_dir / RUN_FILE).read_text())
        comps = [c for c in info["components"] if c != "recorder"]
        epoch_ns, run_id = int(info["epoch_ns"]), str(info["run_id"])
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise checkpoint.CheckpointError(f"{run_dir / RUN_FILE}: unreadable ({type(e).__name__}: "
                                         f"{e})") from None
    try:
        pids = json.loads((run_dir / "pids.json").read_text())
    except (OSError, ValueError):
        pids = {}
    live = [f"{c} (pid {p})" for c, p in pids.items() if _is_our_service(p)]
    if live:
        raise checkpoint.CheckpointError(f"{run_dir}: the run is still going: {', '.join(live)}; "
                                         f"stop it first (Ctrl-C or kill its launcher)")
    segments = log_segments(run_dir)
    if not segments:
        raise checkpoint.CheckpointError(f"{run_dir}: its log run.mcap is missing")
    last = _Scan(segments[-1], topics=["/sph/progress"])
    done = [r.msg for r in last.records if r.msg is not None and r.msg.done]
    if last.complete and done and not done[-1].message.startswith(("error", "unstable")) \
            and done[-1].sim_time >= done[-1].end_time - 1e-12:
        raise checkpoint.CheckpointError(f"{run_dir}: the run finished (t = {done[-1].sim_time:.6g}"
                                         f" s of {done[-1].end_time:g} s): nothing to resume")
    k = checkpoint.committed(run_dir, comps)
    if k is None:
        raise checkpoint.CheckpointError(
            f"{run_dir}: no complete checkpoint that the log covers (every one of "
            f"{', '.join(comps)} saves one; set checkpoint.every_steps or "
            f"checkpoint.every_minutes in the scene)")
    t = float(checkpoint.load_info(run_dir, k, "sph")["t"])
    # a resume segment that never got as far as its metadata (killed in its first moment)
    # holds nothing: write over it
    if len(segments) > 1 and "resume.step" not in last.metadata:
        segment, previous = segments[-1].name, segments[-2].name
    else:
        segment, previous = f"run.resume{len(segments)}.mcap", segments[-1].name
    _lock(run_dir)
    return Resume(run_dir, k, t, segment, previous, epoch_ns, run_id, bool(info.get("tls", False)))


LOCK_FILE = "resume.lock"


def _lock(run_dir: Path) -> None:
    """One resume at a time per run folder (O_EXCL; a lock whose holder is gone is taken over)."""
    path = run_dir / LOCK_FILE
    for _ in range(2):
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            try:
                holder = int(path.read_text() or 0)
                if holder <= 0:  # empty: its writer died between create and write
                    raise ValueError
                os.kill(holder, 0)
            except (OSError, ValueError):
                path.unlink(missing_ok=True)  # stale
                continue
            raise checkpoint.CheckpointError(f"{run_dir}: another `ditch resume` (pid {holder}) "
                                             f"is continuing this run") from None
        with os.fdopen(fd, "w") as f:
            f.write(str(os.getpid()))
        return
    raise checkpoint.CheckpointError(f"{run_dir}: could not take {LOCK_FILE}")


def release(plan: Resume) -> None:
    """Give up the resume lock `resume_plan` took."""
    _unlock(plan.run_dir)


def _unlock(run_dir: Path) -> None:
    try:
        if int((run_dir / LOCK_FILE).read_text() or 0) == os.getpid():
            (run_dir / LOCK_FILE).unlink()
    except (OSError, ValueError):
        pass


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
    interrupted: int = 0      # 130 (SIGINT) or 143 (SIGTERM) when a signal stopped the run
    frames: tuple = ()        # (particle frames asked for, in the log) of a finished run


def components_of(scene: Scene) -> list:
    comps = ["recorder", "sph"]
    if scene.bodies:
        comps.append("body")
    if scene.rotor is not None:
        comps.append("rotor")
    return comps


class Monitor:
    """What the launcher hears: liveliness, progress (callbacks only queue), and the newest step
    message of each stepping service. Those arrive every step but only the newest matters: each
    is a one-slot ring channel the launcher reads when it looks (`poll`, about every 0.1 s), not
    a Python callback per message."""

    def __init__(self, session, run_id: str):
        self.events = queue.Queue()
        self._last = {"state": -1, "sph": -1, "rotor": -1}
        self.activity = time.monotonic()
        self.progress = None
        self._final_state = None
        self.flushed = -1   # the newest step the recorder has on disk ...
        self.flushed_frames = 0  # ... and the particle frames
        self.lock = threading.Lock()
        self.poll_lock = threading.Lock()
        # this process's CPU per step, the router's work included (fed under `lock`)
        self.clock = StepClock()
        ks = keys.key
        self.subs = [
            session.liveliness().declare_subscriber(f"{keys.PREFIX}/{run_id}/alive/*",
                                                    self._alive, history=True),
            session.declare_subscriber(ks(run_id, "sph", "progress"), self._progress),
            session.declare_subscriber(ks(run_id, "recorder", "flushed"), self._flushed),
        ]
        self.rings = {name: (session.declare_subscriber(ks(run_id, comp, topic),
                                                        zenoh.handlers.RingChannel(1)), cls)
                      for name, comp, topic, cls in (
                          ("state", "body", "state", schemas.BodyState),
                          ("sph", "sph", "loads", schemas.Loads),
                          ("rotor", "rotor", "loads", schemas.Loads))}
        self.subs += [sub for sub, _ in self.rings.values()]

    def _flushed(self, sample):
        try:
            msg = schemas.decode(schemas.Progress, bytes(sample.payload.to_bytes()))
        except schemas.DecodeError:
            return
        with self.lock:
            self.flushed = max(self.flushed, int(msg.step))
            self.flushed_frames = max(self.flushed_frames, int(msg.frames))

    def _alive(self, sample):
        comp = str(sample.key_expr).rsplit("/", 1)[-1]
        self.events.put(("alive" if sample.kind == zenoh.SampleKind.PUT else "gone", comp))

    def poll(self) -> None:
        """Take the newest step message of each stepping service, if one came since."""
        for name, (sub, cls) in self.rings.items():
            with self.poll_lock:  # a channel is read by one thread at a time
                sample = sub.try_recv()
            if sample is None:
                continue
            try:
                msg = schemas.decode(cls, bytes(sample.payload.to_bytes()))
            except schemas.DecodeError:  # garbage on a run key: not a step, and no traceback
                continue
            with self.lock:
                if name == "sph":
                    self.clock.stepped(msg.step)
                self._last[name] = msg.step
                self.activity = time.monotonic()
                if name == "state":
                    self._final_state = msg

    @property
    def last(self) -> dict:
        """The newest step heard from each stepping service (-1: none yet) as of the last
        poll (callers poll first where it matters; this may be read under `lock`)."""
        return self._last

    @property
    def final_state(self):
        """The newest body state message (None: none yet) as of the last poll."""
        return self._final_state

    def _progress(self, sample):
        try:
            msg = schemas.decode(schemas.Progress, bytes(sample.payload.to_bytes()))
        except schemas.DecodeError:
            return
        with self.lock:
            self.progress = msg
            self.activity = time.monotonic()
            self.clock.stepped(msg.step)  # a scene with no body has no loads to count by
        if msg.done:
            self.events.put(("done", msg.message))

    def waiting_on(self, comps) -> str:
        """Who holds up the step protocol (serial explicit: state k -> loads k -> state k+1)."""
        self.poll()
        with self.lock:
            s, f, r = self._last["state"], self._last["sph"], self._last["rotor"]
        if "body" not in comps:
            return "sph"
        if f < s:
            return "sph"
        if "rotor" in comps and r < s:
            return "rotor"
        return "body"


class Stack:
    """The service processes of one run: spawn them, read their logs' tails, see who exited,
    and stop them all (the recorder last, so it hears every other message)."""

    def __init__(self, run_dir: Path, comps: list, base: dict, recorder_extra: dict, control,
                 creds: dict = None):
        self.run_dir, self.comps, self.base = run_dir, comps, base
        self.recorder_extra, self.control = recorder_extra, control
        self.creds = creds or {}
        self.procs = {}

    def spawn(self, comp: str) -> None:
        cfg = dict(self.base, **self.recorder_extra) if comp == "recorder" else dict(self.base)
        if comp in self.creds:
            mine = dict(self.creds[comp])
            if "tls" in mine:
                cfg["tls"] = mine.pop("tls")
            cfg["auth"] = mine
        errf = open(self.run_dir / f"{comp}.log", "a")  # a resumed run adds to them
        if self.base.get("resume_step") is not None:
            errf.write(f"{SEGMENT_MARK} resumed at step {self.base['resume_step']}\n")
            errf.flush()
        # OpenMP's own spin between parallel loops is kept (GOMP_SPINCOUNT=20000 here before
        # saved the other services some CPU but woke the SPH's threads from sleep at each of
        # a step's ~20 parallel loops: +66 % against +16 % over the stack at 20k particles,
        # medians of 6 rounds; benchmarks/cosim_overhead.py --config)
        env = dict(os.environ)
        # -P: the project's modules, never a same-named file in the user's directory; a session
        # of its own: a Ctrl-C in the terminal reaches the launcher only, which stops the
        # services in order (the recorder finishes the log) instead of each dying mid-write;
        # the config through stdin: it holds the service's password
        proc = subprocess.Popen(
            [sys.executable, "-P", "-m", "services.cosim.worker", comp, "-"],
            stdin=subprocess.PIPE, stdout=errf, stderr=subprocess.STDOUT, cwd=os.getcwd(),
            env=env, start_new_session=True)
        try:
            proc.stdin.write(json.dumps(cfg).encode())
            proc.stdin.close()
        except OSError:  # it died at once: exited() reports it with its log
            pass
        self.procs[comp] = (proc, errf)

    def start(self) -> None:
        for comp in self.comps:  # recorder first: it must hear everything
            self.spawn(comp)
        (self.run_dir / "pids.json").write_text(
            json.dumps({c: p.pid for c, (p, _) in self.procs.items()}))
        # where the run's router is (no secret: joining it takes a service's password)
        (self.run_dir / "router.json").write_text(json.dumps(
            {"run_id": self.base["run_id"],
             "endpoint": self.base["connect"] or self.base["router"],
             "authenticated": bool(self.creds), "tls": self.base["connect"].startswith("tls/")}))

    def log_lines(self, comp: str) -> list:
        """The lines of this segment of a service's log (a resumed run's logs hold the earlier
        segments too; the segment's mark left out); [] when it cannot be read."""
        try:
            text = (self.run_dir / f"{comp}.log").read_text()
        except OSError:
            return []
        return text.rsplit(SEGMENT_MARK, 1)[-1].strip().splitlines()[1:] \
            if SEGMENT_MARK in text else text.strip().splitlines()

    def tail(self, comp: str, n: int = 5) -> str:
        # the CPU line says nothing of why a service stopped
        lines = [ln for ln in self.log_lines(comp) if not ln.startswith(CPU_MARK)]
        return " | ".join(lines[-n:])

    def exited(self):
        """(component, exit code) of the first service that has exited, else None."""
        for comp, (p, _) in self.procs.items():
            if p.poll() is not None:
                return comp, p.returncode
        return None

    def stop_all(self, command: str, reason: str) -> None:
        # the reason cut short: the services hear it on their low-latency link
        self.control.put(schemas.encode(schemas.RunControl(command=command, reason=reason[:4000],
                                                           run_id=self.base["run_id"])))
        deadline = time.monotonic() + (STOP_GRACE_S if command == "stop" else 2.0)
        for comp in [c for c in self.comps if c != "recorder"] + ["recorder"]:
            p, _ = self.procs.get(comp, (None, None))
            if p is None:
                continue
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                if comp == "recorder":  # SIGTERM first: it may still finish the log
                    p.send_signal(signal.SIGTERM)
                    try:
                        p.wait(timeout=2.0)
                        continue
                    except subprocess.TimeoutExpired:
                        pass
                p.kill()
                p.wait()
        self.close_files()

    def kill_leftovers(self) -> None:
        for p, _ in self.procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
        self.close_files()

    def close_files(self) -> None:
        for _, f in self.procs.values():
            if not f.closed:
                f.close()


class Interrupted(Exception):
    """The launcher got SIGINT or SIGTERM; `code` is the exit status to report (128 + signal)."""

    def __init__(self, signum: int):
        self.signum, self.code = signum, 128 + signum
        super().__init__(f"stopped by {signal.Signals(signum).name}")


def _raise_interrupted(signum, frame):
    raise Interrupted(signum)


def check_log(stack: "Stack", log: Path, last_step: int) -> str:
    """'' when the recorder exited 0 and the log is complete and holds the run's last step;
    else why not (the recorder's own words, e.g. a full disk)."""
    from .logfile import _Scan
    p = stack.procs.get("recorder", (None, None))[0]
    code = p.returncode if p is not None else None
    tail = stack.tail("recorder")
    import shutil
    try:
        free = shutil.disk_usage(log.parent).free
    except OSError:
        free = None
    if free is not None and free < 1 << 16:  # the usual cause, and the recorder.log is cut too
        tail = f"the disk holding {log.parent} is full ({free} bytes free)" + (f"; {tail}" if tail else "")
    # the log itself first: a recorder stopped after its footer has lost nothing
    exited = f" (the recorder exited with code {code})" if code not in (0, None) else ""
    try:
        sc = _Scan(log, topics=["/body/state", "/sph/progress"])
    except OSError as e:
        return f"the log cannot be read: {e}{exited}"
    if not sc.complete:
        return f"the log is torn ({sc.lost}){exited}: {tail}"
    steps = [r.msg.step for r in sc.records if r.msg is not None]
    step = max(steps) if steps else None
    if last_step >= 0 and (step is None or step < last_step):
        return (f"the log ends at step {step} but the run reached step {last_step}{exited}: "
                f"{tail or 'messages were lost'}")
    return ""


def frames_in_log(log: Path) -> int:
    """Particle frames a complete log holds: from the counts its recorder wrote, or for a
    resumed run's folder, counted over its segments joined."""
    from .logfile import _Scan, scan_log
    if log.is_dir():
        return len(scan_log(log, topics=["/sph/particles"]).records)
    sc = _Scan(log, want_messages=False)
    return sum(int(v) for k, v in sc.metadata.items()
               if k.startswith(keys.PREFIX) and k.endswith("/sph/particles"))


class RunFailed(Exception):
    """A service failed: `component` names it, the message says how."""

    def __init__(self, component: str, message: str, unstable: bool = False):
        super().__init__(message)
        self.component, self.unstable = component, unstable


def wait_for_services(stack: Stack, mon: Monitor, timeout_s: float = 120.0) -> None:
    """The start barrier: every service's liveliness token seen (they declare it after their
    subscriptions, which the router then knows). Raises RunFailed naming who did not come."""
    alive = set()
    t0 = time.monotonic()
    while alive != set(stack.comps):
        gone = stack.exited()
        if gone is not None:
            comp, code = gone
            raise RunFailed(comp, f"service '{comp}' exited with code {code} before the start: "
                                  f"{stack.tail(comp)}")
        if time.monotonic() - t0 > timeout_s:
            missing = ", ".join(sorted(set(stack.comps) - alive))
            raise RunFailed(missing, f"service(s) {missing} did not come up within {timeout_s:g} s")
        try:
            kind, comp = mon.events.get(timeout=0.1)
            if kind == "alive":
                alive.add(comp)
        except queue.Empty:
            pass


def cpu_line(stack: Stack, mon: Monitor) -> str:
    """Each process's CPU per step while stepping (all its threads), from the last line of each
    service's log and the launcher's own clock: where a step's time goes beside the SPH's."""
    got = []
    for comp in stack.comps:
        found = read_cpu_line("\n".join(stack.log_lines(comp)))
        if found is not None:
            got.append(f"{comp} {found[1]:.3f}")
    mine = mon.clock.per_step()
    if mine is not None:
        got.append(f"launcher and router {mine[0]:.3f}")
    return f"cpu/step    {', '.join(got)} ms (each process, all its threads)" if got else ""


def supervise(stack: Stack, mon: Monitor, deadline_s: float, first_step_timeout_s: float,
              bar=None, every_second=None, first_step: int = 0) -> None:
    """Watch the run until the SPH service says it is done; raises RunFailed when a service
    vanishes or exits, the fluid solve stops, or no step arrives within the deadline (the
    first step may take longer: numba compiles or loads its cache; a resumed run's first step
    is `first_step`). every_second(): called about once a second (the checkpoint commit)."""
    comps = stack.comps
    mon.activity = time.monotonic()
    started_stepping = False
    last_tick = time.monotonic()
    while True:
        if every_second is not None and time.monotonic() - last_tick >= 1.0:
            every_second()
            last_tick = time.monotonic()
        try:
            kind, what = mon.events.get(timeout=0.1)
        except queue.Empty:
            kind, what = None, None
        if kind == "gone" and what in comps:
            p = stack.procs[what][0]
            try:  # a service that failed says why in its log as it exits: wait for that
                code = p.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                code = None
            if code is None:  # its session lapsed but the process runs: hung, not crashed
                raise RunFailed(what, f"service '{what}' stopped responding at step "
                                      f"{max(mon.last.values())}: its Zenoh session lapsed while "
                                      f"the process still runs (hung?): {stack.tail(what)}")
            raise RunFailed(what, f"service '{what}' vanished at step {max(mon.last.values())}"
                            f" (exit code {code}): {stack.tail(what)}")
        if kind == "done":
            if what.startswith(("error", "unstable")):
                raise RunFailed("sph", f"service 'sph' stopped: {what}",
                                unstable=what.startswith("unstable"))
            return
        gone = stack.exited()
        if gone is not None:
            comp, code = gone
            raise RunFailed(comp, f"service '{comp}' exited with code {code} at step "
                                  f"{max(mon.last.values())}: {stack.tail(comp)}")
        mon.poll()
        with mon.lock:
            idle = time.monotonic() - mon.activity
            prog = mon.progress
            started_stepping = started_stepping or mon._last["state"] >= first_step + 1 or (
                prog is not None and prog.step >= first_step + 1)
        limit = deadline_s if started_stepping else first_step_timeout_s
        if idle > limit:
            who = mon.waiting_on(comps)
            raise RunFailed(who, f"service '{who}' missed the step deadline ({limit:g} s without "
                                 f"progress) at step {max(mon.last.values())}")
        if bar is not None and prog is not None:
            bar(SimpleNamespace(t=prog.sim_time, step=prog.step))


def run_metadata(scene: Scene, run_id: str) -> dict:
    """What the recorder writes into the log's metadata: the resolved scene and provenance."""
    return {"scene": to_toml(scene_to_dict(scene)), "run_id": run_id, "git_commit": git_commit(),
            "schema_version": schemas.SCHEMA_VERSION,
            **{f"version.{k}": v for k, v in versions().items()}}


def lowlatency() -> bool:
    """Whether the launcher's own router and the stepping services use Zenoh's low-latency
    transport (services/cosim/transport.py): yes, unless DITCH_ZENOH_LOWLATENCY=0 (to measure
    against the ordinary transport: benchmarks/cosim_overhead.py --config). A router of the
    user's (--router) keeps its own transport."""
    return os.environ.get("DITCH_ZENOH_LOWLATENCY", "1").strip().lower() not in ("0", "false",
                                                                                 "no", "off")


def router_config(router: str, run_id: str = "", creds: dict = None, certs: dict = None,
                  joined: dict = None):
    """(zenoh config of the launcher, endpoint the services connect to, cleanup after opening):
    the launcher hosts a router on a free loopback port, authenticated and access-controlled
    when creds are given, over mutual TLS with certs (services/cosim/auth.py), or joins the
    user's router (with joined, `auth.load_tls_dir`'s credentials, as its "launcher")."""
    if router:
        me = (joined or {}).get(auth.LAUNCHER, {})
        return transport.config(router=router, auth=me or None, tls=me.get("tls")), router, \
            lambda: None
    port = transport.free_port()
    where = transport.endpoint(port, tls=bool(certs))
    conf = transport.config(listen=[where], mode="router", lowlatency=lowlatency())
    forget = auth.secure_router(conf, run_id, creds, certs) if creds else (lambda: None)
    return conf, where, forget


def launch(scene_name: str, overrides=None, out_dir: str = "out", deadline_s: float = 10.0,
           first_step_timeout_s: float = 300.0, router: str = "", stream=None,
           quiet: bool = False, resume: "Resume" = None, tls: bool = False,
           tls_dir: str = "") -> RunResult:
    """Run a scene as co-simulation processes; returns when the run has ended either way.
    resume: continue a run from its checkpoint instead (`resume_plan`; it keeps the run's tls).
    tls: every link mutual TLS with certificates made for this run (services/cosim/auth.py).
    tls_dir: with router, the folder of `ditch tls init` (certificates, passwords) to join it."""
    if resume is not None:
        tls = resume.tls
    from ..scene import SceneError
    if tls and router:
        raise SceneError("run: --tls secures the launcher's own router; to join yours over TLS "
                         "give --tls-dir (the folder `ditch tls init` made for it)")
    if tls_dir and not router:
        raise SceneError("run: --tls-dir is for joining a router of yours: give --router too")
    joined = None
    if tls_dir:  # checked before anything is written
        try:
            joined = auth.load_tls_dir(tls_dir, components_of(load_scene(scene_name, overrides)))
        except ValueError as e:
            raise SceneError(f"run: {e}") from None
    overrides = overrides or {}
    scene = load_scene(scene_name, overrides)  # a bad scene is refused before any process
    comps = components_of(scene)
    # a resumed run keeps its id, so its segments' channels are the same keys (the old
    # processes are gone; the new router's port and passwords are new anyway)
    run_id = "r" + secrets.token_hex(4) if resume is None else resume.run_id
    run_dir = Path(out_dir) / f"{scene.name}-{run_id}" if resume is None else resume.run_dir
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / ".write-test").write_bytes(b"")
        (run_dir / ".write-test").unlink()
    except OSError as e:
        from ..scene import SceneError
        raise SceneError(f"run: --out {out_dir}: cannot write the run folder there: "
                         f"{e.strerror or e}") from None
    log = run_dir / ("run.mcap" if resume is None else resume.segment)
    if resume is not None:  # sets a killed run saved after its last commit are not ours
        checkpoint.discard_after(run_dir, resume.step)
    epoch_ns = time.time_ns() if resume is None else resume.epoch_ns
    if resume is None:  # what `ditch resume` needs: the resolved scene, the log's clock
        (run_dir / SCENE_FILE).write_text(to_toml(scene_to_dict(scene)))
        (run_dir / RUN_FILE).write_text(json.dumps({"scene": scene.name, "run_id": run_id,
                                                    "epoch_ns": epoch_ns, "components": comps,
                                                    "tls": tls}))
    stream = sys.stderr if stream is None else stream  # at call time: tests swap stderr
    say = (lambda *a: None) if quiet else (lambda msg: print(msg, file=stream, flush=True))
    say(f"run {run_id}: scene {scene.name}; processes: {', '.join(comps)}; log {log}"
        + (f"; resumed at step {resume.step} (t = {resume.sim_time:.6g} s)" if resume else ""))

    creds = None if router else auth.credentials(comps)
    certs = auth.pki(comps) if tls else None
    if joined:
        creds = joined
    conf, connect, forget = router_config(router, run_id, creds, certs, joined)
    try:
        session = zenoh.open(conf)
    except zenoh.ZError as e:
        what = f"join the router {router}" if router else "open the run's router"
        hint = (" (check --tls-dir: its CA, the launcher's certificate and password, and the "
                "router's host name)") if tls_dir else ""
        raise SceneError(f"run: cannot {what}: {str(e).split(' at /')[0]}{hint}") from None
    finally:
        forget()  # the router has read its users: the file goes
    mon = Monitor(session, run_id)
    control = keys.step_publisher(session, keys.key(run_id, "launcher", "control"))
    base = {"run_id": run_id, "connect": "" if router else connect, "router": router,
            "lowlatency": not router and lowlatency(),
            "scene": scene_name, "overrides": overrides, "deadline_s": deadline_s,
            "first_step_timeout_s": first_step_timeout_s, "epoch_ns": epoch_ns,
            "parent_pid": os.getpid(), "run_dir": str(run_dir.resolve()),
            "resume_step": None if resume is None else resume.step}
    meta = run_metadata(scene, run_id)
    if resume is not None:  # the segment says what it continues (services/logs/read.py)
        meta.update({"resume.previous": resume.previous, "resume.step": resume.step,
                     "resume.sim_time": repr(resume.sim_time)})
    if certs:  # each service's own key and certificate go with its password, through stdin
        creds = {c: dict(v, tls=auth.tls_client(certs["ca"], *certs[c])) if c in certs else v
                 for c, v in creds.items()}
    stack = Stack(run_dir, comps, base, {"log": str(log), "metadata": meta,
                                         "services": [c for c in comps if c != "recorder"]},
                  control, creds)
    saving = [c for c in comps if c != "recorder"]
    committed = [None if resume is None else resume.step]

    def commit_checkpoint(final=False):
        """The newest complete checkpoint that the log covers: the recorder has flushed a step
        past it and the frames sent before it, or (at the end) finished the log after a clean
        stop holding every step the launcher heard."""
        rec = stack.procs.get("recorder", (None, None))[0]
        clean = final and rec is not None and rec.returncode == 0
        mon.poll()
        with mon.lock:
            heard = max(*mon.last.values(), mon.progress.step if mon.progress else -1)
            upto = heard if clean else mon.flushed - 1
            frames = None if clean else mon.flushed_frames
        try:
            committed[0] = checkpoint.commit(run_dir, saving, committed[0], upto, frames)
        except (OSError, checkpoint.CheckpointError) as e:
            say(f"\nditch: warning: checkpoint not committed: {e}")
    t_start = time.monotonic()
    result = RunResult(ok=False, run_id=run_id, log=log, components=comps)
    handlers, bar = {}, None
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):  # a clean stop: the log keeps its footer
            handlers[sig] = signal.signal(sig, _raise_interrupted)
    try:
        stack.start()
        wait_for_services(stack, mon)
        control.put(schemas.encode(schemas.RunControl(command="start", run_id=run_id)))
        bar = Progress(scene.time.end, stream, label="") if not quiet else None
        supervise(stack, mon, deadline_s, first_step_timeout_s, bar,
                  commit_checkpoint if scene.checkpoint else None,
                  first_step=0 if resume is None else resume.step)
        if bar is not None:
            with mon.lock:
                last = mon.progress
            if last is not None:  # the final report: the bar ends at the end time
                bar(SimpleNamespace(t=last.sim_time, step=last.step))
            bar.done()
        stack.stop_all("stop", "finished")
        mon.poll()
        with mon.lock:
            prog = mon.progress
            result.final_state = mon.final_state
            result.last_step = max(mon.last.values())
        bad_log = check_log(stack, log, result.last_step)
        if bad_log:  # a full disk or a write error is a failure, never a success
            result.failed, result.message = "recorder", f"the run finished but {bad_log}"
            return result
        result.ok = True
        result.message = prog.message if prog else ""
        cpu = cpu_line(stack, mon)
        if cpu:
            result.message += "\n" + cpu
        if prog is not None and prog.frames:  # every frame asked for is in the log?
            logged = frames_in_log(log if resume is None else run_dir)
            result.frames = (int(prog.frames), logged)
            if logged < prog.frames:
                result.message += (f"\nWARNING     {prog.frames - logged} of {prog.frames} particle "
                                   f"frames asked for are not in the log")
        result.progress = {"steps": prog.step, "sim_time": prog.sim_time, "wall_s": prog.wall_s,
                           "particles": prog.particles} if prog else {}
        return result
    except RunFailed as e:
        for sig in handlers:  # stopping takes seconds: a Ctrl-C now must not cut the footer
            signal.signal(sig, signal.SIG_IGN)
        result.failed, result.message, result.unstable = e.component, str(e), e.unstable
        mon.poll()
        with mon.lock:
            result.last_step = max(mon.last.values())
        say(f"\nditch: run aborted: {e}")
        stack.stop_all("abort", str(e))
        return result
    except Interrupted as e:
        # a second signal while stopping is ignored: the recorder must get to its footer
        for sig in handlers:
            signal.signal(sig, signal.SIG_IGN)
        mon.poll()
        with mon.lock:
            result.last_step = max(mon.last.values())
        result.failed, result.interrupted = "launcher", e.code
        if bar is not None:
            bar.done()
        stack.stop_all("stop", str(e))
        bad_log = check_log(stack, log, -1)
        result.message = (f"{e} at step {result.last_step}; the services were stopped and "
                          + ("the log is complete up to there" if not bad_log else bad_log))
        say(f"\nditch: {result.message}")
        return result
    finally:
        for sig in handlers:
            signal.signal(sig, signal.SIG_IGN)
        result.wall_s = time.monotonic() - t_start
        stack.kill_leftovers()
        if scene.checkpoint:
            commit_checkpoint(final=True)
        for sub in mon.subs:
            try:
                sub.undeclare()
            except Exception:
                pass
        session.close()
        for sig, h in handlers.items():  # restored last: cleanup above runs whatever comes
            signal.signal(sig, h)
