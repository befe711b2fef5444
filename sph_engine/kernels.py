"""SPH smoothing kernels (paper eqs. 9-12), written once for 2D and 3D.

Every kernel takes the squared distance r2 and returns (W, F) with F = |grad W| / r signed so
that grad_i W_ij = F * x_ij (F <= 0), as in DualSPHysics. The dimension enters only through the
normalisation constant alpha_D, computed once per run by `normalisation`.

Kernels are selected by an int (GAUSSIAN, QUADRATIC, CUBIC, WENDLAND) so a caller that closes
over the int gets the other branches removed at compile time.
"""
import math

from numba import njit

from .options import CUBIC, GAUSSIAN, KERNELS, QUADRATIC, WENDLAND, support_factor

__all__ = ["CUBIC", "GAUSSIAN", "KERNELS", "QUADRATIC", "WENDLAND", "kernel_wf", "normalisation",
           "support_factor"]


def normalisation(kernel: int, dim: int, h: float) -> float:
    """alpha_D such that the kernel integrates to one over R^dim."""
    if dim not in (2, 3):
        raise ValueError(f"dimension must be 2 or 3, got {dim}")
    two_d = dim == 2
    if kernel == GAUSSIAN:  # paper eq. 9
        c = 1.0 / math.pi if two_d else 1.0 / math.pi**1.5
    elif kernel == QUADRATIC:  # paper eq. 10, Johnson et al. 1996
        c = 2.0 / math.pi if two_d else 5.0 / (4.0 * math.pi)
    elif kernel == CUBIC:  # paper eq. 11, Monaghan & Lattanzio 1985
        c = 10.0 / (7.0 * math.pi) if two_d else 1.0 / math.pi
    elif kernel == WENDLAND:  # paper eq. 12, Wendland 1995 C2 ("quintic")
        c = 7.0 / (4.0 * math.pi) if two_d else 21.0 / (16.0 * math.pi)
    else:
        raise ValueError(f"unknown kernel id {kernel}")
    return c / h**dim


@njit(cache=True)
def kernel_wf(kernel, r2, inv_h, alpha):
    """(W, F) at squared distance r2; zero beyond the support. F = (1/r) dW/dr."""
    q2 = r2 * inv_h * inv_h
    q = math.sqrt(q2)
    ih2 = inv_h * inv_h
    if kernel == WENDLAND:
        if q >= 2.0:
            return 0.0, 0.0
        t = 1.0 - 0.5 * q
        t3 = t * t * t
        return alpha * t3 * t * (2.0 * q + 1.0), -5.0 * alpha * t3 * ih2
    if kernel == CUBIC:
        if q >= 2.0:
            return 0.0, 0.0
        if q < 1.0:
            return (alpha * (1.0 - 1.5 * q2 + 0.75 * q2 * q),
                    alpha * (-3.0 + 2.25 * q) * ih2)
        t = 2.0 - q
        return alpha * 0.25 * t * t * t, -0.75 * alpha * t * t * ih2 / q
    if kernel == QUADRATIC:
        if q >= 2.0:
            return 0.0, 0.0
        w = alpha * (0.1875 * q2 - 0.75 * q + 0.75)
        if q == 0.0:
            return w, 0.0
        return w, alpha * (0.375 - 0.75 / q) * ih2
    # GAUSSIAN, truncated at q = 3
    if q >= 3.0:
        return 0.0, 0.0
    e = alpha * math.exp(-q2)
    return e, -2.0 * e * ih2
