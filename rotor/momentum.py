"""Rotor aerodynamics in coefficient form: uniform-inflow blade-element thrust, Glauert's
momentum inflow in hover, climb, descent and forward flight, the Cheeseman-Bennett ground
effect with its forward-speed correction, profile torque and longitudinal blowback.

Notation (Johnson, Helicopter Theory; Leishman, Principles of Helicopter Aerodynamics, ch. 2-3):
tip speed Omega R; advance ratio mu = in-plane airspeed / (Omega R); inflow ratio lambda = (flow
down through the disk) / (Omega R) = lambda_c + lambda_i, with lambda_c the free stream's part
(climb, or mu tan(alpha) of a disk tilted nose-down into the wind) and lambda_i the induced part;
C_T = T / (rho A (Omega R)^2), C_Q = Q / (rho A (Omega R)^2 R). Angles in radians. Pure
functions of floats: no numpy, no state, cheap enough to run each coupling step.
"""
import math


def thrust_coefficient(theta0, twist, mu, lam, sigma, lift_slope):
    """C_T = (sigma a / 2) [theta0 (1/3 + mu^2/2) + twist (1 + mu^2) / 4 - lambda / 2]: blade
    element theory with uniform inflow, root pitch theta0 and linear twist (Leishman eq. 3.116,
    reverse flow and tip loss neglected)."""
    return 0.5 * sigma * lift_slope * (theta0 * (1.0 / 3.0 + 0.5 * mu * mu)
                                       + 0.25 * twist * (1.0 + mu * mu) - 0.5 * lam)


def hover_collective(ct, twist, sigma, lift_slope):
    """The root pitch theta0 that gives C_T in hover out of ground effect (lambda = sqrt(C_T/2)),
    from thrust_coefficient at mu = 0."""
    lam = math.sqrt(max(ct, 0.0) / 2.0)
    return 3.0 * (2.0 * ct / (sigma * lift_slope) - 0.25 * twist + 0.5 * lam)


def ground_factor(z_over_r, mu_over_lambda_i, z_min_over_r):
    """k_G = 1 - (R / 4z)^2 / (1 + (V / v_i)^2): the induced velocity in ground effect over its
    value out of it, from the image source of Cheeseman & Bennett (1955), with their
    forward-speed correction (V / v_i = mu / lambda_i). z/R is clipped at z_min_over_r (the
    image model is singular at z/R = 1/4); the effect fades as (R / 4z)^2: 0.06 % at z = 5 R."""
    zr = max(z_over_r, z_min_over_r)
    return 1.0 - (1.0 / (4.0 * zr)) ** 2 / (1.0 + mu_over_lambda_i ** 2)


def induced_inflow(ct, mu, lam_c, k_ground=1.0):
    """Glauert: lambda_i = k_G C_T / (2 sqrt(mu^2 + lambda^2)), lambda = lambda_c + lambda_i, at a
    given C_T. Returns lambda_i. The branch with flow down through the disk (lambda > 0, unique
    there) except in a descent faster than 2 v_h at an advance ratio below the hover inflow,
    where the slipstream reverses (the windmill-brake state, lambda < 0). In the vortex-ring
    state between (axial descent between 0 and 2 v_h at low mu) momentum theory has no valid
    solution; the flow-down root is returned there and `vortex_ring` flags it."""
    if ct == 0.0 or k_ground == 0.0:
        return 0.0
    c = k_ground * ct

    def f(lam):
        return lam - lam_c - c / (2.0 * math.sqrt(mu * mu + lam * lam))
    span = abs(lam_c) + math.sqrt(abs(c) / 2.0) + 1e-9
    return _root(f, lam_c, span, _windmill(lam_c, mu, c)) - lam_c


def trimmed_inflow(theta0, twist, mu, lam_c, sigma, lift_slope, k_ground=1.0):
    """(lambda, C_T) at a collective: blade-element C_T(lambda) and Glauert's inflow solved
    together (one equation in lambda: lambda - lambda_c - k_G C_T(lambda) / (2 sqrt(mu^2 +
    lambda^2)) = 0), on the branch induced_inflow picks."""
    def ct_of(lam):
        return thrust_coefficient(theta0, twist, mu, lam, sigma, lift_slope)

    def f(lam):
        r = math.sqrt(mu * mu + lam * lam)
        return lam - lam_c - (k_ground * ct_of(lam) / (2.0 * r) if r > 0.0 else math.copysign(1e300, ct_of(lam)))
    ct0 = max(abs(ct_of(0.0)), abs(ct_of(lam_c)), 1e-12)
    span = abs(lam_c) + math.sqrt(k_ground * ct0 / 2.0) + 1.0
    lam = _root(f, lam_c, span, False)
    if _windmill(lam_c, mu, k_ground * ct_of(lam)):
        lam = _root(f, lam_c, span, True)
    return lam, ct_of(lam)


def _windmill(lam_c, mu, ct):
    lam_h = math.sqrt(max(ct, 0.0) / 2.0)
    return mu < lam_h and lam_c <= -2.0 * lam_h


def _root(f, lam_c, span, windmill):
    """A root of f: on the flow-down branch (lambda > 0) where f changes sign there and the
    windmill branch is not asked for, else the one nearest lambda_c below zero (the windmill
    state's: its slipstream slowed, not reversed). f(lambda) -> +inf as lambda grows."""
    # imported here: scipy.optimize brings scipy.spatial and more, ~0.4 s of the start of
    # every process that reads a scene with a rotor, most of which never solve an inflow
    from scipy.optimize import brentq
    if not windmill and f(1e-12) < 0.0:
        hi = max(lam_c, 0.0) + span
        while f(hi) <= 0.0:
            hi = 2.0 * hi + 1.0
        return brentq(f, 1e-12, hi, xtol=1e-15, rtol=1e-13)
    lo = min(lam_c, 0.0) - span
    while f(lo) >= 0.0:
        lo = 2.0 * lo - 1.0
    for j in range(1, 257):  # the first sign change above lo, below zero
        x = lo * (1.0 - j / 256.0) - 1e-12
        if f(x) >= 0.0:
            return brentq(f, lo, x, xtol=1e-15, rtol=1e-13)
    return _root(f, lam_c, span, False)  # none below zero: the flow-down root after all


def vortex_ring(lam_c, mu, ct):
    """True in the vortex-ring state, where momentum theory fails: axial descent 0 < -V_c < 2 v_h
    (Johnson: -2 < V_c / v_h < 0) at an advance ratio below the hover inflow."""
    lam_h = math.sqrt(max(ct, 0.0) / 2.0)
    return lam_h > 0.0 and mu < lam_h and -2.0 * lam_h < lam_c < 0.0


def torque_coefficient(ct, lam, mu, sigma, cd0):
    """C_Q = C_P = C_T lambda + (sigma C_d0 / 8)(1 + 4.65 mu^2): induced and climb (or
    propulsive) power from the uniform inflow, plus profile power with Stepniewski's 4.65
    (Leishman eq. 5.29); the in-plane H-force is neglected."""
    return ct * lam + sigma * cd0 / 8.0 * (1.0 + 4.65 * mu * mu)


def blowback(theta0, twist, lam, mu):
    """a1 = 2 mu (4/3 theta0 + twist - lambda) / (1 - mu^2 / 2): the longitudinal tilt of the
    tip-path plane away from the in-plane wind, of a centrally hinged rotor (Bramwell, Helicopter
    Dynamics, eq. 3.26 with linear twist) [rad]."""
    return 2.0 * mu * (4.0 / 3.0 * theta0 + twist - lam) / (1.0 - 0.5 * mu * mu)
