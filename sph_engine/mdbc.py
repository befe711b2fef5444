"""Modified dynamic boundary conditions (mDBC; English et al. 2022, Comp. Part. Mech. 9).

With plain DBC a boundary particle's density evolves by continuity from the fluid around it,
which keeps the fluid about a smoothing length off the wall (a gap of ~dp/2 to h) and gives
noisy wall pressures. mDBC instead sets each boundary particle's density every force evaluation
from the fluid at its ghost node, the particle mirrored through the boundary surface into the
fluid: x_g = x_b + 2 d n (n outward from the solid into the fluid, d the particle's depth below
the surface along n). At the ghost node a first-order consistent SPH interpolation
(Liu & Liu 2006) gives the density and its gradient,

    sum_j m_j W_gj        = rho_g sum_j V_j W_gj      - grad rho . sum_j V_j W_gj r_gj
    sum_j m_j grad W_gj   = rho_g sum_j V_j grad W_gj - sum_j V_j grad W_gj (grad rho . r_gj)

(r_gj = x_g - x_j, V_j = m_j / rho_j, fluid j only), and the boundary particle takes the linear
extrapolation rho_b = rho_g + grad rho . (x_b - x_g). Where that system is ill-conditioned (few
fluid neighbours, |det| < 1e-3) the Shepard average sum m W / sum V W is used; with no fluid in
reach, rho0. A wall does not pull the fluid: rho_b >= rho0 (as DualSPHysics does).

Geometry per boundary particle, by pid: the normal (walls: fixed; body particles: their world
normals, rotated with the body each step) and the depth d.
"""
import functools

import numpy as np
from numba import njit, prange

from .interaction import P_ALPHA_K, P_INV_H, P_RHO0, P_SUPPORT2
from .kinds import FLUID, WALL
from .kernels import kernel_wf

DET_MIN = 1e-3  # below this the corrected system is not trusted (English et al. 2022)
CHUNK = 256     # boundary-density particles per parallel task (scratch is per task)


def wall_geometry(pos, kind, tank_size):
    """(normals (dim, N), depth (N,)) of the wall particles of a box tank [0, size] open at the
    top: the ghost of a wall particle is its mirror through the nearest point of the tank's
    interior (faces, edges and corners alike). Zero for other particles."""
    dim, n = pos.shape
    lo = np.zeros(dim)
    hi = np.asarray(tank_size, float).copy()
    hi[-1] = np.inf
    wall = kind == WALL
    q = np.clip(pos[:, wall], lo[:, None], hi[:, None])  # nearest interior point
    v = q - pos[:, wall]
    d = np.linalg.norm(v, axis=0)
    normals = np.zeros((dim, n))
    depth = np.zeros(n)
    ok = d > 0.0
    idx = np.flatnonzero(wall)[ok]
    normals[:, idx] = v[:, ok] / d[ok]
    depth[idx] = d[ok]
    return normals, depth


def box_depth(offsets, normals, size):
    """Depth below the surface along the outward normal of box-body particles (body frame):
    faces, edges and corners (diagonal normals) alike."""
    half = 0.5 * np.asarray(size, float)[:, None]
    gap = half - np.abs(offsets)
    with np.errstate(divide="ignore", invalid="ignore"):
        along = np.where(np.abs(normals) > 1e-12, gap / np.abs(normals), np.inf)
    return np.min(along, axis=0)


@njit(cache=True)
def solve_in_place(a, m):
    """Gaussian elimination with partial pivoting on the m x (m + 1) augmented matrix a; the
    solution ends in a[:, m]. Returns the determinant (0 if singular)."""
    det = 1.0
    for c in range(m):
        piv = c
        for r in range(c + 1, m):
            if abs(a[r, c]) > abs(a[piv, c]):
                piv = r
        if a[piv, c] == 0.0:
            return 0.0
        if piv != c:
            for k in range(m + 1):
                a[c, k], a[piv, k] = a[piv, k], a[c, k]
            det = -det
        det *= a[c, c]
        for r in range(c + 1, m):
            f = a[r, c] / a[c, c]
            for k in range(c, m + 1):
                a[r, k] -= f * a[c, k]
    for c in range(m - 1, -1, -1):
        s = a[c, m]
        for k in range(c + 1, m):
            s -= a[c, k] * a[k, m]
        a[c, m] = s / a[c, c]
    return det


@functools.lru_cache(maxsize=None)
def make_boundary_density(dim: int, kernel: int, reach: int):
    """The mDBC density pass for one (dimension, kernel, reach): compile-time constants."""
    DIM, KERNEL, R = dim, kernel, reach
    M = DIM + 1

    @njit(parallel=True, cache=True)
    def boundary_density(pos, rho, mass, kind, pid, normals, normal_pid, depth_pid, cell_start,
                         origin, inv_cell, ncell, prm):
        """rho of every non-fluid particle from its ghost node (in place)."""
        inv_h, alpha_k, support2, rho0 = prm[P_INV_H], prm[P_ALPHA_K], prm[P_SUPPORT2], prm[P_RHO0]
        nx, ny, nz = ncell[0], ncell[1], ncell[2]
        n = rho.size
        # parallel over chunks so the scratch (ghost, its cell, the system) is allocated once
        # per chunk, not per particle
        for chunk in prange((n + CHUNK - 1) // CHUNK):
            g = np.zeros(3)
            cc = np.zeros(3, np.int64)
            sys_ = np.empty((M, M + 1))
            for i in range(chunk * CHUNK, min(n, (chunk + 1) * CHUNK)):
                ki = kind[i]
                if ki == FLUID:
                    continue
                k = pid[i]
                d2 = 2.0 * depth_pid[k]
                for a in range(DIM):
                    nrm = normal_pid[a, k] if ki == WALL else normals[a, i]
                    g[a] = pos[a, i] + d2 * nrm
                    c = int(np.floor((g[a] - origin[a]) * inv_cell))
                    cc[a] = min(max(c, 0), ncell[a] - 1)
                sys_[:] = 0.0
                for zz in range(max(cc[2] - R, 0), min(cc[2] + R, nz - 1) + 1):
                    for yy in range(max(cc[1] - R, 0), min(cc[1] + R, ny - 1) + 1):
                        row = nx * (yy + ny * zz)
                        j0 = cell_start[row + max(cc[0] - R, 0)]
                        j1 = cell_start[row + min(cc[0] + R, nx - 1) + 1]
                        for j in range(j0, j1):
                            if kind[j] != FLUID:
                                continue
                            r0 = g[0] - pos[0, j]
                            r1 = g[1] - pos[1, j]
                            r2 = g[2] - pos[2, j] if DIM == 3 else 0.0
                            rr2 = r0 * r0 + r1 * r1 + r2 * r2
                            if rr2 >= support2:
                                continue
                            w, f = kernel_wf(KERNEL, rr2, inv_h, alpha_k)
                            m_j = mass[j]
                            v_j = m_j / rho[j]
                            # row 0: the kernel sums; rows 1..dim: the kernel-gradient sums
                            for rr in range(M):
                                if rr == 0:
                                    wt = w
                                elif rr == 1:
                                    wt = f * r0
                                elif rr == 2:
                                    wt = f * r1
                                else:
                                    wt = f * r2
                                sys_[rr, 0] += v_j * wt
                                sys_[rr, 1] -= v_j * wt * r0
                                sys_[rr, 2] -= v_j * wt * r1
                                if DIM == 3:
                                    sys_[rr, 3] -= v_j * wt * r2
                                sys_[rr, M] += m_j * wt
                shepard_v, shepard_m = sys_[0, 0], sys_[0, M]
                if shepard_v <= 0.0:
                    rho[i] = rho0
                    continue
                if abs(solve_in_place(sys_, M)) >= DET_MIN:
                    rb = sys_[0, M]
                    for a in range(DIM):
                        rb += sys_[1 + a, M] * (pos[a, i] - g[a])
                else:
                    rb = shepard_m / shepard_v
                rho[i] = max(rb, rho0)

    return boundary_density
