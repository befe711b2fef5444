"""Pair terms of the WCSPH equations: one small function per term, of pair quantities only.

Conventions: x_ij = x_i - x_j, v_ij = v_i - v_j, grad_i W_ij = F x_ij (F <= 0, see kernels.py),
so x_ij . grad_i W_ij = F r2 and v_ij . grad_i W_ij = F (v_ij . x_ij). eta2 = 0.01 h^2 keeps
1/r2 finite; the terms take inv_r2e = 1 / (r2 + eta2), computed once per pair. Equation numbers
are those of Woodgate et al., ERF 2013 ("paper").
"""
import math

from numba import njit


@njit(cache=True)
def continuity_mass(m_j, vdotgrad):
    """drho_i/dt contribution, paper eq. 17: m_j v_ij . grad_i W_ij."""
    return m_j * vdotgrad


@njit(cache=True)
def continuity_volume(rho_i, m_j, rho_j, vdotgrad):
    """drho_i/dt contribution, paper eq. 19: rho_i (m_j / rho_j) v_ij . grad_i W_ij."""
    return rho_i * m_j / rho_j * vdotgrad


@njit(cache=True)
def hydrostatic_drho(rho_over_c2_i, g_dot_xij):
    """rho^H_j - rho^H_i of a hydrostatic column (Fourtakas et al. 2019), to first order in dz.

    In a still column dp = rho g . dx and drho = dp / c^2, so
    rho^H_j - rho^H_i = (rho_i / c_i^2) g . (x_j - x_i) = -(rho_i / c_i^2) g . x_ij, with the
    Tait sound speed c_i^2 = c0^2 (rho_i/rho0)^(gamma-1) of particle i. Over a pair distance
    (< 2h) this is within 0.5 % of the exact Tait difference in any column we run.
    """
    return -rho_over_c2_i * g_dot_xij


@njit(cache=True)
def density_diffusion(delta_h_c0, drho_ji, vol_j, F, r2, inv_r2e):
    """delta-SPH density diffusion, Molteni & Colagrossi 2009:
    delta h c0 sum_j psi_ij . grad_i W_ij V_j with psi_ij = 2 (rho_j - rho_i) x_ji / (r2 + eta2),
    V_j = m_j / rho_j.

    `drho_ji` is rho_j - rho_i (Molteni-Colagrossi) or rho_j - rho_i - (rho^H_j - rho^H_i)
    (Fourtakas et al. 2019), which removes the hydrostatic part so a still tank stays still.
    inv_r2e = 1 / (r2 + eta2) and V_j come in computed once (a pair's terms share the one, a
    particle's pairs the other): a division costs several multiplications. The factor before
    drho_ji is written first and is the same for both sides of a pair, so once the pair-once
    loop's two calls are inlined the compiler computes it once.
    """
    return -2.0 * delta_h_c0 * F * r2 * inv_r2e * drho_ji * vol_j


@njit(cache=True)
def pressure_coefficient(m_j, p_rho2_i, p_rho2_j):
    """Momentum, paper eq. 29 (pressure part): dv_i/dt += -m_j (P_i/rho_i^2 + P_j/rho_j^2) grad_i W_ij.

    Returned as the scalar c with dv_i/dt += c F x_ij.
    """
    return -m_j * (p_rho2_i + p_rho2_j)


@njit(cache=True)
def artificial_viscosity(alpha, c0, h, vdotx, inv_r2e, rho_bar):
    """Monaghan 1992 artificial viscosity Pi_ij, paper eq. 30, and mu_ij for the time step.

    Pi_ij = -alpha c mu_ij / rho_bar for approaching pairs (v_ij . x_ij < 0), zero otherwise,
    with mu_ij = h v_ij . x_ij / (r2 + eta2) (inv_r2e = 1 / (r2 + eta2)). c is the reference
    sound speed c0, as in DualSPHysics 5. Momentum gets -m_j Pi_ij grad_i W_ij.
    """
    mu = h * vdotx * inv_r2e
    if vdotx < 0.0:
        return -alpha * c0 * mu / rho_bar, mu
    return 0.0, mu


@njit(cache=True)
def laminar_viscosity(nu0, m_j, rho_i, rho_j, F, r2, inv_r2e):
    """Laminar viscosity, paper eqs. 31-32 (Lo & Shao 2002):
    dv_i/dt += m_j 4 nu0 (x_ij . grad_i W_ij) / ((rho_i + rho_j)(r2 + eta2)) v_ij,
    inv_r2e = 1 / (r2 + eta2).

    Returned as the scalar k with dv_i/dt += k v_ij (k <= 0: it damps relative motion).
    """
    return 4.0 * nu0 * m_j * F * r2 * inv_r2e / (rho_i + rho_j)


@njit(cache=True)
def xsph_coefficient(eps, m_j, rho_i, rho_j, w):
    """XSPH, paper eq. 38 (Monaghan 1989): dx_i/dt = v_i + eps sum_j m_j/rho_bar_ij W_ij v_ji.

    Returned as the scalar k with the correction += k v_ji.
    """
    return eps * m_j * w / (0.5 * (rho_i + rho_j))


@njit(cache=True)
def repulsive_force(psi, xi, dp, h, c0, eps):
    """Monaghan & Kos 1999 boundary force per unit fluid mass, along the boundary normal:
    f = R(psi) P(xi) eps, R = A (1 - q)/sqrt(q), q = psi/(2h), A = 0.01 c0^2 / h,
    P = (1 + cos(2 pi xi / dp)) / 2 for xi < dp (so the force is smooth along a wall of spacing dp).
    psi is the fluid particle's distance along the normal, xi across it. A fluid particle on or
    behind the boundary particle (psi <= 0.02 h) gets the force of psi = 0.02 h, pushing it out.
    """
    q = max(psi, 0.02 * h) / (2.0 * h)
    if q >= 1.0 or xi >= dp:
        return 0.0
    r = 0.01 * c0 * c0 / h * (1.0 - q) / math.sqrt(q)
    return r * 0.5 * (1.0 + math.cos(2.0 * math.pi * xi / dp)) * eps


@njit(cache=True)
def repulsive_epsilon(z_rel, depth, u_perp, c0):
    """Monaghan-Kos correction eps(z, u_perp) = eps(z) + eps(u_perp) (SPHysics user guide):
    the force grows with the local hydrostatic pressure (z_rel: height above still water, depth:
    still-water depth) and with the approach speed u_perp < 0 along the normal."""
    if z_rel >= 0.0:
        ez = 0.02
    elif -z_rel <= depth:
        ez = -z_rel / depth + 0.02
    else:
        ez = 1.0
    eu = 0.0
    if u_perp < 0.0:
        eu = min(20.0 * -u_perp / c0, 1.0)
    return ez + eu


@njit(cache=True)
def sps_stress(gxx, gyy, gzz, gxy, gxz, gyz, smag2, blin):
    """Sub-particle-scale stress tau / rho, paper eqs. 33-34 (Dalrymple & Rogers 2006), from the
    particle's velocity gradient: gaa = du_a/dx_a, gab = du_a/dx_b + du_b/dx_a (so the strain
    rate S_ab = gab / 2 off the diagonal; 0 for the axes a 2D run lacks):

        |S| = sqrt(2 S_ab S_ab),  nu_t = (C_s dp)^2 |S|   (Smagorinsky)
        tau_ab / rho = 2 nu_t S_ab - (2/3) nu_t S_kk delta_ab - (2/3) C_I dp^2 |S|^2 delta_ab

    smag2 = (C_s dp)^2, blin = (2/3) C_I dp^2. Returns (xx, xy, xz, yy, yz, zz)."""
    s2 = 2.0 * (gxx * gxx + gyy * gyy + gzz * gzz) + gxy * gxy + gxz * gxz + gyz * gyz
    nut = smag2 * math.sqrt(s2)
    iso = -(2.0 / 3.0) * nut * (gxx + gyy + gzz) - blin * s2
    return (2.0 * nut * gxx + iso, nut * gxy, nut * gxz, 2.0 * nut * gyy + iso, nut * gyz,
            2.0 * nut * gzz + iso)
