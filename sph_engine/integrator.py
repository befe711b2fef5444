"""Time integration (paper section 2.6): the symplectic predictor-corrector of DualSPHysics
(Monaghan 2005; the default, two force evaluations per step) and three schemes with one force
evaluation per step (Verlet with a corrective Euler step, leap-frog, semi-implicit Euler); the
variable time step, and the per-step stability check. Element-wise kernels, any dimension.

Fluid particles move; wall particles (DBC) keep their position and velocity and only evolve
their density, which is clamped at rho0 from below so a wall never pulls fluid in
(DualSPHysics does the same).
"""
import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from .eos import tait_pressure
from .kinds import FLUID


class State(NamedTuple):
    """Positions, velocities (dim, N) and densities (N,): the half-step state."""
    pos: np.ndarray
    vel: np.ndarray
    rho: np.ndarray


@njit(parallel=True, cache=True)
def pressure_pass(rho, rho0, b, gamma, p_rho2):
    """P_i / rho_i^2 for the momentum equation; returns max rho (for the sound speed)."""
    rmax = 0.0
    for i in prange(rho.size):
        r = rho[i]
        p_rho2[i] = tait_pressure(r, rho0, b, gamma) / (r * r)
        rmax = max(rmax, r)
    return rmax


@njit(parallel=True, cache=True)
def step_limits(acc, vel, kind, mu_max, gravity):
    """max |a + g|^2, max |v|^2 over fluid particles and max mu over all, for the time step."""
    dim, n = acc.shape
    a2max = 0.0
    v2max = 0.0
    mumax = 0.0
    for i in prange(n):
        mumax = max(mumax, mu_max[i])
        if kind[i] != FLUID:
            continue
        a2 = 0.0
        v2 = 0.0
        for d in range(dim):
            a = acc[d, i] + gravity[d]
            a2 += a * a
            v2 += vel[d, i] * vel[d, i]
        a2max = max(a2max, a2)
        v2max = max(v2max, v2)
    return a2max, v2max, mumax


def time_step(h, cfl, c_max, a2max, v2max, mumax, nu=0.0):
    """Variable dt (Monaghan & Kos 1999 as in DualSPHysics): the smallest of
    force limit sqrt(h/|f|max), acoustic+viscous limit h/(c_max + max mu_ij),
    acoustic+convective limit h/(c_max + |v|max), and (laminar) 0.125 h^2/nu, times CFL.
    Returns (dt, name of the limit that set it)."""
    limits = {
        "force": math.sqrt(h / math.sqrt(a2max)) if a2max > 0.0 else math.inf,
        "viscous": h / (c_max + mumax),
        "sound+velocity": h / (c_max + math.sqrt(v2max)),
    }
    if nu > 0.0:
        limits["laminar"] = 0.125 * h * h / nu
    name = min(limits, key=limits.get)
    return cfl * limits[name], name


def predictor(p, rates, half_state: State, gravity, rho0, dt) -> None:
    """Symplectic predictor: half step from n to n+1/2. p: Particles at n; rates: PairRates at
    n; writes half_state. (The compiled kernel takes the arrays one by one: see
    interaction.make_interaction on numba and tuples of arrays in parallel loops.)"""
    predictor_kernel(p.pos, p.vel, p.rho, rates.acc, rates.drho, rates.xsph, p.kind, gravity,
                     rho0, dt, *half_state)


def corrector(p, rates, rho_h, gravity, rho0, dt) -> None:
    """Symplectic corrector, in place on p (Particles): v, rho, x from n to n+1 with the n+1/2
    rates (PairRates) and densities rho_h."""
    corrector_kernel(p.pos, p.vel, p.rho, rates.acc, rates.drho, rates.xsph, rho_h, p.kind,
                     gravity, rho0, dt)


@njit(parallel=True, cache=True)
def predictor_kernel(pos, vel, rho, acc, drho, xsph, kind, gravity, rho0, dt, pos_h, vel_h,
                     rho_h):
    dim, n = pos.shape
    half = 0.5 * dt
    use_xsph = xsph.shape[1] == n
    for i in prange(n):
        if kind[i] == FLUID:
            for d in range(dim):
                v = vel[d, i]
                u = v + xsph[d, i] if use_xsph else v
                pos_h[d, i] = pos[d, i] + half * u
                vel_h[d, i] = v + half * (acc[d, i] + gravity[d])
            rho_h[i] = rho[i] + half * drho[i]
        else:
            for d in range(dim):
                pos_h[d, i] = pos[d, i]
                vel_h[d, i] = vel[d, i]
            rho_h[i] = max(rho[i] + half * drho[i], rho0)


@njit(parallel=True, cache=True)
def corrector_kernel(pos, vel, rho, acc, drho, xsph, rho_h, kind, gravity, rho0, dt):
    """rho^{n+1} = rho^n (2 - eps)/(2 + eps), eps = -(drho/rho)^{n+1/2} dt (DualSPHysics)."""
    dim, n = pos.shape
    use_xsph = xsph.shape[1] == n
    for i in prange(n):
        eps = -drho[i] / rho_h[i] * dt
        r = rho[i] * (2.0 - eps) / (2.0 + eps)
        if kind[i] == FLUID:
            rho[i] = r
            for d in range(dim):
                v0 = vel[d, i]
                v1 = v0 + dt * (acc[d, i] + gravity[d])
                dx = 0.5 * (v0 + v1)
                if use_xsph:
                    dx += xsph[d, i]
                pos[d, i] += dt * dx
                vel[d, i] = v1
        else:
            rho[i] = max(r, rho0)


# The one-evaluation schemes, as run-time modes of one update kernel (a branch per particle
# costs nothing next to the pair loop; one compiled kernel serves them all).
VERLET, VERLET_EULER, LEAPFROG, EULER = 0, 1, 2, 3


@njit(parallel=True, cache=True)
def single_update(mode, pos, vel, rho, vel_hist, rho_hist, acc, drho, xsph, kind, gravity, rho0,
                  dt, kick, ghost_boundary):
    """n -> n+1 from the rates at n (acc without gravity, drho, XSPH), in place, per `mode`:

    VERLET (eq. 53):        v+ = v- + 2 dt a,  x+ = x + dt v + dt^2 a / 2,  rho+ = rho- + 2 dt D
                            (v-, rho-: the previous step's, kept in vel_hist, rho_hist)
    VERLET_EULER (eq. 54):  v+ = v + dt a,     x+ = x + dt v + dt^2 a / 2,  rho+ = rho + dt D
                            (every N steps: ties the odd and even sequences together again)
    LEAPFROG (eqs. 49-51):  v(n+1/2) = v(n-1/2) + kick a, x+ = x + dt v(n+1/2),
                            v+ = v(n+1/2) + dt a / 2 (the estimate the next forces see); the same
                            for rho. kick = (dt_prev + dt) / 2, dt / 2 on the first step; the
                            half-step values live in vel_hist, rho_hist.
    EULER (eq. 48):         v+ = v + dt a,  x+ = x + dt v+,  rho+ = rho + dt D (semi-implicit)

    Variable dt enters Verlet as in DualSPHysics (2 dt, not dt_prev + dt). XSPH adds its
    correction to the velocity that moves the particle. Walls (DBC) and bodies keep position and
    velocity; their density follows the same update, clamped at rho0 from below, except with
    ghost_boundary (mDBC: the ghost pass sets it before every evaluation), when it is left as
    that pass wrote it."""
    dim, n = pos.shape
    use_xsph = xsph.shape[1] == n
    half_dt2 = 0.5 * dt * dt
    for i in prange(n):
        fluid = kind[i] == FLUID
        if fluid:
            for d in range(dim):
                a = acc[d, i] + gravity[d]
                v = vel[d, i]
                s = xsph[d, i] if use_xsph else 0.0
                if mode == VERLET or mode == VERLET_EULER:
                    v1 = vel_hist[d, i] + 2.0 * dt * a if mode == VERLET else v + dt * a
                    pos[d, i] += dt * (v + s) + half_dt2 * a
                    vel_hist[d, i] = v
                elif mode == LEAPFROG:
                    vh = vel_hist[d, i] + kick * a
                    pos[d, i] += dt * (vh + s)
                    v1 = vh + 0.5 * dt * a
                    vel_hist[d, i] = vh
                else:
                    v1 = v + dt * a
                    pos[d, i] += dt * (v1 + s)
                vel[d, i] = v1
        r0 = rho[i]
        if ghost_boundary and not fluid:
            if rho_hist.size:
                rho_hist[i] = r0
            continue
        if mode == VERLET:
            r = rho_hist[i] + 2.0 * dt * drho[i]
            rho_hist[i] = r0
        elif mode == VERLET_EULER:
            r = r0 + dt * drho[i]
            rho_hist[i] = r0
        elif mode == LEAPFROG:
            rh = rho_hist[i] + kick * drho[i]
            r = rh + 0.5 * dt * drho[i]
            rho_hist[i] = rh if fluid else max(rh, rho0)
        else:
            r = r0 + dt * drho[i]
        rho[i] = r if fluid else max(r, rho0)


@njit(parallel=True, cache=True)
def count_bad(pos, vel, rho, kind, rho_lo, rho_hi, lo, hi, fluid_lo, fluid_hi):
    """Number of particles failing the stability check (non-finite, fluid density outside
    [rho_lo, rho_hi], outside the domain box [lo, hi], or fluid outside the box
    [fluid_lo, fluid_hi] it may occupy: the tank interior, i.e. leaked into a wall)."""
    dim, n = pos.shape
    bad = 0
    for i in prange(n):
        ok = np.isfinite(rho[i])
        for d in range(dim):
            x = pos[d, i]
            ok = ok and np.isfinite(x) and np.isfinite(vel[d, i]) and lo[d] <= x <= hi[d]
        if kind[i] == FLUID:
            ok = ok and rho_lo <= rho[i] <= rho_hi
            for d in range(dim):
                ok = ok and fluid_lo[d] <= pos[d, i] <= fluid_hi[d]
        if not ok:
            bad += 1
    return bad
