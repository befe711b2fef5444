"""The one neighbour loop that applies the pair terms a scene enabled.

`make_interaction(scheme)` builds, once per distinct `Scheme` (cached), a jitted loop over
particles i (prange) and their neighbours j. The scheme's choices are closure constants: a
term that is off is removed from the machine code by the compiler, not skipped at run time.
Floats that change with resolution (h, c0, ...) are run-time arguments in `prm`, so every
resolution reuses one compiled loop.

Outputs per particle: acc (dim, N) [m/s^2, without gravity], drho (N,) [kg/m^3/s],
xsph (dim, N) [m/s] (zero-sized when XSPH is off), mu_max (N,) [m/s] for the viscous time
step. Wall particles (kind WALL) get only drho, from fluid neighbours (dynamic boundary
particles, Crespo et al. 2007). Body particles (kind BODY) are moved by their body; with DBC
they get drho and the pressure/viscous acceleration from fluid neighbours (the force on the
body is sum m_k a_k); with the repulsive boundary they exchange only the Monaghan-Kos normal
force with fluid particles (normals (dim, N) are the body particles' world normals).
"""
import functools
import math
from typing import NamedTuple

import numba
import numpy as np
from numba import njit, prange

from .kernels import kernel_wf
from .kinds import BODY, FLUID, WALL
from .neighbours import row_span, separation
from . import schedule
from .schedule import GRABS, take
from .terms import (artificial_viscosity, continuity_mass, continuity_volume, density_diffusion,
                    hydrostatic_drho, laminar_viscosity, pressure_coefficient, repulsive_epsilon,
                    repulsive_force, xsph_coefficient)

# indices into the float parameter vector prm
P_H, P_INV_H, P_ALPHA_K, P_SUPPORT2, P_ETA2, P_C0, P_RHO0, P_VISC, P_DELTA_H_C0, P_XSPH, \
    P_GX, P_GY, P_GZ, P_GAMMA, P_DP, P_SWL, P_DEPTH, P_SPS_SMAG2, P_SPS_BLIN = range(19)
N_PRM = 19
MIN_RUN = 64  # particles per grab from the counter, at least (schedule.py)


class PairFields(NamedTuple):
    """What the pair loop reads, at the state it is evaluated at: pos, vel (dim, N), rho, mass,
    kind, P/rho^2 (N,), the body particles' world normals (dim, N or 0), and the SPS stress
    tau/rho^2 (3 or 6, N; (3 or 6, 0) without SPS), and the kernel correction L_i (dim*dim, N,
    row-major; (dim*dim, 0) without one: corrections.py)."""
    pos: np.ndarray
    vel: np.ndarray
    rho: np.ndarray
    mass: np.ndarray
    kind: np.ndarray
    p_rho2: np.ndarray
    normals: np.ndarray
    tau: np.ndarray
    corr: np.ndarray


class CellList(NamedTuple):
    """The neighbour cells of particles sorted by cell: each particle's cell (N,), the first
    particle of every cell (ncells + 1,), the cells holding fluid (ncells,), cells per axis (3,);
    with the Verlet list, each particle's neighbours index[start[i]:start[i+1]] (else empty)."""
    cell: np.ndarray
    cell_start: np.ndarray
    cell_fluid: np.ndarray
    ncell: np.ndarray
    list_start: np.ndarray
    list_index: np.ndarray


class PairRates(NamedTuple):
    """What the pair loop writes: acc (dim, N) [m/s^2, without gravity], drho (N,), XSPH
    velocity correction (dim, N, or (dim, 0) when off), max viscous mu (N,) for the time step,
    with SPS each fluid particle's velocity-gradient sums (3 or 6, N; else (3 or 6, 0)), and
    with particle shifting its grad C, div r and M sums (shifting.rows(dim), N; else 0 wide)."""
    acc: np.ndarray
    drho: np.ndarray
    xsph: np.ndarray
    mu_max: np.ndarray
    gradv: np.ndarray
    shift: np.ndarray


class Scheme(NamedTuple):
    """Compile-time choices of the interaction loop (hashable; ids, not names)."""
    dim: int
    kernel: int
    continuity: int = 0
    diffusion: int = 2
    viscosity: int = 0  # 0 artificial, 1 laminar, 2 laminar + SPS
    xsph: bool = False
    neighbours: int = 0  # 0 cell list, 1 all pairs (reference), 2 Verlet list (neighbours.py)
    body_bc: int = -1
    reach: int = 1      # cells per kernel support: neighbours lie within +-reach cells
    mdbc: bool = False  # boundary densities set from ghost nodes (mdbc.py), not by continuity
    correction: int = 0  # kernel correction L_i on every gradient: 0 none, 1 Shepard, 2 gradient
    shifting: bool = False  # sum grad C, div r and M for particle shifting (shifting.py)
    pair_once: bool = False  # each pair evaluated once (pair_once.py), not from both sides


def make_prm(h, alpha_kernel, support, c0, rho0, gamma, visc, delta, xsph_eps, gravity,
             dp=0.0, swl=0.0, depth=1.0, sps_smagorinsky=0.12, sps_blin=0.0066):
    """The run-time float parameters of the loop, in the P_* order. gravity has dim entries;
    dp, swl (still-water level) and depth feed the repulsive body boundary; the SPS constants
    C_s and C_I (filter width dp) the SPS stress pass."""
    g = np.zeros(3)
    g[:len(gravity)] = gravity
    prm = np.zeros(N_PRM)
    prm[P_H], prm[P_INV_H], prm[P_ALPHA_K] = h, 1.0 / h, alpha_kernel
    prm[P_SUPPORT2], prm[P_ETA2] = (support * h) ** 2, 0.01 * h * h
    prm[P_C0], prm[P_RHO0], prm[P_VISC] = c0, rho0, visc
    prm[P_DELTA_H_C0], prm[P_XSPH] = delta * h * c0, xsph_eps
    prm[P_GX], prm[P_GY], prm[P_GZ] = g
    prm[P_GAMMA] = gamma
    prm[P_DP], prm[P_SWL], prm[P_DEPTH] = dp, swl, depth
    prm[P_SPS_SMAG2] = (sps_smagorinsky * dp) ** 2
    prm[P_SPS_BLIN] = (2.0 / 3.0) * sps_blin * dp * dp
    return prm


@njit(inline="always", cache=True)
def fluid_near(cell_fluid, cx, cy, cz, nx, ny, nz, reach):
    """Is there a fluid particle in cell (cx, cy, cz) or a cell within `reach` of it?"""
    for zz in range(max(cz - reach, 0), min(cz + reach, nz - 1) + 1):
        for yy in range(max(cy - reach, 0), min(cy + reach, ny - 1) + 1):
            row = nx * (yy + ny * zz)
            for xx in range(max(cx - reach, 0), min(cx + reach, nx - 1) + 1):
                if cell_fluid[row + xx]:
                    return True
    return False


@functools.lru_cache(maxsize=None)
def make_interaction(scheme: Scheme):
    """The gather loop of this scheme: interact(fields, cells, prm, out). A pair-once scheme
    is pair_once.py's (pairs.make_pairs chooses)."""
    if scheme.pair_once:
        raise ValueError(f"{scheme}: a pair-once scheme; pairs.make_pairs builds its loop")
    DIM = scheme.dim
    KERNEL = scheme.kernel
    EQ19 = scheme.continuity == 1
    DIFF = scheme.diffusion
    LAMINAR = scheme.viscosity >= 1
    SPS = scheme.viscosity == 2
    KGC = scheme.correction != 0
    SHEPARD = scheme.correction == 1
    XSPH = scheme.xsph
    SHIFT = scheme.shifting
    ALL_PAIRS = scheme.neighbours == 1
    LIST = scheme.neighbours == 2
    BODIES = scheme.body_bc >= 0
    MDBC = scheme.mdbc
    REPULSIVE = scheme.body_bc == 1
    # index ranges per particle: one (all pairs, or the particle's Verlet list) or
    # (2 reach + 1)^(dim-1) rows of 2 reach + 1 cells (cell list; cells of side support / reach)
    R = scheme.reach
    SPAN = 2 * R + 1
    NRANGE = 1 if ALL_PAIRS or LIST else SPAN ** (DIM - 1)

    # The compiled loop takes the arrays one by one: numba's parallel loops lose writes to
    # arrays reached through a (named) tuple argument (numba issues #5872 and #7135, still
    # so in 0.68: drho and mu_max stayed zero here), so the named tuples stop at `interact`.
    @njit(parallel=True, cache=True)
    def pair_loop(pos, vel, rho, mass, kind, p_rho2, normals, tau, corr, cell, cell_start, cell_fluid,
                  ncell, list_start, list_index, prm, acc, drho, xsph, mu_max, gradv, shift,
                  threads, dynamic):
        n = rho.size
        h, inv_h, alpha_k = prm[P_H], prm[P_INV_H], prm[P_ALPHA_K]
        support2, eta2, c0, rho0 = prm[P_SUPPORT2], prm[P_ETA2], prm[P_C0], prm[P_RHO0]
        visc, delta_h_c0, eps = prm[P_VISC], prm[P_DELTA_H_C0], prm[P_XSPH]
        gx, gy, gz = prm[P_GX], prm[P_GY], prm[P_GZ]
        gamma = prm[P_GAMMA]
        dp, swl, depth = prm[P_DP], prm[P_SWL], prm[P_DEPTH]
        nx, ny = ncell[0], ncell[1]
        # the particles go to the threads in runs from a shared counter (schedule.py): sorted by
        # cell, the fluid fills the lower part of the index range, and numba's static halves
        # gave 1.38x on two threads (a 3D dam break at dp 0.03) against the pair-once loop's 1.85
        run = max(MIN_RUN, n // (GRABS * threads)) if dynamic else (n + threads - 1) // threads
        counter = np.zeros(1, np.int64)
        for t in prange(threads):
            nxt = end = 0
            dealt = 0  # static: runs dealt to this thread so far (one: its contiguous share)
            while True:
                if nxt == end:  # this run done: the next
                    nxt = take(counter, 0, run, t, dealt, threads, dynamic)
                    dealt += 1
                    if nxt >= n:
                        break
                    end = min(nxt + run, n)
                i = nxt
                nxt += 1
                ki = kind[i]
                fluid_i = ki == FLUID
                body_i = BODIES and ki == BODY
                xi0, xi1 = pos[0, i], pos[1, i]
                vi0, vi1 = vel[0, i], vel[1, i]
                xi2 = pos[2, i] if DIM == 3 else 0.0
                vi2 = vel[2, i] if DIM == 3 else 0.0
                rho_i, pr_i = rho[i], p_rho2[i]
                # rho_i / c_i^2 for the hydrostatic part of Fourtakas diffusion (once per particle)
                rc2_i = rho_i / (c0 * c0 * (rho_i / rho0) ** (gamma - 1.0)) if DIFF == 2 else 0.0
                c = cell[i]
                cx, cy, cz = c % nx, (c // nx) % ny, c // (nx * ny)
                a0 = a1 = a2 = 0.0
                dr = 0.0
                s0 = s1 = s2 = 0.0
                mu_i = 0.0
                gxx = gyy = gzz = gxy = gxz = gyz = 0.0  # SPS: velocity-gradient sums
                # shifting: grad C, div r, M (shifting.py)
                sc0 = sc1 = sc2 = sdiv = sm00 = sm01 = sm02 = sm11 = sm12 = sm22 = 0.0
                if SPS:  # tau_i / rho_i^2 (zero rows for walls and bodies)
                    if DIM == 2:
                        tixx, tixy, tiyy = tau[0, i], tau[1, i], tau[2, i]
                        tixz = tiyz = tizz = 0.0
                    else:
                        tixx, tixy, tixz = tau[0, i], tau[1, i], tau[2, i]
                        tiyy, tiyz, tizz = tau[3, i], tau[4, i], tau[5, i]
                else:
                    tixx = tixy = tixz = tiyy = tiyz = tizz = 0.0
                if KGC:  # L_i, row-major (identity for walls and bodies)
                    if DIM == 2:
                        l00, l01, l10, l11 = corr[0, i], corr[1, i], corr[2, i], corr[3, i]
                        l02 = l12 = l20 = l21 = l22 = 0.0
                    else:
                        l00, l01, l02 = corr[0, i], corr[1, i], corr[2, i]
                        l10, l11, l12 = corr[3, i], corr[4, i], corr[5, i]
                        l20, l21, l22 = corr[6, i], corr[7, i], corr[8, i]
                else:
                    l00 = l01 = l02 = l10 = l11 = l12 = l20 = l21 = l22 = 0.0
                # a wall or body particle takes nothing from other non-fluid particles: with no
                # fluid in its 3^dim cells (most wall particles, most of the time) its sums are 0
                # (and with mDBC a wall particle needs nothing from the loop at all)
                if MDBC and ki == WALL:
                    skip = True
                elif not (ALL_PAIRS or LIST or fluid_i) and not fluid_near(
                        cell_fluid, cx, cy, cz, nx, ny, ncell[2], R):
                    skip = True
                else:
                    skip = False
                for r in range(0 if skip else NRANGE):
                    if ALL_PAIRS:
                        j0, j1 = 0, n
                    elif LIST:  # the list keeps only pairs with fluid, in ascending order
                        j0, j1 = list_start[i], list_start[i + 1]
                    else:
                        j0, j1 = row_span(cell_start, cx, cy, cz, r, ncell, R, DIM)
                    for jj in range(j0, j1):
                        j = list_index[jj] if LIST else jj
                        r0, r1, r2_, rr2 = separation(pos, xi0, xi1, xi2, j, DIM)
                        if rr2 >= support2 or rr2 < 1e-24:
                            continue
                        fluid_j = kind[j] == FLUID
                        if not (fluid_i or fluid_j):
                            continue
                        u0 = vi0 - vel[0, j]
                        u1 = vi1 - vel[1, j]
                        u2 = vi2 - vel[2, j] if DIM == 3 else 0.0
                        m_j, rho_j = mass[j], rho[j]
                        if REPULSIVE and (body_i or kind[j] == BODY):
                            # Monaghan-Kos: only a normal force between fluid and body particles.
                            # The pair is seen from the body particle b (normal n_b) in both
                            # orders, so the two particles get equal and opposite forces.
                            if body_i:  # i = body, j = fluid
                                n0, n1 = normals[0, i], normals[1, i]
                                n2 = normals[2, i] if DIM == 3 else 0.0
                                sgn = -1.0
                                zf = pos[DIM - 1, j]
                            else:  # i = fluid, j = body
                                n0, n1 = normals[0, j], normals[1, j]
                                n2 = normals[2, j] if DIM == 3 else 0.0
                                sgn = 1.0
                                zf = xi2 if DIM == 3 else xi1
                            psi = sgn * (r0 * n0 + r1 * n1 + r2_ * n2)  # fluid - body, along n_b
                            xi_t = math.sqrt(max(rr2 - psi * psi, 0.0))
                            u_perp = sgn * (u0 * n0 + u1 * n1 + u2 * n2)
                            fr = repulsive_force(psi, xi_t, dp, h, c0,
                                                 repulsive_epsilon(zf - swl, depth, u_perp, c0))
                            if body_i:
                                fr *= -m_j / mass[i]
                            a0 += fr * n0
                            a1 += fr * n1
                            a2 += fr * n2
                            continue
                        w, f = kernel_wf(KERNEL, rr2, inv_h, alpha_k)
                        vdotx = u0 * r0 + u1 * r1 + u2 * r2_
                        # the kernel gradient is f q; q = x_ij, or L_i x_ij with a correction
                        if KGC:
                            q0 = l00 * r0 + l01 * r1 + l02 * r2_
                            q1 = l10 * r0 + l11 * r1 + l12 * r2_
                            q2 = l20 * r0 + l21 * r1 + l22 * r2_ if DIM == 3 else 0.0
                            vdotg = u0 * q0 + u1 * q1 + u2 * q2
                            fg = f * (r0 * q0 + r1 * q1 + r2_ * q2) / rr2  # x_ij . grad W / r2
                        else:
                            q0, q1, q2 = r0, r1, r2_
                            vdotg = vdotx
                            fg = f
                        if EQ19:
                            dr += continuity_volume(rho_i, m_j, rho_j, f * vdotg)
                        else:
                            dr += continuity_mass(m_j, f * vdotg)
                        if not (fluid_i or body_i):
                            continue  # walls only evolve their density
                        inv_r2e = 1.0 / (rr2 + eta2)  # shared by the diffusion and viscosity
                        if SHIFT and fluid_i:  # every neighbour kind fills the support
                            vf = m_j / rho_j * f  # V_j grad_i W_ij = vf x_ij
                            sc0 += vf * r0
                            sc1 += vf * r1
                            sdiv -= vf * rr2  # (x_j - x_i) . grad_i W_ij
                            sm00 -= vf * r0 * r0
                            sm01 -= vf * r0 * r1
                            sm11 -= vf * r1 * r1
                            if DIM == 3:
                                sc2 += vf * r2_
                                sm02 -= vf * r0 * r2_
                                sm12 -= vf * r1 * r2_
                                sm22 -= vf * r2_ * r2_
                        if DIFF != 0 and fluid_i and fluid_j:
                            drho_ji = rho_j - rho_i
                            if DIFF == 2:
                                drho_ji -= hydrostatic_drho(rc2_i, gx * r0 + gy * r1 + gz * r2_)
                            dr += density_diffusion(delta_h_c0, drho_ji, m_j / rho_j, fg, rr2,
                                                    inv_r2e)
                        cp = pressure_coefficient(m_j, pr_i, p_rho2[j])
                        if not LAMINAR:
                            pi_ij, mu = artificial_viscosity(visc, c0, h, vdotx, inv_r2e,
                                                             0.5 * (rho_i + rho_j))
                            cp -= m_j * pi_ij
                            if mu < 0.0:
                                mu_i = max(mu_i, -mu)
                        a0 += cp * f * q0
                        a1 += cp * f * q1
                        a2 += cp * f * q2
                        if LAMINAR:
                            k = laminar_viscosity(visc, m_j, rho_i, rho_j, fg, rr2, inv_r2e)
                            a0 += k * u0
                            a1 += k * u1
                            a2 += k * u2
                        if SPS:
                            if fluid_i:  # grad v_i = sum_j (m_j / rho_j) (v_j - v_i) grad_i W_ij
                                vf = -m_j / rho_j * f
                                gxx += vf * u0 * q0
                                gyy += vf * u1 * q1
                                gxy += vf * (u0 * q1 + u1 * q0)
                                if DIM == 3:
                                    gzz += vf * u2 * q2
                                    gxz += vf * (u0 * q2 + u2 * q0)
                                    gyz += vf * (u1 * q2 + u2 * q1)
                            # eq. 35: += m_j (tau_i / rho_i^2 + tau_j / rho_j^2) . grad_i W_ij
                            mf = m_j * f
                            if DIM == 2:
                                txx, txy, tyy = tixx + tau[0, j], tixy + tau[1, j], tiyy + tau[2, j]
                                a0 += mf * (txx * q0 + txy * q1)
                                a1 += mf * (txy * q0 + tyy * q1)
                            else:
                                txx, txy, txz = tixx + tau[0, j], tixy + tau[1, j], tixz + tau[2, j]
                                tyy, tyz, tzz = tiyy + tau[3, j], tiyz + tau[4, j], tizz + tau[5, j]
                                a0 += mf * (txx * q0 + txy * q1 + txz * q2)
                                a1 += mf * (txy * q0 + tyy * q1 + tyz * q2)
                                a2 += mf * (txz * q0 + tyz * q1 + tzz * q2)
                        if XSPH and fluid_i and fluid_j:
                            # Shepard-corrected kernel W / S_i (L_i = I / S_i), eq. 39
                            k = xsph_coefficient(eps, m_j, rho_i, rho_j, w * l00 if SHEPARD else w)
                            s0 -= k * u0
                            s1 -= k * u1
                            s2 -= k * u2
                acc[0, i] = a0
                acc[1, i] = a1
                if DIM == 3:
                    acc[2, i] = a2
                drho[i] = 0.0 if MDBC and not fluid_i else dr
                mu_max[i] = mu_i
                if SPS:
                    if DIM == 2:
                        gradv[0, i], gradv[1, i], gradv[2, i] = gxx, gxy, gyy
                    else:
                        gradv[0, i], gradv[1, i], gradv[2, i] = gxx, gxy, gxz
                        gradv[3, i], gradv[4, i], gradv[5, i] = gyy, gyz, gzz
                if SHIFT:
                    shift[0, i], shift[1, i] = sc0, sc1
                    if DIM == 2:
                        shift[2, i], shift[3, i], shift[4, i], shift[5, i] = sdiv, sm00, sm01, sm11
                    else:
                        shift[2, i], shift[3, i] = sc2, sdiv
                        shift[4, i], shift[5, i], shift[6, i] = sm00, sm01, sm02
                        shift[7, i], shift[8, i], shift[9, i] = sm11, sm12, sm22
                if XSPH:
                    xsph[0, i] = s0
                    xsph[1, i] = s1
                    if DIM == 3:
                        xsph[2, i] = s2

    def interact(fields: PairFields, cells: CellList, prm, out: PairRates) -> None:
        """Pair sums of every particle: fields, cells, prm (the P_* floats) -> out, in place."""
        # the thread count as an argument: numba.get_num_threads() inside the compiled loop
        # would keep it out of numba's cache
        pair_loop(*fields, *cells, prm, *out, numba.get_num_threads(), schedule.DYNAMIC)

    interact.pair_loop = pair_loop  # the compiled loop itself (inspection, tests)
    return interact
