"""Drive a run in this process (no Zenoh, no log): progress, conservation monitors and the
summary that `ditch run --in-process` prints (the SPH service prints the same summary)."""
import sys
import time

import numpy as np

from sph_engine.diagnostics import monitors
from sph_engine.kinds import BODY, FLUID
from sph_engine.solver import Run, advance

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
        f"fluid mass  {mass:.6g} kg (total mass change since start {p.mass.sum() - run.mass0:.1e} kg)",
        f"max speed   {float(np.sqrt((p.vel[:, fluid] ** 2).sum(0)).max()):.3f} m/s",
    ])


def run_scene(scene: Scene, stream=sys.stderr) -> Run:
    """Build and run a scene to its end time with a progress line; returns the finished run."""
    run = build_run(scene)
    t0 = time.perf_counter()
    advance(run, scene.time.end, max_steps=1)  # compile (or load from cache) outside the timing
    run.stats["first_step_s"] = time.perf_counter() - t0
    run.wall_s, run.wall_steps = 0.0, 0
    inside = inside_bodies(scene, run.bodies, scene.sph.dp)
    run.stats["monitors"] = [monitors(run, scene.tank_size, inside)]
    bar = Progress(scene.time.end, stream)
    advance(run, scene.time.end, progress=bar, output_dt=scene.time.output_every,
            on_output=lambda r: None)
    run.stats["monitors"].append(monitors(run, scene.tank_size, inside))
    bar(run)
    bar.done()
    return run
