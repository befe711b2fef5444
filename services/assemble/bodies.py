"""Scene bodies -> the rigid_body library: mass properties, initial state, held degrees of
freedom, accelerometer points, and the 'inside a body' test of the monitors. Numba-free: the body
and rotor services use it without loading the SPH engine."""
import numpy as np

import rigid_body
from sph_engine.shapes import ShapeError, pitch_quaternion

from ..scene import BodyConfig, SceneError

DOF_2D = {"x": "x", "z": "z", "rotation": "pitch"}


def rigid_body_of(cfg: BodyConfig, dim: int):
    """rigid_body Body and initial state of a scene body (2D: the (x, z) plane, per metre)."""
    if dim == 2:
        fixed = ("y", "roll", "yaw") + tuple(DOF_2D[f] for f in cfg.fixed)
        x3 = (cfg.center[0], 0.0, cfg.center[1])
        v3 = (cfg.velocity[0], 0.0, cfg.velocity[1])
    else:
        fixed, x3, v3 = cfg.fixed, cfg.center, cfg.velocity
    try:
        props = cfg.shape.mass_properties(cfg.body_mass, cfg.inertia or None)
    except ShapeError as e:
        raise SceneError(f"body ({cfg.shape.name}): {e.key}: {e}") from None
    body = rigid_body.make_body(props, fixed=fixed, added_mass=cfg.added_mass)
    return body, rigid_body.initial_state(x3, v=v3, q=pitch_quaternion(cfg.pitch, dim))


def accelerometer_points(cfg: BodyConfig):
    """Names and body-frame positions (3D, about the CG) of the body's virtual accelerometers;
    positions are given in the shape's own coordinates (a mesh's: mesh coordinates)."""
    if not cfg.accelerometers:
        return [], np.zeros((0, 3))
    origin = np.zeros(3)
    o = cfg.shape.origin
    origin[[0, 2] if o.size == 2 else slice(None)] = o
    names = [n for n, _ in cfg.accelerometers]
    return names, np.array([np.asarray(p, float) - origin for _, p in cfg.accelerometers])


def inside_bodies(scene, links, dp: float):
    """pos (dim, M) -> mask of points more than dp/2 inside any body (past the centres of its
    outer particle layer) at the links' current poses; None without bodies."""
    if not links:
        return None

    def test(pos):
        mask = np.zeros(pos.shape[1], bool)
        for cfg, b in zip(scene.bodies, links):
            x, rot, _, _ = b.pose()
            local = rot.T @ (pos - np.asarray(x)[:, None])
            mask |= cfg.shape.inside(local, 0.5 * dp)
        return mask
    return test
