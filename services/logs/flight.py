"""A flown approach in a log: the flight controller's hold errors over the second before the
fuselage touched the water (the contact the rotor service logged on rotor/state).

    python -m services.logs.flight RUN.mcap
"""
import numpy as np

import rigid_body
from rigid_body.rotation import matrix
from rotor.controller import hold_errors

from .read import LogError, by_topic, records, scene_of


def approach_from_log(path, window=1.0) -> dict:
    """The hold errors of a recorded run over the `window` seconds before the fuselage touched
    the water (the contact the rotor service logged on rotor/state)."""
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
    e = hold_errors(scene.controller.param_dict, ts[keep], [s for s, k in zip(states, keep) if k], window)
    return dict(e, contact_time=contact, window=[float(max(end - window, 0.0)), float(end)])


def _body_rate(m):
    """The body-frame angular velocity of a BodyState message (it carries the world one)."""
    q = np.array([m.orientation.w, m.orientation.x, m.orientation.y, m.orientation.z])
    w = np.array([m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z])
    return matrix(q).T @ w


if __name__ == "__main__":  # python -m services.logs.flight RUN.mcap
    import json
    import sys
    if len(sys.argv) != 2:
        sys.exit("usage: python -m services.logs.flight RUN.mcap")
    try:
        print(json.dumps(approach_from_log(sys.argv[1]), indent=1))
    except (LogError, ValueError, OSError) as e:
        sys.exit(f"error: {e}")
