"""The wave maker as a moving boundary, and the absorbers at the far end of a wave tank.

A paddle is a plate of boundary particles (kind BODY) across the tank, moved by its stroke X(t)
(waves.Stroke): a piston translates by X along x; a flap turns about a hinge on the floor at
its face, so that its face moves by X at the still water level (tan(beta) = X / arm, arm = the
hinge's depth below the still water level). `WaveMaker` is a BodyLink (solver.prepare): the
engine places its particles by the exact rigid transform of its pose each step and sums the
fluid load on it, like any body, but its motion is prescribed: no body process, no exchange.

Absorbers:
- a damping zone relaxes the fluid velocity towards zero, v <- v exp(-sigma(x) dt) with
  sigma(x) = sigma_max xi^2, xi = 0 at the zone's start and 1 at its end (a quadratic ramp keeps
  the zone's own reflection small; after the relaxation zones of numerical wave tanks,
  e.g. Altomare et al. 2017);
- a sloping beach of wall particles (assembled with the tank's walls, `beach_particles`).
"""
import math

import numpy as np
from numba import njit, prange

from .kinds import FLUID


def _rot_y(beta: float) -> np.ndarray:
    """Rotation by beta about +y: +z turns towards +x."""
    c, s = math.cos(beta), math.sin(beta)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


class WaveMaker:
    """A paddle's BodyLink. geometry: BodyParticles of the plate (offsets from its centre);
    maker "piston" or "flap"; stroke: waves.Stroke; centre0: the plate's centre at rest (dim,);
    hinge: the flap's hinge (dim,), arm: its depth below the still water level [m]."""

    def __init__(self, geometry, maker: str, stroke, centre0, dim: int, hinge=None, arm=1.0,
                 half_size=None, dp=0.0):
        self.geometry, self.maker, self.stroke, self.dim = geometry, maker, stroke, dim
        if half_size is not None:  # the tunnelling guard: fluid deeper than dp/2 in the plate
            inner = np.asarray(half_size, float) - 0.5 * dp
            self.deep_inside = lambda local: np.all(np.abs(local) < inner[:, None], axis=0)
            half = np.array(half_size, np.float64)
            self.deep_box = (-half, half)  # (dp/2 wider than the test: a margin)
        self.c0 = np.asarray(centre0, float)
        self.hinge = None if hinge is None else np.asarray(hinge, float)
        self.arm = float(arm)
        self.t = 0.0
        self.wrench = np.zeros(3 if dim == 2 else 6)  # the fluid load of the last step

    def _to3(self, v):
        return np.array([v[0], 0.0, v[1]]) if self.dim == 2 else np.asarray(v, float)

    def pose_at(self, t: float):
        """(x, R, v, w) of the plate's centre at time t, in the SPH dimension."""
        x_s, v_s = self.stroke.at(t)
        if self.maker == "piston":
            x3 = self._to3(self.c0) + np.array([x_s, 0.0, 0.0])
            r3, v3, w3 = np.eye(3), np.array([v_s, 0.0, 0.0]), np.zeros(3)
        else:
            beta = math.atan2(x_s, self.arm)
            rate = v_s * self.arm / (self.arm ** 2 + x_s ** 2)  # d/dt atan(X / arm)
            r3 = _rot_y(beta)
            hinge = self._to3(self.hinge)
            arm = r3 @ (self._to3(self.c0) - hinge)
            w3 = np.array([0.0, rate, 0.0])
            x3, v3 = hinge + arm, np.cross(w3, arm)
        if self.dim == 2:  # the (x, z) plane; the 2D angle (x towards z) is minus beta
            return (x3[[0, 2]], np.ascontiguousarray(r3[np.ix_([0, 2], [0, 2])]), v3[[0, 2]],
                    np.array([-w3[1]]))
        return x3, r3, v3, w3

    def pose(self):
        return self.pose_at(self.t)

    def advance(self, wrench, dt: float, t: float) -> None:
        self.wrench = np.asarray(wrench, float).copy()
        self.t = t + dt

    def resume_at(self, t: float) -> None:
        """A restored run continues at t (the paddle's pose is a function of time alone)."""
        self.t = float(t)


@njit(parallel=True, cache=True)
def damp_zone(pos, vel, kind, x0, x1, sigma, dt):
    """Damping zone, v <- v exp(-sigma xi^2 dt) for fluid with xi = (x - x0) / (x1 - x0) in
    (0, 1] (1 beyond x1); x1 < x0 makes a zone at the low-x end."""
    dim, n = pos.shape
    inv = 1.0 / (x1 - x0)
    for i in prange(n):
        if kind[i] != FLUID:
            continue
        xi = (pos[0, i] - x0) * inv
        if xi <= 0.0:
            continue
        if xi > 1.0:
            xi = 1.0
        f = math.exp(-sigma * xi * xi * dt)
        for a in range(dim):
            vel[a, i] *= f


def beach_surface(x, start: float, slope: float):
    """Height of the beach surface above the floor at x (0 before its start)."""
    return np.maximum(0.0, slope * (np.asarray(x, float) - start))


def beach_particles(tank_size, dp: float, layers: int, start: float, slope: float):
    """Wall particles of a plane beach rising from the floor at x = start with the given slope
    to the tank's end: the lattice points (the fluid's, cell centres) from dp/2 to dp/2 + `layers`
    spacings below its surface measured along the normal, above the floor. Returns (points (dim, M),
    outward normals (dim, M), depth below the surface along the normal (M,))."""
    dim = len(tank_size)
    top = tank_size[-1]
    n = [max(1, int(round(s / dp))) for s in tank_size]
    axes = [(np.arange(n[d]) + 0.5) * tank_size[d] / n[d] for d in range(dim)]
    axes[0] = axes[0][axes[0] > start]
    mesh = np.meshgrid(*axes, indexing="ij")
    pts = np.stack([m.ravel() for m in mesh])
    cos = 1.0 / math.sqrt(1.0 + slope * slope)
    depth = (beach_surface(pts[0], start, slope) - pts[-1]) * cos  # along the normal
    # as the tank's walls: the first layer dp/2 under the surface, `layers` layers deep
    keep = (depth >= 0.5 * dp) & (depth < (layers + 0.5) * dp) & (pts[-1] < top)
    pts, depth = pts[:, keep], depth[keep]
    normals = np.zeros_like(pts)
    normals[0], normals[-1] = -slope * cos, cos
    return np.ascontiguousarray(pts), np.ascontiguousarray(normals), depth
