"""Density filters applied every N steps (paper section 2.4; Colagrossi & Landrini 2003), against
the pressure noise of weakly-compressible SPH:

    Shepard (eqs. 43-44):  rho_i <- sum_j m_j W~_ij,   W~_ij = W_ij / sum_j W_ij m_j / rho_j
    MLS     (eqs. 45-46):  rho_i <- sum_j m_j W^MLS_ij,  W^MLS_ij = beta_i . (1, x_i - x_j) W_ij,
                           beta_i = A_i^-1 (1, 0, .., 0),  A_i = sum_j W_ij A~_ij m_j / rho_j,
                           A~_ij = (1, x_ij)^T (1, x_ij)  (x_ij = x_i - x_j)

Shepard reproduces a constant density exactly, MLS a linear one (in any particle arrangement
with a regular A). The sums run over every neighbour (fluid and boundary: a wall's density
completes a fluid particle's support); only fluid densities change. Where A is singular (a
particle with too few neighbours, e.g. a splash) MLS falls back to Shepard. A run without a
filter never calls this module.
"""
import numpy as np
from numba import njit, prange

from .kernels import kernel_wf
from .kinds import FLUID
from .options import FILTERS
DET_MIN = 1e-6  # pivot of A (coordinates in h, relative) below which MLS falls back to Shepard


def make_density_filter(dim: int, kernel: int, reach: int, method: int):
    """The filter pass for one (dimension, kernel, reach, method): compile-time constants."""
    DIM, KERNEL, R, MLS = dim, kernel, reach, method == FILTERS["mls"]
    M = DIM + 1

    @njit(parallel=True, cache=True)
    def density_filter(pos, rho, mass, kind, cell_start, origin, inv_cell, ncell, inv_h, alpha_k,
                       support2, out):
        """Filtered densities of the fluid particles into `out` (others copied), then back."""
        n = rho.size
        nx, ny, nz = ncell[0], ncell[1], ncell[2]  # 1 along unused axes (neighbours.make_grid)
        for i in prange(n):
            if kind[i] != FLUID:
                out[i] = rho[i]
                continue
            a = np.zeros((M, M))
            num = np.zeros(M)  # sum m_j W_ij (1, x_ij / h): rho_i = beta . num (eq. 45)
            c = np.zeros(3, np.int64)
            for d in range(DIM):
                k = int(np.floor((pos[d, i] - origin[d]) * inv_cell))
                c[d] = min(max(k, 0), ncell[d] - 1)
            for zz in range(max(c[2] - R, 0), min(c[2] + R, nz - 1) + 1):
                for yy in range(max(c[1] - R, 0), min(c[1] + R, ny - 1) + 1):
                    row = nx * (yy + ny * zz)
                    j0 = cell_start[row + max(c[0] - R, 0)]
                    j1 = cell_start[row + min(c[0] + R, nx - 1) + 1]
                    for j in range(j0, j1):
                        r0 = pos[0, i] - pos[0, j]
                        r1 = pos[1, i] - pos[1, j]
                        r2 = pos[2, i] - pos[2, j] if DIM == 3 else 0.0
                        rr2 = r0 * r0 + r1 * r1 + r2 * r2
                        if rr2 >= support2:
                            continue
                        w = kernel_wf(KERNEL, rr2, inv_h, alpha_k)[0]
                        v = mass[j] / rho[j]
                        num[0] += mass[j] * w
                        a[0, 0] += w * v
                        if MLS:  # in units of h: A's entries O(1), its pivots comparable
                            x = (r0 * inv_h, r1 * inv_h, r2 * inv_h)
                            for p in range(DIM):
                                num[p + 1] += mass[j] * w * x[p]
                                a[0, p + 1] += w * v * x[p]
                                for q in range(p, DIM):
                                    a[p + 1, q + 1] += w * v * x[p] * x[q]
            if a[0, 0] <= 0.0:
                out[i] = rho[i]
                continue
            if not MLS:
                out[i] = num[0] / a[0, 0]
                continue
            for p in range(M):  # symmetric
                for q in range(p):
                    a[p, q] = a[q, p]
            beta = _first_column_of_inverse(a, M)
            if beta[0] != beta[0]:  # singular: Shepard
                out[i] = num[0] / a[0, 0]
                continue
            s = 0.0
            for p in range(M):
                s += beta[p] * num[p]
            out[i] = s
        for i in prange(n):
            rho[i] = out[i]

    return density_filter


@njit(cache=True)
def _first_column_of_inverse(a, m):
    """A^-1 e_0 of a small symmetric matrix by Gaussian elimination with partial pivoting; NaNs
    when A is (relatively) singular."""
    aug = np.zeros((m, m + 1))
    scale = 0.0
    for p in range(m):
        for q in range(m):
            aug[p, q] = a[p, q]
            scale = max(scale, abs(a[p, q]))
    aug[0, m] = 1.0
    for col in range(m):
        piv = col
        for r in range(col + 1, m):
            if abs(aug[r, col]) > abs(aug[piv, col]):
                piv = r
        if abs(aug[piv, col]) <= DET_MIN * scale:
            out = np.empty(m)
            out[:] = np.nan
            return out
        if piv != col:
            for q in range(m + 1):
                aug[col, q], aug[piv, q] = aug[piv, q], aug[col, q]
        for r in range(m):
            if r != col:
                f = aug[r, col] / aug[col, col]
                for q in range(col, m + 1):
                    aug[r, q] -= f * aug[col, q]
    out = np.empty(m)
    for p in range(m):
        out[p] = aug[p, m] / aug[p, p]
    return out
