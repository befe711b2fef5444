"""Drive a run in this process (no Zenoh, no log): progress, conservation monitors and the
summary that `ditch run --in-process` prints (the SPH service prints the same summary)."""
import time

import numpy as np

from sph_engine.diagnostics import monitors
from sph_engine.kinds import BODY, FLUID
from sph_engine.solver import STEP_WINDOW, Run, advance, restart_wall_clock

from ..scene import Scene
from .bodies import inside_bodies
from .progress import Progress
from .run import build_run


def monitor_line(first: dict, last: dict) -> str:
    e0 = first["kinetic"] + first["potential"]
    e1 = last["kinetic"] + last["potential"]
    return (f"monitors    fluid mass {last['fluid_mass']:.6g} kg (change {last['fluid_mass'] - first['fluid_mass']:.1e}), "
            f"fluid energy {e1:.6g} J ({100 * (e1 - e0) / max(abs(e0), 1e-30):+.3f} %), "
            f"leaked {last['leaked']}, inside a body {last['inside_body']}")


def summary(run: Run) -> str:
    p = run.p
    fluid = p.kind == FLUID
    n_body = int((p.kind == BODY).sum())
    ps = p.n * run.wall_steps / run.wall_s if run.wall_s > 0 else 0.0
    mass = float(p.mass[fluid].sum())
    return "\n".join([
        f"particles   {p.n} ({int(fluid.sum())} fluid, {p.n - int(fluid.sum()) - n_body} wall, {n_body} body)",
        f"sim time    {run.t:.4f} s in {run.step} steps (last dt {run.dt:.3e} s, {run.dt_limit} limit)",
        f"wall time   {run.wall_s:.2f} s stepping, {ps:,.0f} particle-steps/s",
        *step_time_line(run),
        f"fluid mass  {mass:.6g} kg (total mass change since start {p.mass.sum() - run.mass0:.1e} kg)",
        f"max speed   {float(np.sqrt((p.vel[:, fluid] ** 2).sum(0)).max()):.3f} m/s",
    ])


def step_time_line(run: Run) -> list:
    """The step's wall time: mean, median and the fastest fifth (20th percentile) of its
    STEP_WINDOW-step windows (the steps since the wall clock's last restart; a partial window
    at the end is left out). On a machine whose speed drifts within a run (this one: up to 2x
    over seconds), the fastest fifth compares two runs at the same machine speed better than
    their totals do. [] with fewer than five windows."""
    if len(run.step_windows) < 5:
        return []
    # all three over the same steps: the windows (this segment's, after a resume)
    ms = 1e3 * np.asarray(run.step_windows) / STEP_WINDOW
    return [f"step time   {ms.mean():.3f} ms mean, "
            f"{np.median(ms):.3f} median, {np.quantile(ms, 0.2):.3f} ms in the fastest fifth "
            f"of its {len(ms)} windows of {STEP_WINDOW} steps"]


def timed_run(scene: Scene, on_output=None, output_dt=None, quiet=False, label=None,
              stream=None, before_stepping=None, on_step=None):
    """Build and run a scene to its end; returns (run, first_step_s). The first step (compiling,
    or loading the numba cache) is timed apart from the stepping; before_stepping(run) is
    called between them; on_step(run) after every step (the step-0 state included, so a probe
    log starts at t = 0)."""
    from .baton import chain, from_env
    on_step = chain(on_step, from_env())  # (a paired benchmark's turns; None otherwise)
    run = build_run(scene)
    if on_step is not None:
        on_step(run)
    t0 = time.perf_counter()
    advance(run, scene.time.end, max_steps=1, on_output=on_output, output_dt=output_dt,
            on_step=on_step)
    first_step_s = time.perf_counter() - t0
    restart_wall_clock(run)
    if before_stepping is not None:
        before_stepping(run)
    label = f"{scene.name} dp={scene.sph.dp:g} " if label is None else label
    bar = None if quiet else Progress(scene.time.end, stream, label=label)
    advance(run, scene.time.end, on_output=on_output, output_dt=output_dt, progress=bar,
            on_step=on_step)
    if bar is not None:
        bar(run)
        bar.done()
    return run, first_step_s


def run_scene(scene: Scene, stream=None) -> Run:
    """Build and run a scene to its end time with a progress line and the conservation
    monitors at start and end; returns the finished run."""
    inside = []

    def start(run):
        inside.append(inside_bodies(scene, run.bodies, scene.sph.dp))
        run.stats["monitors"] = [monitors(run, scene.tank_size, inside[0])]
    run, first_step_s = timed_run(scene, label="", stream=stream, before_stepping=start)
    run.stats["first_step_s"] = first_step_s
    run.stats["monitors"].append(monitors(run, scene.tank_size, inside[0]))
    return run
