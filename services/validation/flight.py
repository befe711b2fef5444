"""Flight without water: the scene's body, rotor, controller and airframe integrated alone (no
SPH), the same functions the stack runs. `ditch validate approach`: the trimmed approach of
heli-ditch-forward held for its flight time, the attitude and descent-rate errors over the last
second (the check before the water is reached)."""
import math
import time

import numpy as np

import rigid_body

from .common import case_scene
from .registry import case

SCENE = "heli-ditch-forward"
BOUNDS = {"pitch_deg": 0.5, "roll_deg": 0.5, "descent_mps": 0.05}  # the hold's gate


def fly(scene, t_end, dt=1e-3, level=-math.inf):
    """Integrate the first body in the air from its start to t_end with the rotor (and its
    controller) and the airframe; the water at `level` (default: none). Returns (times, states,
    rotor reports)."""
    from ..assemble.bodies import rigid_body_of
    from ..assemble.link import gravity_3d, with_airframe
    from ..assemble.rotor import rotor_of
    body, state = rigid_body_of(scene.bodies[0], scene.dim)
    wrench = rotor_of(scene, body)
    g3 = gravity_3d(scene.sph.gravity, scene.dim)
    ts, states, reports = [], [], []
    t = 0.0
    for k in range(int(round(t_end / dt)) + 1):
        t = k * dt
        rf, rm = wrench(t, state, level) if wrench is not None else (None, None)
        rf, rm = with_airframe(scene.airframe, state, rf, rm)
        ts.append(t)
        states.append(state)
        reports.append(dict(wrench.flight.last) if wrench is not None else {})
        total = body.props.mass * g3 + (rf if rf is not None else 0.0)
        state = rigid_body.step(state, body, total, rm if rm is not None else np.zeros(3), dt)
    return np.array(ts), states, reports


def hold_errors(scene, ts, states, window=1.0):
    """The controller's hold errors over the last `window` seconds (rotor.controller)."""
    from rotor.controller import hold_errors as errors
    return errors(scene.controller.param_dict, ts, states, window)


@case(name="approach", scene=SCENE,
      reference="the flight controller's targets (pitch, roll, descent rate) of heli-ditch-forward",
      gate=f"over the last second of a 2 s approach in the air: |pitch error| <= "
           f"{BOUNDS['pitch_deg']} deg, |roll error| <= {BOUNDS['roll_deg']} deg, |descent-rate "
           f"error| <= {BOUNDS['descent_mps']} m/s",
      dps=(None,), dim=3, takes_set=True,
      summary="the trimmed approach held by the flight controller, in the air (no SPH)")
def approach(dps, quiet=False, overrides=None, plot=None) -> dict:
    scene = case_scene(SCENE, None, overrides)
    t0 = time.perf_counter()
    ts, states, reports = fly(scene, 2.0)
    wall = time.perf_counter() - t0
    e = hold_errors(scene, ts, states)
    ok = all(e[k] <= b for k, b in BOUNDS.items())
    speed = [float(np.linalg.norm(s.v[:2])) for s in (states[0], states[-1])]
    last = reports[-1]
    row = {"dp": 0.0, "particles": 0, "steps": len(ts) - 1, "wall_s": round(wall, 3),
           "error": e["pitch_deg"], "passed": ok, **e, "speed_start": speed[0], "speed_end": speed[1],
           "collective": last.get("collective"), "cyclic_long": last.get("cyclic_long"),
           "cyclic_lat": last.get("cyclic_lat"), "thrust": last.get("thrust")}
    return {"runs": [row], "passed": ok,
            "columns": (("roll_deg", "roll", "9.4f"), ("descent_mps", "descent", "9.4f")),
            "notes": [f"error = max |pitch error| [deg] over the last 1 s; targets pitch "
                      f"{e['targets'][0]:.2f} deg, roll {e['targets'][1]:.2f} deg, descent "
                      f"{e['targets'][2]:.3f} m/s; horizontal speed {speed[0]:.3f} -> {speed[1]:.3f} m/s "
                      f"(not held); controls at the end: collective {row['collective']:+.3f}, cyclic "
                      f"long {row['cyclic_long']:+.3f}, lat {row['cyclic_lat']:+.3f} deg"]}
