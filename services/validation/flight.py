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
    """Max |error| of pitch, roll [deg] and descent rate [m/s] against the controller's targets
    over the last `window` seconds, and their means."""
    from rotor.controller import Controller, attitude
    ctl = Controller()  # its axes are the scene's one nose and up (parse_flight.unify_axes)
    ctl.initialise(dict(scene.controller.param_dict))
    ctl.start(states[0])
    sel = ts >= ts[-1] - window - 1e-12
    if not sel.any():
        raise ValueError("no body states in the window")
    rows = []
    for s in (st for st, keep in zip(states, sel) if keep):
        w = rigid_body.quaternion.to_matrix(s.q) @ s.omega
        pitch, roll, _, _ = attitude(s.q, w, ctl.forward, ctl.up)
        rows.append((math.degrees(pitch - ctl.target[0]), math.degrees(roll - ctl.target[1]),
                     -s.v[2] - ctl.target[2]))
    e = np.array(rows)
    return {"pitch_deg": float(np.abs(e[:, 0]).max()), "roll_deg": float(np.abs(e[:, 1]).max()),
            "descent_mps": float(np.abs(e[:, 2]).max()), "pitch_mean_deg": float(e[:, 0].mean()),
            "roll_mean_deg": float(e[:, 1].mean()), "descent_mean_mps": float(e[:, 2].mean()),
            "targets": [math.degrees(ctl.target[0]), math.degrees(ctl.target[1]), ctl.target[2]]}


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


def approach_from_log(path, window=1.0) -> dict:
    """The hold errors of a recorded run over the `window` seconds before the fuselage touched
    the water (the contact the rotor service logged on rotor/state)."""
    from ..logs.read import by_topic, records, scene_of
    scene = scene_of(path)
    if scene.controller is None:
        raise ValueError(f"{path}: the recorded scene has no [controller]: no targets to hold")
    recs, _ = records(path)
    rotor = by_topic(recs, "/rotor/state")
    contact = next((r.msg.sim_time for r in rotor if r.msg.in_contact), None)
    states = [rigid_body.BodyState(np.array([m.position.x, m.position.y, m.position.z]),
                                   np.array([m.orientation.w, m.orientation.x, m.orientation.y, m.orientation.z]),
                                   np.array([m.velocity.x, m.velocity.y, m.velocity.z]),
                                   _body_rate(m))
              for m in (r.msg for r in by_topic(recs, "/body/state"))]
    ts = np.array([m.msg.sim_time for m in by_topic(recs, "/body/state")])
    end = contact if contact is not None else ts[-1]
    keep = ts <= end + 1e-12
    e = hold_errors(scene, ts[keep], [s for s, k in zip(states, keep) if k], window)
    return dict(e, contact_time=contact, window=[float(max(end - window, 0.0)), float(end)])


def _body_rate(m):
    """The body-frame angular velocity of a BodyState message (it carries the world one)."""
    q = np.array([m.orientation.w, m.orientation.x, m.orientation.y, m.orientation.z])
    w = np.array([m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z])
    return rigid_body.quaternion.to_matrix(q).T @ w


if __name__ == "__main__":  # python -m services.validation.flight RUN.mcap
    import json
    import sys
    from ..logs.read import LogError
    if len(sys.argv) != 2:
        sys.exit("usage: python -m services.validation.flight RUN.mcap")
    try:
        print(json.dumps(approach_from_log(sys.argv[1]), indent=1))
    except (LogError, ValueError, OSError) as e:
        sys.exit(f"error: {e}")
