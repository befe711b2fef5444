"""Each physics term against a hand computation (conventions of sph_engine/terms.py)."""
import math

import numpy as np
import pytest

from sph_engine import terms
from sph_engine.eos import hydrostatic_density, sound_speed, tait_b, tait_pressure
from sph_engine.integrator import time_step

# one pair: i at the origin, j at (0.3, 0.4) * h; F is any negative kernel factor
H = 0.05
XI, XJ = np.zeros(2), np.array([0.3, 0.4]) * H
VI, VJ = np.array([1.0, 0.9]), np.array([-0.2, -0.7])
X_IJ, V_IJ = XI - XJ, VI - VJ
R2 = X_IJ @ X_IJ
ETA2 = 0.01 * H * H
F = -123.0
GRAD = F * X_IJ


def test_woodgate_2013_eq_17_and_19_continuity_forms():
    assert terms.continuity_mass(2.5, F * (V_IJ @ X_IJ)) == pytest.approx(2.5 * V_IJ @ GRAD)
    assert terms.continuity_volume(1010.0, 2.5, 990.0, F * (V_IJ @ X_IJ)) == pytest.approx(
        1010.0 * 2.5 / 990.0 * V_IJ @ GRAD)


def test_molteni_colagrossi_2009_density_diffusion_flows_from_dense_to_light():
    # Molteni-Colagrossi: psi_ij = 2 (rho_j - rho_i) x_ji / (r2 + eta2)
    delta_h_c0, m_j, rho_i, rho_j = 0.1 * H * 30.0, 2.5, 1000.0, 1003.0
    psi = 2 * (rho_j - rho_i) * (-X_IJ) / (R2 + ETA2)
    hand = delta_h_c0 * psi @ GRAD * m_j / rho_j
    got = terms.density_diffusion(delta_h_c0, rho_j - rho_i, m_j / rho_j, F, R2, 1 / (R2 + ETA2))
    assert got == pytest.approx(hand)
    assert got > 0  # the lighter particle i gains density


def test_fourtakas_2019_hydrostatic_drho_matches_tait_column():
    rho0, c0, gamma = 1000.0, 40.0, 7.0
    b = tait_b(rho0, c0, gamma)
    g = np.array([0.0, -9.81])
    zi, zj = 0.50, 0.45  # j is 5 cm deeper below a surface at 1 m
    exact = hydrostatic_density(1 - zj, rho0, b, gamma, 9.81) - hydrostatic_density(1 - zi, rho0, b, gamma, 9.81)
    rho_i = hydrostatic_density(1 - zi, rho0, b, gamma, 9.81)
    c_i = sound_speed(rho_i, rho0, c0, gamma)
    lin = terms.hydrostatic_drho(rho_i / c_i**2, g @ np.array([0.0, zi - zj]))
    assert lin == pytest.approx(exact, rel=5e-3)
    assert lin > 0


def test_woodgate_2013_eq_29_pressure_and_monaghan_1992_artificial_viscosity():
    m_j, pi, pj = 2.5, 3e3 / 1000**2, 5e3 / 1010**2
    assert terms.pressure_coefficient(m_j, pi, pj) == pytest.approx(-m_j * (pi + pj))
    alpha, c0, rho_bar = 0.1, 30.0, 1005.0
    vdotx = V_IJ @ X_IJ
    assert vdotx < 0  # approaching
    pi_ij, mu = terms.artificial_viscosity(alpha, c0, H, vdotx, 1 / (R2 + ETA2), rho_bar)
    mu_hand = H * vdotx / (R2 + ETA2)
    assert mu == pytest.approx(mu_hand)
    assert pi_ij == pytest.approx(-alpha * c0 * mu_hand / rho_bar) and pi_ij > 0
    assert terms.artificial_viscosity(alpha, c0, H, -vdotx, 1 / (R2 + ETA2), rho_bar)[0] == 0.0


def test_lo_shao_2002_laminar_viscosity_and_monaghan_1989_xsph():
    nu, m_j, rho_i, rho_j = 1e-6, 2.5, 1000.0, 1010.0
    k = terms.laminar_viscosity(nu, m_j, rho_i, rho_j, F, R2, 1 / (R2 + ETA2))
    hand = m_j * 4 * nu * (X_IJ @ GRAD) / ((rho_i + rho_j) * (R2 + ETA2))
    assert k == pytest.approx(hand) and k < 0
    eps, w = 0.5, 77.0
    assert terms.xsph_coefficient(eps, m_j, rho_i, rho_j, w) == pytest.approx(
        eps * m_j * w / (0.5 * (rho_i + rho_j)))


def test_tait_eos_woodgate_2013_eq_36_37_and_c2_equals_dp_drho():
    rho0, c0, gamma = 1000.0, 40.0, 7.0
    b = tait_b(rho0, c0, gamma)
    assert b == pytest.approx(c0**2 * rho0 / gamma)
    assert tait_pressure(rho0, rho0, b, gamma) == 0.0
    assert tait_pressure(1010.0, rho0, b, gamma) == pytest.approx(b * (1.01**7 - 1))
    assert tait_pressure(1010.0, rho0, b, 6.5) == pytest.approx(b * (1.01**6.5 - 1))
    # c^2 = dP/drho
    e = 1e-4
    dpdr = (tait_pressure(1010.0 + e, rho0, b, gamma) - tait_pressure(1010.0 - e, rho0, b, gamma)) / (2 * e)
    assert sound_speed(1010.0, rho0, c0, gamma) == pytest.approx(math.sqrt(dpdr), rel=1e-8)
    assert tait_pressure(hydrostatic_density(2.0, rho0, b, gamma, 9.81), rho0, b, gamma) == \
        pytest.approx(rho0 * 9.81 * 2.0)


def test_monaghan_kos_1999_time_step_limits():
    h, cfl = 0.01, 0.2
    dt, name = time_step(h, cfl, c_max=30.0, a2max=1e12, v2max=4.0, mumax=1.0)
    assert name == "force" and dt == pytest.approx(cfl * math.sqrt(h / 1e6))
    dt, name = time_step(h, cfl, c_max=30.0, a2max=1.0, v2max=4.0, mumax=1.0)
    assert name == "sound+velocity" and dt == pytest.approx(cfl * h / 32.0)
    dt, name = time_step(h, cfl, 30.0, 1.0, 0.0, 5.0)
    assert name == "viscous" and dt == pytest.approx(cfl * h / 35.0)
    dt, name = time_step(h, cfl, 30.0, 1.0, 0.0, 0.0, nu=1.0)
    assert name == "laminar" and dt == pytest.approx(cfl * 0.125 * h * h)
