"""Kernel corrections (paper section 2.3; Bonet & Lok 1999), as a per-particle matrix L_i that
the pair loop applies to every kernel gradient of particle i's sums, grad~_i W_ij = L_i grad_i W_ij:

    shepard  (eq. 39):      L_i = I / S_i,  S_i = sum_j (m_j / rho_j) W_ij (i included): the
                            kernel normalised to a partition of unity, W~_ij = W_ij / S_i, and
                            its gradient taken as grad W_ij / S_i (the zeroth-order correction
                            of the gradient too; the exact gradient of W / S_i would add
                            -W grad S_i / S_i^2). At a free surface S_i ~ 1/2: gradients double
    gradient (eqs. 40-42):  L_i = M_i^-1,   M_i = sum_j (m_j / rho_j) grad_i W_ij (x) (x_j - x_i):
                            the SPH gradient of any linear field is then exact, also where the
                            support is cut by a free surface

Only fluid particles are corrected (walls and bodies keep L = I: their sums stay those of DBC).
Where M_i is near singular (a splash particle with a few neighbours on a line) or the support is
nearly empty, L_i = I: a correction there would amplify noise, not restore consistency. The
corrected gradient is not antisymmetric in the pair, so momentum is conserved only to the
truncation error (the price the paper's option pays for consistency). A scene without a
correction never calls this module and its pair loop has no trace of it.
L is stored row-major, (dim*dim, N).
"""
from numba import njit, prange

from .kernels import kernel_wf
from .kinds import FLUID
from .neighbours import row_span

DET_MIN = 0.05    # det(M) / (tr(M) / dim)^dim below this: near singular, no correction
FILL_MIN = 0.2    # tr(M) / dim below this (1 with a full support): too few neighbours


@njit(inline="always", cache=True)
def sym_inverse(m00, m01, m02, m11, m12, m22, dim):
    """(ok, i00, i01, i02, i11, i12, i22): the inverse of the symmetric matrix M (entries m..;
    the z ones ignored and returned 0 in 2D) by cofactors; ok False, and zeros, when M is near
    singular (see DET_MIN, FILL_MIN)."""
    if dim == 2:
        scale = 0.5 * (m00 + m11)
        det = m00 * m11 - m01 * m01
    else:
        scale = (m00 + m11 + m22) / 3.0
        det = (m00 * (m11 * m22 - m12 * m12) - m01 * (m01 * m22 - m12 * m02)
               + m02 * (m01 * m12 - m11 * m02))
    if scale < FILL_MIN or det <= DET_MIN * scale ** dim:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    inv = 1.0 / det
    if dim == 2:
        return True, m11 * inv, -m01 * inv, 0.0, m00 * inv, 0.0, 0.0
    return (True, (m11 * m22 - m12 * m12) * inv, (m02 * m12 - m01 * m22) * inv,
            (m01 * m12 - m02 * m11) * inv, (m00 * m22 - m02 * m02) * inv,
            (m02 * m01 - m00 * m12) * inv, (m00 * m11 - m01 * m01) * inv)


@njit(cache=True)
def write_inverse(m00, m01, m02, m11, m12, m22, dim, out, i):
    """Column i of out (dim*dim, N) = M^-1 (sym_inverse), row-major; the identity when M is near
    singular. Returns whether it was inverted."""
    ok, c00, c01, c02, c11, c12, c22 = sym_inverse(m00, m01, m02, m11, m12, m22, dim)
    if not ok:
        for a in range(dim):
            for b in range(dim):
                out[a * dim + b, i] = 1.0 if a == b else 0.0
        return False
    if dim == 2:
        out[0, i], out[1, i] = c00, c01
        out[2, i], out[3, i] = c01, c11
        return True
    out[0, i], out[1, i], out[2, i] = c00, c01, c02
    out[3, i], out[4, i], out[5, i] = c01, c11, c12
    out[6, i], out[7, i], out[8, i] = c02, c12, c22
    return True


def make_kernel_correction(dim: int, kernel: int, reach: int, gradient: bool):
    """The correction pass for one (dimension, kernel, reach, method): compile-time constants."""
    DIM, KERNEL, R, GRADIENT = dim, kernel, reach, gradient
    NROWS = (2 * R + 1) ** (DIM - 1)

    @njit(parallel=True, cache=True)
    def kernel_correction(pos, rho, mass, kind, cell, cell_start, ncell, inv_h, alpha_k,
                          support2, out):
        """L_i of every particle into out (dim*dim, N), row-major."""
        n = rho.size
        nx, ny = ncell[0], ncell[1]
        w_self = kernel_wf(KERNEL, 0.0, inv_h, alpha_k)[0]
        for i in prange(n):
            if kind[i] != FLUID:
                for a in range(DIM):
                    for b in range(DIM):
                        out[a * DIM + b, i] = 1.0 if a == b else 0.0
                continue
            xi0, xi1 = pos[0, i], pos[1, i]
            xi2 = pos[2, i] if DIM == 3 else 0.0
            s = w_self * mass[i] / rho[i]
            m00 = m01 = m02 = m11 = m12 = m22 = 0.0
            c = cell[i]
            cx, cy, cz = c % nx, (c // nx) % ny, c // (nx * ny)
            for r in range(NROWS):
                j0, j1 = row_span(cell_start, cx, cy, cz, r, ncell, R, DIM)
                for j in range(j0, j1):
                    d0 = xi0 - pos[0, j]
                    d1 = xi1 - pos[1, j]
                    d2 = xi2 - pos[2, j] if DIM == 3 else 0.0
                    rr2 = d0 * d0 + d1 * d1 + d2 * d2
                    if rr2 >= support2 or rr2 < 1e-24:
                        continue
                    w, f = kernel_wf(KERNEL, rr2, inv_h, alpha_k)
                    v = mass[j] / rho[j]
                    if GRADIENT:  # M_ab = sum_j V_j (f x_ij)_a (x_j - x_i)_b = -V f d_a d_b
                        vf = -v * f
                        m00 += vf * d0 * d0
                        m01 += vf * d0 * d1
                        m11 += vf * d1 * d1
                        if DIM == 3:
                            m02 += vf * d0 * d2
                            m12 += vf * d1 * d2
                            m22 += vf * d2 * d2
                    else:
                        s += v * w
            if GRADIENT:
                write_inverse(m00, m01, m02, m11, m12, m22, DIM, out, i)
            else:
                for a in range(DIM):
                    for b in range(DIM):
                        out[a * DIM + b, i] = (1.0 / s if s > 0.0 else 1.0) if a == b else 0.0

    return kernel_correction
