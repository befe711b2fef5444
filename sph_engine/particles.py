"""Particle generation on lattices: tank walls and fluid blocks, in 2D and 3D.

The vertical axis is the last one (y in 2D, z in 3D). A tank is the box [0, size] open at the
top; its walls (floor and sides) are `layers` lattice layers of boundary particles outside it
(paper section 3.1.3: type 1 = one layer, type 2 = two layers).

Two fill conventions:
- `exact` (default): particles at the centres of the dp-cells of each box, so a block of fluid
  of volume V holds V/dp^dim particles of mass rho0 dp^dim: mass and volume exact at any dp.
  Walls sit dp/2 outside the tank surface, so the wall surface is half-way between the last
  fluid and the first wall layer.
- `paper`: one global lattice k*dp aligned with the tank corner; wall particles lie *on* the
  wall surfaces and fluid particles strictly inside the fluid block (Woodgate et al. 2013,
  Table 1: a 3 x 3 x 3 m tank with 2 m of water holds 29 x 29 x 19 = 15979 particles at dp = 0.1).
"""
from typing import NamedTuple

import numpy as np

from .kinds import FLUID, WALL

FILLS = ("exact", "paper")


class Particles(NamedTuple):
    """Particle state, struct of arrays. N particles, dim = 2 or 3.

    pos (dim, N) [m], vel (dim, N) [m/s], rho (N,) [kg/m^3], mass (N,) [kg],
    kind (N,) int8 (FLUID, WALL), pid (N,) int32: the particle's id at generation (arrays are
    re-sorted by cell; pid keeps diagnostics and outputs traceable).
    """
    pos: np.ndarray
    vel: np.ndarray
    rho: np.ndarray
    mass: np.ndarray
    kind: np.ndarray
    pid: np.ndarray

    @property
    def n(self) -> int:
        return self.rho.size

    @property
    def dim(self) -> int:
        return self.pos.shape[0]


def concat(parts) -> "Particles":
    """Particle sets joined in order, each field contiguous."""
    return Particles(*(np.ascontiguousarray(np.concatenate(a, axis=-1)) for a in zip(*parts)))


def _grid_points(axes):
    """Cartesian product of 1D coordinate arrays -> (dim, M)."""
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh])


def cells_per_axis(size, dp):
    """Number of dp cells along each axis of a box of the given size (at least one)."""
    return np.maximum(1, np.rint(np.asarray(size, float) / dp).astype(np.int64))


def fluid_block(lo, hi, dp, fill="exact"):
    """Fluid lattice in the box [lo, hi]. Returns (points (dim, M), volume per particle).

    `exact`: cell centres; the spacing per axis is size/round(size/dp), equal to dp whenever the
    box is a whole number of dp (the volume per particle then is dp^dim and the block's mass
    is exact). `paper`: the global points k*dp strictly inside the box."""
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    if fill == "exact":
        n = cells_per_axis(hi - lo, dp)
        step = (hi - lo) / n
        axes = [lo[d] + (np.arange(n[d]) + 0.5) * step[d] for d in range(lo.size)]
        return _grid_points(axes), float(np.prod(step))
    if fill == "paper":
        tol = 1e-9 * dp
        axes = []
        for d in range(lo.size):
            k = np.arange(np.floor(lo[d] / dp) - 1, np.ceil(hi[d] / dp) + 2) * dp
            axes.append(k[(k > lo[d] + tol) & (k < hi[d] - tol)])
        return _grid_points(axes), dp ** lo.size
    raise ValueError(f"unknown fill convention {fill!r}; expected one of {FILLS}")


def tank_walls(size, dp, layers, fill="exact"):
    """Wall particles of the open-topped tank [0, size]: `layers` lattice layers under the floor
    and outside each side wall, up to the tank height. Returns (dim, M)."""
    size = np.asarray(size, float)
    dim = size.size
    tol = 1e-9 * dp
    if fill == "exact":  # cell centres, the first layer dp/2 outside the wall surface
        n = cells_per_axis(size, dp)
        step = size / n
        axes = [(np.arange(-layers, n[d] + (layers if d < dim - 1 else 0)) + 0.5) * step[d]
                for d in range(dim)]
    elif fill == "paper":  # lattice points k*dp, the first layer on the wall surface
        n = np.rint(size / dp).astype(np.int64)
        axes = [np.arange(-(layers - 1), n[d] + (layers if d < dim - 1 else 1)) * dp
                for d in range(dim)]
    else:
        raise ValueError(f"unknown fill convention {fill!r}; expected one of {FILLS}")
    pts = _grid_points(axes)
    interior = (np.all((pts[:-1] > tol) & (pts[:-1] < size[:-1, None] - tol), axis=0)
                & (pts[-1] > tol))
    return pts[:, ~interior]


def make_particles(tank_size, blocks, dp, layers, rho0, c0, gamma, g, fill="exact"):
    """Walls and fluid blocks -> Particles, with a hydrostatic initial density.

    blocks: list of (lo, hi). Fluid density follows the Tait-consistent hydrostatic profile below
    the top of its block; a wall particle takes the profile of the fluid column above it (rho0
    where it is dry), so the initial state is close to equilibrium
    (rho(z) = rho0 [1 + rho0 g (H - z) / B]^(1/gamma), the inverse of the Tait EOS, paper eq. 36).
    g: magnitude of gravity [m/s^2], acting along -vertical.
    """
    from .eos import hydrostatic_density, tait_b  # numba: only when particles are made
    b = tait_b(rho0, c0, gamma)
    walls = tank_walls(tank_size, dp, layers, fill)
    dim = walls.shape[0]
    pos = [walls]
    mass = [np.full(walls.shape[1], rho0 * dp ** dim)]
    kind = [np.full(walls.shape[1], WALL, np.int8)]
    rho = [np.full(walls.shape[1], rho0)]
    for lo, hi in blocks:
        pts, vol = fluid_block(lo, hi, dp, fill)
        pos.append(pts)
        mass.append(np.full(pts.shape[1], rho0 * vol))
        kind.append(np.full(pts.shape[1], FLUID, np.int8))
        rho.append(hydrostatic_density(hi[-1] - pts[-1], rho0, b, gamma, g))
        # walls under this block's footprint see its column; the footprint extends into a side
        # wall only where the block touches that wall (a dry floor next to a column must not
        # start with the column's pressure: it would kick the toe of a dam break outwards)
        margin = (layers + 1) * dp
        size = np.asarray(tank_size, float)[:-1]
        flo, fhi = np.asarray(lo[:-1], float), np.asarray(hi[:-1], float)
        flo = np.where(flo <= 1e-9 * dp, flo - margin, flo)
        fhi = np.where(fhi >= size - 1e-9 * dp, fhi + margin, fhi)
        under = np.all((walls[:-1] >= flo[:, None]) & (walls[:-1] <= fhi[:, None]), axis=0)
        depth = np.where(under, np.maximum(hi[-1] - walls[-1], 0.0), 0.0)
        rho[0] = np.maximum(rho[0], hydrostatic_density(depth, rho0, b, gamma, g))
    pos = np.ascontiguousarray(np.concatenate(pos, axis=1))
    n = pos.shape[1]
    return Particles(pos=pos, vel=np.zeros_like(pos), rho=np.concatenate(rho),
                     mass=np.concatenate(mass), kind=np.concatenate(kind),
                     pid=np.arange(n, dtype=np.int32))


def count_estimate(tank_size, blocks, dp, layers):
    """Particle count of a scene without generating it (for the memory check)."""
    size = np.asarray(tank_size, float)
    n_in = cells_per_axis(size, dp)
    n_out = n_in + 2 * layers
    n_out[-1] = n_in[-1] + layers
    walls = int(np.prod(n_out) - np.prod(n_in))
    fluid = sum(int(np.prod(cells_per_axis(np.asarray(hi, float) - np.asarray(lo, float), dp)))
                for lo, hi in blocks)
    return walls + fluid
