"""Checkpoints of a co-simulation run, and the schedule that takes them.

A checkpoint at step K is the state of every service at the start of step K: the fluid's
particles and clocks (sph), the body's state and clocks (body), the rotor model's memory
(rotor, where the model has save_state/restore_state). The services agree on K without any
extra message: the SPH service decides one step ahead (`Schedule.due`) and says so on the
loads of step K-1 (`Loads.checkpoint`); the body saves after integrating to K and marks state K
(`BodyState.checkpoint`), which tells the rotor. So a checkpoint is consistent by construction.

On disk, under the run folder:

    checkpoint/step-000001234/sph.npz, body.npz, rotor.npz    one file per service
    checkpoint/latest.json                                    the newest complete set

Each file is written to a temporary name, flushed to disk and renamed into place, so a file
that exists is whole. The launcher (`commit`) writes latest.json once every service's file of a
step is there and the recorder has flushed the log past that step, and only then removes the
older sets: the previous checkpoint stays until the new one is complete and covered by the log.
`ditch resume RUN_DIR` continues from the set latest.json names, so the resumed segment
follows on from the old log without a hole.
"""
import json
import os
import shutil
import time
from pathlib import Path

import numpy as np

FOLDER = "checkpoint"
LATEST = "latest.json"


class CheckpointError(ValueError):
    """No usable checkpoint, or one that does not fit the run; names the file."""


def step_dir(run_dir, step: int) -> Path:
    return Path(run_dir) / FOLDER / f"step-{int(step):09d}"


def _atomic_write(path: Path, write) -> int:
    """write(file) to a temporary file, fsync, rename over path; returns the size in bytes."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        write(f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path.stat().st_size


def _encode(obj):
    """JSON with numpy arrays and scalars kept (tagged), for rotor model state."""
    if isinstance(obj, np.ndarray):
        return {"__ndarray__": obj.tolist(), "dtype": str(obj.dtype)}
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot checkpoint a {type(obj).__name__}")


def _decode(d):
    if "__ndarray__" in d:
        return np.asarray(d["__ndarray__"], dtype=d["dtype"])
    return d


def save(run_dir, step: int, component: str, arrays: dict, info: dict) -> tuple:
    """One service's state at the start of `step`: arrays (numpy) and info (JSON-able, numpy
    arrays allowed). Returns (path, bytes, seconds)."""
    t0 = time.perf_counter()
    path = step_dir(run_dir, step) / f"{component}.npz"
    payload = dict(arrays)
    payload["__info__"] = np.array(json.dumps(dict(info, step=int(step)), default=_encode))
    size = _atomic_write(path, lambda f: np.savez(f, **payload))
    return path, size, time.perf_counter() - t0


def save_or_warn(run_dir, step: int, component: str, arrays: dict, info: dict) -> bool:
    """save(), said in the service's log: a failure to write (a full disk, a value a checkpoint
    cannot hold) costs that checkpoint, not the run. True when it was written."""
    try:
        _, size, secs = save(run_dir, step, component, arrays, info)
    except (OSError, ValueError, TypeError) as e:
        print(f"{component}: WARNING: checkpoint of step {step} not written: {e}", flush=True)
        return False
    t = f" (t = {info['t']:.6g} s)" if "t" in info else ""
    print(f"{component}: checkpoint of step {step}{t}: {size} bytes in {secs:.3f} s", flush=True)
    return True


def load(run_dir, step: int, component: str, arrays: bool = True) -> tuple:
    """(arrays, info) of one service's checkpoint file; arrays=False leaves them on disk (npz
    members load lazily) and gives ({}, info)."""
    path = step_dir(run_dir, step) / f"{component}.npz"
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files if k != "__info__"} if arrays else {}
            info = json.loads(str(z["__info__"]), object_hook=_decode)
    except Exception as e:  # missing, cut short (a bad zip), not ours
        raise CheckpointError(f"{path}: not a readable checkpoint ({type(e).__name__}: {e})") from None
    if info.get("step") != step:
        raise CheckpointError(f"{path}: holds step {info.get('step')}, expected {step}")
    return data, info


def load_info(run_dir, step: int, component: str) -> dict:
    """Only the info of a checkpoint file."""
    return load(run_dir, step, component, arrays=False)[1]


def discard_after(run_dir, step: int) -> None:
    """Remove every set newer than `step`: what a killed run saved after its last commit. A
    resumed run starts from `step`; those sets belong to a trajectory it may not repeat, and
    must never be committed later."""
    for d in (Path(run_dir) / FOLDER).glob("step-*"):
        try:
            newer = int(d.name[5:]) > step
        except ValueError:
            continue
        if newer:
            shutil.rmtree(d, ignore_errors=True)


def complete_steps(run_dir, components) -> list:
    """Steps (ascending) for which every component has its file."""
    root = Path(run_dir) / FOLDER
    out = []
    for d in sorted(root.glob("step-*")) if root.is_dir() else ():
        try:
            k = int(d.name[5:])
        except ValueError:
            continue
        if all((d / f"{c}.npz").is_file() for c in components):
            out.append(k)
    return out


def commit(run_dir, components, known=None, upto=None, frames=None):
    """Record the newest complete set the log covers in latest.json and remove the older sets
    (never that one, nor a newer one still being written or not yet covered). The log covers
    step K when it holds the messages of every step before K: the recorder has flushed a step
    >= upto >= K, and (frames: particle frames it has written) every frame the SPH service sent
    before it saved K. Returns the committed step, or `known` when there is none newer."""
    k, info = None, None
    for cand in reversed(complete_steps(run_dir, components)):
        if known is not None and cand <= known:
            break
        if upto is not None and cand > upto:
            continue
        inf = load_info(run_dir, cand, "sph")
        if frames is not None and inf.get("frames_sent_segment", 0) > frames:
            continue
        k, info = cand, inf
        break
    if k is None:
        return known
    _atomic_write(Path(run_dir) / FOLDER / LATEST, lambda f: f.write(json.dumps(
        {"step": k, "sim_time": info["t"], "components": list(components),
         "written": time.strftime("%Y-%m-%dT%H:%M:%S%z")}, indent=1).encode()))
    for d in (Path(run_dir) / FOLDER).glob("step-*"):
        try:
            older = int(d.name[5:]) < k
        except ValueError:
            continue
        if older:
            shutil.rmtree(d, ignore_errors=True)
    return k


def committed(run_dir, components):
    """The step latest.json names, if its set is complete, else None (what resume uses: the
    newest checkpoint the log covers)."""
    try:
        k = int(json.loads((Path(run_dir) / FOLDER / LATEST).read_text())["step"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return k if k in complete_steps(run_dir, components) else None


class Schedule:
    """When to checkpoint: at steps that are multiples of every_steps, and at the first step
    after every_minutes of wall time since the last one (or the start); never at the step a run
    started or resumed from (that state is on disk already)."""

    def __init__(self, cfg, start_step: int = 0):
        self.every_steps, self.every_s = int(cfg.every_steps), 60.0 * float(cfg.every_minutes)
        self.start_step = start_step
        self.last_wall = time.monotonic()
        self.pending = None  # the step chosen for the next checkpoint

    def due(self, next_step: int) -> bool:
        """Decide, one step ahead, whether `next_step` is a checkpoint (remembered in
        `pending` until `taken`)."""
        if self.pending is not None or next_step <= self.start_step:
            return self.pending == next_step
        by_steps = self.every_steps > 0 and next_step % self.every_steps == 0
        by_wall = self.every_s > 0 and time.monotonic() - self.last_wall >= self.every_s
        if by_steps or by_wall:
            self.pending = next_step
        return self.pending == next_step

    def taken(self) -> None:
        self.pending = None
        self.last_wall = time.monotonic()

    def cut_now(self, step: int, decided_ahead: bool) -> bool:
        """Whether to save at `step` now. decided_ahead: the decision was made (and told the
        other services) one step before, by `due`; only that decision counts then, or a wall
        clock passing its mark in between would make this service save alone."""
        return self.pending == step if decided_ahead else self.due(step)


# --- what each service saves ---------------------------------------------------------------

_PARTICLE_FIELDS = ("pos", "vel", "rho", "mass", "kind", "pid")
_HISTORY = ("vel_hist", "rho_hist")
_RUN_CLOCKS = ("t", "t_last", "step", "dt", "dt_limit", "dt_cfl", "wall_s", "wall_steps", "mass0",
               "next_output")


def fluid_state(run) -> tuple:
    """(arrays, info) of an SPH run between two steps: every particle array in its current
    (cell-sorted) order, so the next step sorts, searches and sums exactly as it would have,
    the per-particle body wrench of the last coupling (section loads), and the run's clocks."""
    arrays = {f: getattr(run.p, f) for f in _PARTICLE_FIELDS}
    for i, w in enumerate(run.wrench_scratch):
        arrays[f"wrench{i}"] = w
    for name, a in zip(_HISTORY, run.history):  # Verlet / leap-frog: v and rho of n-1 (n-1/2)
        arrays[name] = a
    if run.work.tau.size:  # SPS: the stress the next evaluation takes
        arrays["sps_tau"] = run.work.tau
    if run.nlist is not None and run.nlist.builds:  # the Verlet list's build positions
        arrays["list_ref"] = run.nlist.ref
    return arrays, {k: getattr(run, k) for k in _RUN_CLOCKS}


def restore_fluid(run, arrays: dict, info: dict, where: str = "checkpoint") -> None:
    """Put a saved fluid state into a run built from the same scene."""
    from sph_engine.particles import Particles
    p = run.p
    for f in _PARTICLE_FIELDS:
        a = arrays.get(f)
        ref = getattr(p, f)
        if a is None or a.shape != ref.shape or a.dtype != ref.dtype:
            raise CheckpointError(
                f"{where}: particle field {f!r} is {None if a is None else (a.shape, str(a.dtype))}"
                f", the scene makes {(ref.shape, str(ref.dtype))}: not a checkpoint of this scene")
    if not np.array_equal(np.sort(arrays["pid"]), np.sort(p.pid)):
        raise CheckpointError(f"{where}: its particle ids are not the scene's")
    run.p = Particles(**{f: np.ascontiguousarray(arrays[f]) for f in _PARTICLE_FIELDS})
    for i, w in enumerate(run.wrench_scratch):
        if f"wrench{i}" in arrays and arrays[f"wrench{i}"].shape == w.shape:
            w[:] = arrays[f"wrench{i}"]
    if run.history and run.history[1].size:
        saved = [arrays.get(name) for name in _HISTORY]
        if any(a is None or a.shape != h.shape for a, h in zip(saved, run.history)):
            raise CheckpointError(f"{where}: no {run.opts.integrator} history (v, rho of the step "
                                  f"before) of this scene's shape: saved by another integrator?")
        run.history = tuple(np.ascontiguousarray(a, float) for a in saved)
    if run.work.tau.size:
        tau = arrays.get("sps_tau")
        if tau is None or tau.shape != run.work.tau.shape:
            raise CheckpointError(f"{where}: no SPS stress of this scene's shape: saved by a run "
                                  f"without sph.viscosity = 'laminar-sps'?")
        run.work.tau[:] = tau
    if run.nlist is not None and "list_ref" not in arrays:
        run.nlist.builds = 0  # saved without a list (by a cell-list run): build one first
    if run.nlist is not None and "list_ref" in arrays:
        from sph_engine.solver import restore_list
        ref = arrays["list_ref"]
        if ref.shape != run.nlist.ref.shape:
            raise CheckpointError(f"{where}: Verlet-list positions of shape {ref.shape}, the scene "
                                  f"makes {run.nlist.ref.shape}")
        try:
            restore_list(run, np.ascontiguousarray(ref, float))
        except ValueError as e:
            raise CheckpointError(f"{where}: {e}") from None
    for k in _RUN_CLOCKS:
        setattr(run, k, type(getattr(run, k))(info[k]))
    for b in run.bodies:  # links whose pose is a function of time (wave makers)
        if hasattr(b, "resume_at"):
            b.resume_at(run.t)


_BODY_FIELDS = ("x", "q", "v", "omega", "acc", "alpha")


def body_state(state) -> dict:
    return {f: np.asarray(getattr(state, f), float) for f in _BODY_FIELDS}


def restore_body(arrays: dict):
    import rigid_body
    return rigid_body.BodyState(**{f: np.array(arrays[f], float) for f in _BODY_FIELDS})
