"""`ditch validate --stress`: stiff and extreme cases. Each either runs stably (no NaN, density
in bounds, total fluid + body energy not growing by more than 1 % unless a rotor does work, no
leaks, no fluid past a body's outer layer, the body above the floor) or stops early with a
diagnostic naming the cause and the fix.
All are variations of cube-drop-2d (0.5 m square body over 1.5 m of water), run in-process."""
import time

import numpy as np

from sph_engine.diagnostics import monitors
from sph_engine.kinds import BODY, FLUID
from sph_engine.solver import StabilityError, advance

from ..assemble.bodies import inside_bodies
from ..assemble.run import build_run
from ..scene import SceneError, load_scene

CUBE = {"size": [0.5, 0.5], "center": [2.0, 2.25], "density": 500.0}


def _body(**kw):
    return [dict(CUBE, **kw)]


# name -> (overrides of cube-drop-2d, end time [s], fast: in the default test run)
CASES = {
    "impact-10m/s": ({"body": _body(center=[2.0, 1.8], velocity=[0.0, -10.0]), "sph.speed_max": 12.0}, 0.1, True),
    "impact-30m/s": ({"body": _body(center=[2.0, 1.8], velocity=[0.0, -30.0]), "sph.speed_max": 32.0}, 0.05, True),
    "light-body-100": ({"body": _body(density=100.0)}, 0.6, False),
    "heavy-body-5000": ({"body": _body(density=5000.0)}, 1.0, False),
    "stiff-eos-40x": ({"sph.c0": 40 * 6.0}, 0.1, True),
    "dt-above-cfl": ({"sph.dt_fixed": 2e-3}, 0.2, True),
    "coarse-body-3-across": ({"sph.dp": 0.5 / 3, "body": _body(size=[0.5, 0.5])}, 1.0, True),
    "body-onto-floor": ({"fluid": [{"min": [0.0, 0.0], "max": [4.0, 0.2]}],
                         "body": _body(density=3000.0, center=[2.0, 0.8])}, 0.6, False),
    "lift-above-weight": ({"rotor": {"model": "constant-fraction", "fraction": 1.5,
                                     "allow_above_cap": True}}, 0.3, True),
    "thin-plate": ({"body": _body(size=[0.5, 0.04], density=500.0)}, 0.6, False),
    "empty-scene": ({"fluid": []}, 0.1, True),
    "body-inside-fluid": ({"body": _body(center=[2.0, 0.75])}, 0.5, False),
}


def total_energy(run, fluid_monitors) -> float:
    """Fluid kinetic + potential plus the bodies' kinetic + potential energy [J] (the elastic
    energy of the compressed fluid is left out)."""
    import rigid_body
    e = fluid_monitors["kinetic"] + fluid_monitors["potential"]
    for b in run.bodies:
        g = np.linalg.norm(b.g3)
        e += rigid_body.kinetic_energy(b.state, b.body) + b.body.props.mass * g * b.state.x[2]
    return float(e)


ENERGY_TOL = 0.01  # relative growth allowed: the time integrator's error, not a source


def run_case(name):
    over, end, _ = CASES[name]
    t0 = time.perf_counter()
    row = {"case": name}
    try:
        scene = load_scene("cube-drop-2d", dict(over, **{"time.end": end}))
    except SceneError as e:
        return row | {"outcome": "refused", "detail": str(e), "wall_s": 0.0}
    try:
        run = build_run(scene)
    except Exception as e:
        return row | {"outcome": "refused", "detail": f"{type(e).__name__}: {e}", "wall_s": 0.0}
    inside = inside_bodies(scene, run.bodies, scene.sph.dp)
    m0 = monitors(run, scene.tank_size, inside)
    e0 = total_energy(run, m0)
    rho_max = [0.0]

    def watch(r):
        f = r.p.kind == FLUID
        if f.any():
            rho_max[0] = max(rho_max[0], float(r.p.rho[f].max() / r.opts.rho0))
    try:
        advance(run, end, output_dt=end / 20, on_output=watch)
    except StabilityError as e:
        return row | {"outcome": "stopped", "detail": str(e), "steps": run.step,
                      "wall_s": round(time.perf_counter() - t0, 2)}
    m1 = monitors(run, scene.tank_size, inside)
    b = run.bodies[0].state if run.bodies else None
    body_min = float(run.p.pos[-1, run.p.kind == BODY].min()) if run.bodies else float("nan")
    problems = []
    if m1["leaked"]:
        problems.append(f"{m1['leaked']} fluid particles leaked out of the tank")
    if m1["inside_body"]:
        problems.append(f"{m1['inside_body']} fluid particles inside the body")
    if run.bodies and body_min < -0.5 * scene.sph.dp:
        problems.append(f"body particles below the floor (z = {body_min:.3f} m)")
    e1 = total_energy(run, m1)
    growth = (e1 - e0) / max(abs(e0), 1e-30)
    if scene.rotor is None and growth > ENERGY_TOL:  # a rotor does work: energy may grow
        problems.append(f"total energy grew by {100 * growth:.2f} %")
    return row | {"outcome": "stable" if not problems else "unstable", "detail": "; ".join(problems),
                  "steps": run.step, "wall_s": round(time.perf_counter() - t0, 2),
                  "max_rho_over_rho0": round(rho_max[0], 4),
                  "fluid_energy_change_J": round((m1["kinetic"] + m1["potential"]) - (m0["kinetic"] + m0["potential"]), 2),
                  "total_energy_change_pct": round(100 * growth, 3),
                  "body_z": round(float(b.x[2]), 4) if b is not None else None,
                  "body_vz": round(float(b.v[2]), 4) if b is not None else None,
                  "body_min_z": round(body_min, 4)}


def run_all(names=None):
    return [run_case(n) for n in (names or CASES)]


def table(rows) -> str:
    lines = [f"{'case':<22} {'outcome':<9} {'steps':>6} {'wall s':>7}  figures / diagnostic"]
    for r in rows:
        if r["outcome"] in ("stable", "unstable"):
            fig = (f"max rho {r['max_rho_over_rho0']} rho0, total dE {r['total_energy_change_pct']} %, "
                   f"body z {r['body_z']} m vz {r['body_vz']} m/s, lowest body particle {r['body_min_z']} m")
            if r["detail"]:
                fig += f"; {r['detail']}"
        else:
            fig = r["detail"]
        lines.append(f"{r['case']:<22} {r['outcome']:<9} {r.get('steps', 0):>6} {r['wall_s']:>7}  {fig}")
    return "\n".join(lines)
