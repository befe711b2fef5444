"""The in-process body link: the fluid-body coupling when fluid and bodies share a process,
and the frame conversions (SPH dimension <-> rigid_body's 3D) both sides of the co-simulation use.

The SPH loop talks to each body through a `BodyLink` (sph_engine/solver.py, `prepare`):

    link.geometry                  BodyParticles (body-frame offsets, normals, first pid)
    link.pose() -> (x, R, v, w)    CG position, rotation matrix, CG velocity, angular velocity,
                                   in the SPH dimension (2D: w has one entry, about the
                                   out-of-plane axis, counter-clockwise in the (x, z) plane)
    link.advance(wrench, dt, t)    fluid wrench of step k (2D: fx, fz, m; 3D: fx, fy, fz,
                                   mx, my, mz; moment about the CG, world frame) -> pose k+1
                                   (a remote link has it after its optional wait())

`InProcessBody` calls the rigid_body library once per SPH step (serial explicit coupling). The
co-simulation service replaces it by a link that exchanges the same quantities over Zenoh.
2D runs use the 3D library in the (x, z) plane: y, roll and yaw are held, and a 2D angle theta
(x towards z) is minus the pitch about +y.
"""
import numpy as np

import rigid_body
from rigid_body import quaternion as quat


def angular_velocity_world(state: rigid_body.BodyState) -> np.ndarray:
    return quat.to_matrix(state.q) @ state.omega


def pose_from(x, q, v, omega_w, dim: int):
    """(x, R, v, w) in the SPH dimension from 3D world quantities (what BodyState carries)."""
    r = quat.to_matrix(q)
    if dim == 2:
        return (x[[0, 2]], np.ascontiguousarray(r[np.ix_([0, 2], [0, 2])]), v[[0, 2]],
                np.array([-omega_w[1]]))
    return x, r, v, omega_w


def pose_in_dim(state: rigid_body.BodyState, dim: int):
    """(x, R, v, w) of a 3D rigid-body state in the SPH dimension."""
    return pose_from(state.x, state.q, state.v, angular_velocity_world(state), dim)


def wrench_to_3d(wrench, dim: int):
    """SPH-dimension wrench -> 3D force and moment (world)."""
    if dim == 2:
        fx, fz, m = wrench
        return np.array([fx, 0.0, fz]), np.array([0.0, -m, 0.0])
    return np.asarray(wrench[:3], float), np.asarray(wrench[3:], float)


def gravity_3d(gravity, dim: int) -> np.ndarray:
    g = np.asarray(gravity, float)
    return np.array([g[0], 0.0, g[1]]) if dim == 2 else g


def body_loads(body: rigid_body.Body, fluid_force, g3, rotor_force=None) -> np.ndarray:
    """Total force on the body [N, world]: fluid + weight (+ rotor). One formula for the
    in-process link and the body service, so both give bit-identical trajectories."""
    total = fluid_force + body.props.mass * g3
    if rotor_force is not None:
        total = total + rotor_force
    return total


def with_airframe(airframe, state, rotor_force, rotor_moment):
    """The rotor's wrench plus the fuselage's aerodynamic loads of [airframe] (None: unchanged,
    no work). One formula for the in-process link and the body service."""
    if airframe is None:
        return rotor_force, rotor_moment
    from .rotor import airframe_loads
    af, am = airframe_loads(airframe, state)
    return (af if rotor_force is None else rotor_force + af,
            am if rotor_moment is None else rotor_moment + am)


def hub_probe(state, hub, dim, probe_radius, half_size):
    """(horizontal hub position, probe radius, body footprint box) in the SPH dimension, for
    the free-surface level a rotor sees."""
    r = quat.to_matrix(state.q)
    hub_w = state.x + r @ np.asarray(hub, float)
    horiz = [0] if dim == 2 else [0, 1]
    c = state.x[horiz]
    return hub_w[horiz], probe_radius, (c - half_size, c + half_size)


class InProcessBody:
    """A floating body integrated in the SPH process. geometry: sph_engine.bodies.BodyParticles. gravity: SPH-dimension vector [m/s^2].
    rotor: optional callable (t, state, water_level) -> (force, moment) in world coordinates;
    rotor_probe: (hub offset, probe radius, body half size) for the water level it sees."""

    def __init__(self, geometry, body: rigid_body.Body,
                 state: rigid_body.BodyState, gravity, dim: int, rotor=None, rotor_probe=None,
                 kinematics=None, airframe=None):
        self.geometry, self.body, self.state, self.dim = geometry, body, state, dim
        self.kinematics = kinematics  # a fixed or prescribed body's motion (assemble/bodies.py)
        if kinematics is not None:
            self.state = kinematics.initial()
        self.g3 = gravity_3d(gravity, dim)
        self.rotor, self.rotor_probe = rotor, rotor_probe
        self.airframe = airframe  # the scene's [airframe] (fuselage aerodynamics) or None
        self.water_level = None
        self.last_fluid = None    # the fluid force of the step before (the rotor's contact watch)
        self.history = []  # (t, x, v, acc, fluid force, fluid moment): what a user plots
        if rotor is not None and rotor_probe is not None:
            self.surface_probe = lambda: hub_probe(self.state, rotor_probe[0], self.dim,
                                                   rotor_probe[1], rotor_probe[2])

    def observe_surface(self, step: int, t: float, level: float) -> None:
        self.water_level = level

    def pose(self):
        return pose_in_dim(self.state, self.dim)

    def advance(self, wrench, dt: float, t: float):
        f, m = wrench_to_3d(wrench, self.dim)
        # the rotor sees the water's force of the step before, as the rotor service does
        rf, rm = self.rotor(t, self.state, self.water_level, self.last_fluid) if self.rotor is not None \
            else (None, None)
        self.last_fluid = f
        rf, rm = with_airframe(self.airframe, self.state, rf, rm)
        total = body_loads(self.body, f, self.g3, rf)
        moment = m if rm is None else m + rm
        if self.kinematics is not None:  # the loads do not move it; they are still logged
            self.state = self.kinematics.step(self.state, t, dt)
        else:
            self.state = rigid_body.step(self.state, self.body, total, moment, dt)
        self.history.append((t + dt, self.state.x.copy(), self.state.v.copy(),
                             self.state.acc.copy(), f, m))
