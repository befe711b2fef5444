"""Neighbour search: a cell-linked list over particles kept sorted by cell.

The grid covers the simulation domain with cubic cells of side support / reach (reach = 2 by
default), so a particle's neighbours lie within `reach` cells of its own along each axis.
Particles are re-sorted by linear cell index c = cx + nx (cy + ny cz) every step (a counting
sort, O(N + cells)); cells adjacent along x are then contiguous in memory, so the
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
