"""Sub-particle-scale (SPS) turbulence, paper eqs. 33-35 (Dalrymple & Rogers 2006; DualSPHysics's
"Laminar+SPS"): the pair loop sums each fluid particle's velocity gradient (symmetric part)
while it evaluates the forces; this pass turns it into the stress tau / rho^2 that the next
evaluation's momentum equation takes, sum_j m_j (tau_i / rho_i^2 + tau_j / rho_j^2) . grad_i W_ij
(eq. 35). The stress lags the velocity by one force evaluation, as in DualSPHysics: it saves a
second neighbour pass. Components per particle: 2D (xx, xy, yy), 3D (xx, xy, xz, yy, yz, zz),
the same order for the gradient sums. A scene without SPS never runs these passes.
"""
from numba import njit, prange

from .kinds import FLUID
from .terms import sps_stress


def components(dim: int) -> int:
    """Independent entries of a symmetric dim x dim tensor."""
    return 3 if dim == 2 else 6


@njit(parallel=True, cache=True)
def sps_stress_pass(gradv, rho, kind, smag2, blin, tau):
    """tau / rho^2 of every fluid particle from its gradient sums (0 for walls and bodies: the
    fluid side of a pair carries the stress)."""
    ncomp, n = gradv.shape
    for i in prange(n):
        if kind[i] != FLUID:
            for c in range(ncomp):
                tau[c, i] = 0.0
            continue
        inv_rho = 1.0 / rho[i]  # tau/rho from the term, so one more 1/rho gives tau/rho^2
        if ncomp == 3:
            xx, xy, _, yy, _, _ = sps_stress(gradv[0, i], gradv[2, i], 0.0, gradv[1, i], 0.0,
                                             0.0, smag2, blin)
            tau[0, i], tau[1, i], tau[2, i] = xx * inv_rho, xy * inv_rho, yy * inv_rho
        else:
            xx, xy, xz, yy, yz, zz = sps_stress(gradv[0, i], gradv[3, i], gradv[5, i],
                                                gradv[1, i], gradv[2, i], gradv[4, i], smag2,
                                                blin)
            tau[0, i], tau[1, i], tau[2, i] = xx * inv_rho, xy * inv_rho, xz * inv_rho
            tau[3, i], tau[4, i], tau[5, i] = yy * inv_rho, yz * inv_rho, zz * inv_rho
