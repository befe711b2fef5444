"""Neighbour search: a cell-linked list over particles kept sorted by cell.

The grid covers the simulation domain with cubic cells of side support / reach (reach = 2 by
default), so a particle's neighbours lie within `reach` cells of its own along each axis.
Particles are re-sorted by linear cell index c = cx + nx (cy + ny cz) every step (a counting
sort, O(N + cells); with the Verlet list below only when the list is rebuilt, and the cells are
then (support + skin) / reach wide); cells adjacent along x are then contiguous in memory, so the
(2 reach + 1)^dim neighbour cells are (2 reach + 1)^(dim-1) index ranges. Half-support cells
test ~(5/2)^dim support volumes of candidates instead of 3^dim: a third fewer pairs in 2D, two
fifths fewer in 3D, for 2^dim times the cells.
`cell_start` has ncells + 1 entries: the particles of cell c are cell_start[c]:cell_start[c+1].

The 2D grid has nz = 1: one formula serves both dimensions.
"""
from typing import NamedTuple

import numpy as np
from numba import njit, prange


class Grid(NamedTuple):
    """Cell grid: origin (3,) [m], cell side [m], cells per axis (3,) int64 (nz = 1 in 2D)."""
    origin: np.ndarray
    cell: float
    ncell: np.ndarray

    @property
    def ncells(self) -> int:
        return int(np.prod(self.ncell))


def make_grid(lo, hi, cell: float) -> Grid:
    """Grid over the box [lo, hi] (dim entries each) with cells of side `cell`."""
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    dim = lo.size
    n = np.ones(3, np.int64)
    n[:dim] = np.maximum(1, np.ceil((hi - lo) / cell).astype(np.int64) + 1)
    origin = np.zeros(3)
    origin[:dim] = lo
    return Grid(origin, float(cell), n)


@njit(parallel=True, cache=True)
def cell_index(pos, origin, inv_cell, ncell, out):
    """Linear cell index of every particle; coordinates are clamped into the grid (the stability
    guard reports particles outside the domain before they matter)."""
    dim, n = pos.shape
    for i in prange(n):
        c = 0
        stride = 1
        for d in range(dim):
            k = int(np.floor((pos[d, i] - origin[d]) * inv_cell))
            k = min(max(k, 0), ncell[d] - 1)
            c += k * stride
            stride *= ncell[d]
        out[i] = c


@njit(cache=True)
def counting_sort(cell, ncells, perm, cell_start):
    """Stable counting sort: perm[k] is the old index of the k-th particle in cell order.
    cell_start doubles as the fill cursor, so a step allocates nothing."""
    cell_start[:] = 0
    for i in range(cell.size):
        cell_start[cell[i] + 1] += 1
    for c in range(ncells):
        cell_start[c + 1] += cell_start[c]
    for i in range(cell.size):
        c = cell[i]
        perm[cell_start[c]] = i
        cell_start[c] += 1
    # each cursor stopped at the start of the next cell: shift them back one cell
    for c in range(ncells - 1, 0, -1):
        cell_start[c] = cell_start[c - 1]
    cell_start[0] = 0


@njit(cache=True)
def mark_fluid_cells(cell, kind, fluid_kind, cell_fluid):
    """cell_fluid[c] = 1 where cell c holds a particle of kind `fluid_kind`, else 0."""
    cell_fluid[:] = 0
    for i in range(cell.size):
        if kind[i] == fluid_kind:
            cell_fluid[cell[i]] = 1


@njit(parallel=True, cache=True)
def gather_rows(src, perm, dst):
    """dst[:, k] = src[:, perm[k]] for a (components, N) array."""
    m = src.shape[0]
    for k in prange(perm.size):
        p = perm[k]
        for d in range(m):
            dst[d, k] = src[d, p]


@njit(parallel=True, cache=True)
def gather(src, perm, dst):
    """dst[k] = src[perm[k]] for a 1D array."""
    for k in prange(perm.size):
        dst[k] = src[perm[k]]


@njit(parallel=True, cache=True)
def gather_particles(perm, cell, pos, vel, rho, mass, kind, pid,
                     cell_o, pos_o, vel_o, rho_o, mass_o, kind_o, pid_o):
    """Every field of a particle to its place in the new order, in one parallel pass (seven
    gathers one after the other were seven thread launches and seven sweeps of perm)."""
    dim = pos.shape[0]
    for k in prange(perm.size):
        p = perm[k]
        cell_o[k] = cell[p]
        for d in range(dim):
            pos_o[d, k] = pos[d, p]
            vel_o[d, k] = vel[d, p]
        rho_o[k] = rho[p]
        mass_o[k] = mass[p]
        kind_o[k] = kind[p]
        pid_o[k] = pid[p]



@njit(inline="always", cache=True)
def distance2(pos, i, j):
    """|x_i - x_j|^2 of two columns of pos (dim, N)."""
    rr2 = 0.0
    for d in range(pos.shape[0]):
        x = pos[d, i] - pos[d, j]
        rr2 += x * x
    return rr2


@njit(inline="always", cache=True)
def separation(pos, x0, x1, x2, j, dim):
    """(x_i - x_j components, |x_i - x_j|^2) of particle i at (x0, x1, x2) and column j of pos;
    x2 and the third component are 0 in 2D."""
    r0 = x0 - pos[0, j]
    r1 = x1 - pos[1, j]
    r2 = x2 - pos[2, j] if dim == 3 else 0.0
    return r0, r1, r2, r0 * r0 + r1 * r1 + r2 * r2


@njit(inline="always", cache=True)
def row_span(cell_start, cx, cy, cz, r, ncell, reach, dim):
    """Particles [j0, j1) of row r of the (2 reach + 1)^(dim - 1) rows of cells around cell
    (cx, cy, cz), each row 2 reach + 1 cells along x (clipped to the grid; empty off it)."""
    span = 2 * reach + 1
    yy = cy + r % span - reach
    zz = cz + r // span - reach if dim == 3 else cz
    if yy < 0 or yy >= ncell[1] or zz < 0 or zz >= ncell[2]:
        return 0, 0
    row = ncell[0] * (yy + ncell[1] * zz)
    return (cell_start[row + max(cx - reach, 0)],
            cell_start[row + min(cx + reach, ncell[0] - 1) + 1])


# --- Verlet neighbour list with a skin ---------------------------------------------------------
# Beside the cell list, each particle may keep the list of particles within support + skin of
# it at the last build (compressed rows: the neighbours of i are index[start[i]:start[i+1]],
# ascending, so sums run in the cell list's order). While no particle has moved more than half
# the skin since the build, every pair now closer than the support is on the list: the lists
# (and the particle order) are reused and neither the cell sort nor the candidate cells are
# visited again. Only pairs the pair loop evaluates are kept: at least one fluid particle, and
# none for a wall particle whose density comes from ghost nodes (mDBC).

@njit(parallel=True, cache=True)
def walk_neighbours(pos, kind, cell, cell_start, ncell, reach, radius2, fluid_kind, wall_kind,
                    skip_walls, write, count, start, index):
    """The particles within sqrt(radius2) of each i that its list keeps: their number into
    count[i], and with `write` the particles themselves into index[start[i]:start[i+1]]
    (the same walk twice: count, prefix sum, fill)."""
    dim, n = pos.shape
    nx, ny = ncell[0], ncell[1]
    nrows = (2 * reach + 1) ** (dim - 1)
    for i in prange(n):
        k = start[i] if write else 0
        fluid_i = kind[i] == fluid_kind
        if not (skip_walls and kind[i] == wall_kind):
            c = cell[i]
            cx, cy, cz = c % nx, (c // nx) % ny, c // (nx * ny)
            for r in range(nrows):
                j0, j1 = row_span(cell_start, cx, cy, cz, r, ncell, reach, dim)
                for j in range(j0, j1):
                    if j == i or not (fluid_i or kind[j] == fluid_kind):
                        continue
                    if distance2(pos, i, j) < radius2:
                        if write:
                            index[k] = j
                        k += 1
        if not write:
            count[i] = k


@njit(parallel=True, cache=True)
def max_displacement(pos, ref, vel):
    """(max |x - x_ref|, max |v|) over all particles (parallel max reductions, no buffers)."""
    dim, n = pos.shape
    d2 = 0.0
    v2 = 0.0
    for i in prange(n):
        a = 0.0
        b = 0.0
        for d in range(dim):
            x = pos[d, i] - ref[d, i]
            a += x * x
            b += vel[d, i] * vel[d, i]
        d2 = max(d2, a)
        v2 = max(v2, b)
    return np.sqrt(d2), np.sqrt(v2)


class NeighbourList:
    """The lists of the last build, their capacity grown as needed, and the positions they
    were built at (the reference of the displacement test)."""

    def __init__(self, n: int, dim: int):
        self.start = np.zeros(n + 1, np.int64)
        self.count = np.zeros(n, np.int64)
        self.index = np.empty(0, np.int32)  # sized by the first build
        self.ref = np.zeros((dim, n))
        self.builds = 0

    def build(self, pos, kind, cell, cell_start, ncell, reach, radius, fluid_kind, wall_kind,
              skip_walls) -> None:
        """Lists of every particle within `radius` at `pos` (particles sorted by cell)."""
        r2 = radius * radius
        walk_neighbours(pos, kind, cell, cell_start, ncell, reach, r2, fluid_kind, wall_kind,
                        skip_walls, False, self.count, self.start, self.index)
        np.cumsum(self.count, out=self.start[1:])
        total = int(self.start[-1])
        if total > self.index.size:  # grow with headroom: a splash compresses little
            self.index = np.empty(int(total * 1.2) + 1, np.int32)
        walk_neighbours(pos, kind, cell, cell_start, ncell, reach, r2, fluid_kind, wall_kind,
                        skip_walls, True, self.count, self.start, self.index)
        self.ref[:] = pos
        self.builds += 1

    @property
    def pairs(self) -> int:
        return int(self.start[-1])
