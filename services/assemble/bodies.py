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
    vel = cfg.velocity or (0.0,) * dim  # a fixed or prescribed body's comes from its motion
    if dim == 2:
        fixed = ("y", "roll", "yaw") + tuple(DOF_2D[f] for f in cfg.fixed)
        x3 = (cfg.center[0], 0.0, cfg.center[1])
        v3 = (vel[0], 0.0, vel[1])
    else:
        fixed, x3, v3 = cfg.fixed, cfg.center, vel
    try:
        props = cfg.shape.mass_properties(cfg.body_mass, cfg.inertia or None)
    except ShapeError as e:
        raise SceneError(f"body ({cfg.shape.name}): {e.key}: {e}") from None
    body = rigid_body.make_body(props, fixed=fixed, added_mass=cfg.added_mass)
    return body, rigid_body.initial_state(x3, v=v3, q=pitch_quaternion(cfg.pitch, dim))


def motion_of(cfg: BodyConfig, dim: int):
    """The prescribed motion of a fixed or prescribed body (rigid_body.motion.Prescribed), or
    None for a free one."""
    from rigid_body import motion
    if cfg.motion == "free":
        return None
    if cfg.motion == "fixed":
        return motion.fixed(dim)
    signals = {}
    for name, form, data in cfg.prescribed:
        n = 1 if name == "pitch" else dim
        if form == "constant":
            signals[name] = motion.constant(data)
        elif form == "table":
            rows = np.asarray(data, float)
            signals[name] = motion.table(rows[:, 0], rows[:, 1:])
        else:  # the scene resolved it to a spec that finds it from anywhere
            from ..scene.parse import import_callable
            f, _ = import_callable("<scene>", f"body ({cfg.shape.name}).prescribed.{name}", data, "")
            signals[name] = motion.from_callable(f, n)
    return motion.Prescribed(dim, **signals)


class Kinematics:
    """Advances a fixed or prescribed body: its state is the motion's at each step's end time
    (the loads do not move it)."""

    def __init__(self, motion, state0: rigid_body.BodyState, pitch0: float):
        self.motion, self.x0, self.pitch0 = motion, state0.x.copy(), pitch0

    def initial(self) -> rigid_body.BodyState:
        from rigid_body.motion import state_at
        return state_at(self.motion, self.x0, self.pitch0, 0.0)

    def step(self, state, t: float, dt: float) -> rigid_body.BodyState:
        from rigid_body.motion import state_at
        return state_at(self.motion, self.x0, self.pitch0, t + dt, previous=state, dt=dt)


def kinematics_of(cfg: BodyConfig, dim: int, state0):
    """A Kinematics for a fixed or prescribed body, None for a free one."""
    m = motion_of(cfg, dim)
    return None if m is None else Kinematics(m, state0, cfg.pitch)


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
