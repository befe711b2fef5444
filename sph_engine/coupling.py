"""The fluid side of the fluid-body coupling, behind a small interface.

The SPH loop talks to each floating body through a `BodyLink`:

    link.geometry                  BodyParticles (body-frame offsets, normals, first pid)
    link.pose() -> (x, R, v, w)    CG position, rotation matrix, CG velocity, angular velocity,
                                   in the SPH dimension (2D: w has one entry, about the
                                   out-of-plane axis, counter-clockwise in the (x, z) plane)
    link.advance(wrench, dt, t)    fluid wrench of step k (2D: fx, fz, m; 3D: fx, fy, fz,
                                   mx, my, mz; moment about the CG, world frame) -> pose k+1

`InProcessBody` calls the rigid_body library once per SPH step (serial explicit coupling). The
co-simulation service replaces it by a link that exchanges the same quantities over Zenoh.
2D runs use the 3D library in the (x, z) plane: y, roll and yaw are held, and a 2D angle theta
(x towards z) is minus the pitch about +y.
"""
from typing import Optional

import numpy as np

import rigid_body
from rigid_body import quaternion as quat

from .bodies import BodyParticles


class InProcessBody:
    """A floating body integrated in the SPH process. gravity: SPH-dimension vector [m/s^2]."""

    def __init__(self, geometry: BodyParticles, body: rigid_body.Body,
                 state: rigid_body.BodyState, gravity, dim: int):
        self.geometry, self.body, self.state, self.dim = geometry, body, state, dim
        g = np.asarray(gravity, float)
        self.g3 = np.array([g[0], 0.0, g[1]]) if dim == 2 else g
        self.history = []  # (t, x, v, acc, fluid force): what a user plots

    def pose(self):
        s = self.state
        r = quat.to_matrix(s.q)
        omega_w = r @ s.omega
        if self.dim == 2:
            return (s.x[[0, 2]], np.ascontiguousarray(r[np.ix_([0, 2], [0, 2])]), s.v[[0, 2]],
                    np.array([-omega_w[1]]))
        return s.x, r, s.v, omega_w

    def wrench3(self, wrench):
        """SPH-dimension wrench -> 3D force and moment (world)."""
        if self.dim == 2:
            fx, fz, m = wrench
            return np.array([fx, 0.0, fz]), np.array([0.0, -m, 0.0])
        return np.asarray(wrench[:3]), np.asarray(wrench[3:])

    def advance(self, wrench, dt: float, t: float, extra_force: Optional[np.ndarray] = None):
        f, m = self.wrench3(wrench)
        total = f + self.body.props.mass * self.g3
        if extra_force is not None:
            total = total + extra_force
        self.state = rigid_body.step(self.state, self.body, total, m, dt)
        self.history.append((t + dt, self.state.x.copy(), self.state.v.copy(),
                             self.state.acc.copy(), f))
