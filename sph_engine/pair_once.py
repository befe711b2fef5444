"""The pair loop that evaluates each pair once and gives both particles their share.

The gather loop (interaction.py) visits every pair from both sides so that a thread only ever
writes its own particle: race-free, but the distance, the kernel and every term are computed
twice. Here particle i takes only partners j after it in cell order (the rows of cells ahead of
its own, and j > i in its own row) and writes j's share too, so each interacting pair is
computed once. The writes to j are kept race-free by colouring blocks of cells: a block is
one cell layer along the slowest axis of the cell order (z in 3D, y in 2D) and a band of
`reach` cells along the next (y in 3D, x in 2D), a contiguous run of particles. A particle's
partners lie in the layers 0..reach ahead of its own and within reach cells across, so blocks
whose layers differ by a multiple of reach + 1, or whose bands differ by a multiple of 3, write
disjoint particles: 3 (reach + 1) colours run one after the other, the blocks of a colour in
parallel, each thread taking the next run of blocks from a shared counter (schedule.py: the
fluid fills the blocks unevenly, and a thread the machine takes off its core would otherwise
hold the colour back). Every particle receives its shares in the same order whatever the number
of threads and whichever thread ran a block: the result is deterministic (it
differs from the gather loop only in the order of the sums, a few units in the last place).

Antisymmetry gives j's share of each term from i's (x_ji = -x_ij, u_ji = -u_ij):
continuity (paper eqs. 18-19) m_i F u_ij.x_ij; the pressure and artificial viscosity (eqs. 23,
30) with m_i in place of m_j; the laminar term (eq. 31) likewise; Fourtakas' diffusion (eq. 21)
with rho_i - rho_j and j's hydrostatic part. Terms with no antisymmetric form here (kernel
corrections, SPS, XSPH, shifting's sums, the repulsive body force, mDBC walls) are left to the
gather loop (SPHOptions.gather_only names them).
"""
import functools

import numba
import numpy as np
from numba import njit, prange

from .interaction import (P_ALPHA_K, P_C0, P_DELTA_H_C0, P_ETA2, P_GAMMA, P_GX, P_GY, P_GZ, P_H,
                          P_INV_H, P_RHO0, P_SUPPORT2, P_VISC, Scheme, fluid_near)
from .kernels import kernel_wf
from .kinds import BODY, FLUID
from .neighbours import row_span, separation
from . import schedule
from .schedule import GRABS, take
from .terms import (artificial_viscosity, continuity_mass, continuity_volume, density_diffusion,
                    hydrostatic_drho, laminar_viscosity, pressure_coefficient)


@functools.lru_cache(maxsize=None)
def make_pair_once(scheme: Scheme):
    """The pair-once loop of a scheme (interaction.make_interaction's, pair_once=True)."""
    if (scheme.neighbours != 0 or scheme.mdbc or scheme.body_bc == 1 or scheme.correction
            or scheme.viscosity == 2 or scheme.xsph or scheme.shifting):
        raise ValueError(f"{scheme}: terms the pair-once loop has no form for "
                         "(SPHOptions.gather_only)")
    DIM = scheme.dim
    KERNEL = scheme.kernel
    EQ19 = scheme.continuity == 1
    DIFF = scheme.diffusion
    LAMINAR = scheme.viscosity == 1
    BODIES = scheme.body_bc >= 0
    R = scheme.reach
    SPAN = 2 * R + 1
    NRANGE = SPAN ** (DIM - 1)
    OWN = (NRANGE - 1) // 2      # the row through the particle's own cell
    LAYER_COLOURS = R + 1        # layers s, s + R + 1, ... write disjoint layers
    BAND_COLOURS = 3             # bands b, b + 3, ... of R cells write disjoint bands

    @njit(parallel=True, cache=True)
    def prepare(rho, mass, kind, prm, acc, drho, mu_max, rc2, vol):
        """Zero the sums (they are added to from both sides); each particle's volume m / rho
        for the diffusion (a division per particle, not one per pair and side) and rho / c^2 of
        every fluid particle for the hydrostatic part of Fourtakas' diffusion."""
        c0, rho0, gamma = prm[P_C0], prm[P_RHO0], prm[P_GAMMA]
        for i in prange(rho.size):
            for d in range(DIM):
                acc[d, i] = 0.0
            drho[i] = 0.0
            mu_max[i] = 0.0
            if DIFF != 0:
                vol[i] = mass[i] / rho[i]
            if DIFF == 2:
                r = rho[i]
                rc2[i] = r / (c0 * c0 * (r / rho0) ** (gamma - 1.0))

    # fused multiply-adds and x / y as x * (1 / y) where LLVM sees fit (`contract`, `arcp`; no
    # reassociation: the order of every sum stays as written, so the result is still the same
    # bits on any number of threads): 3-6 % off this loop (dam-break-3d, dp 0.04 and 0.02), the
    # sums within 1e-14 of the exactly rounded ones. The gather loop stays without: its cell-list
    # and all-pairs forms, compiled apart, must agree bit for bit.
    @njit(parallel=True, cache=True, fastmath={"contract", "arcp"})
    def blocks(pos, vel, rho, mass, kind, p_rho2, cell, cell_start, cell_fluid, ncell, prm,
               acc, drho, mu_max, rc2, vol, layer_colour, band_colour, threads, counter,
               dynamic):
        h, inv_h, alpha_k = prm[P_H], prm[P_INV_H], prm[P_ALPHA_K]
        support2, eta2, c0 = prm[P_SUPPORT2], prm[P_ETA2], prm[P_C0]
        visc, delta_h_c0 = prm[P_VISC], prm[P_DELTA_H_C0]
        gx, gy, gz = prm[P_GX], prm[P_GY], prm[P_GZ]
        nx, ny = ncell[0], ncell[1]
        nlayer, nacross = ncell[DIM - 1], ncell[DIM - 2]
        per_layer = nx * ny if DIM == 3 else nx
        per_across = nx if DIM == 3 else 1  # cells per step along the band axis
        nband = (nacross + R - 1) // R
        na = (nlayer - layer_colour + LAYER_COLOURS - 1) // LAYER_COLOURS
        nb = (nband - band_colour + BAND_COLOURS - 1) // BAND_COLOURS
        ntask = max(na, 0) * max(nb, 0)
        colour = layer_colour * BAND_COLOURS + band_colour
        # dynamic: each thread takes the next `chunk` blocks from the shared counter, ~GRABS
        # per thread and colour (schedule.py); static: every threads-th block
        chunk = max(1, ntask // (GRABS * threads)) if dynamic else 1
        for t in prange(threads):
            q = q_end = 0
            dealt = 0  # static: blocks dealt to this thread so far
            while True:
                if q == q_end:  # this grab done: the next
                    q = take(counter, colour, chunk, t, dealt, threads, dynamic)
                    dealt += 1
                    if q >= ntask:
                        break
                    q_end = min(q + chunk, ntask)
                s = layer_colour + (q // nb) * LAYER_COLOURS
                b = band_colour + (q % nb) * BAND_COLOURS
                q += 1
                c0_ = s * per_layer + b * R * per_across
                c1_ = s * per_layer + min((b + 1) * R, nacross) * per_across
                for i in range(cell_start[c0_], cell_start[c1_]):
                    ki = kind[i]
                    fluid_i = ki == FLUID
                    moves_i = fluid_i or (BODIES and ki == BODY)  # takes an acceleration
                    c = cell[i]
                    cx, cy, cz = c % nx, (c // nx) % ny, c // (nx * ny)
                    if not fluid_i and not fluid_near(cell_fluid, cx, cy, cz, nx, ny, ncell[2], R):
                        continue  # a wall or body particle with no fluid within reach
                    xi0, xi1 = pos[0, i], pos[1, i]
                    vi0, vi1 = vel[0, i], vel[1, i]
                    xi2 = pos[2, i] if DIM == 3 else 0.0
                    vi2 = vel[2, i] if DIM == 3 else 0.0
                    rho_i, pr_i, m_i = rho[i], p_rho2[i], mass[i]
                    rc2_i = rc2[i] if DIFF == 2 else 0.0
                    vol_i = vol[i] if DIFF != 0 else 0.0
                    a0 = a1 = a2 = 0.0
                    dr = 0.0
                    mu_i = 0.0
                    for r in range(OWN, NRANGE):
                        j0, j1 = row_span(cell_start, cx, cy, cz, r, ncell, R, DIM)
                        if r == OWN:
                            j0 = max(j0, i + 1)  # partners before i in its own row took it already
                        for j in range(j0, j1):
                            kj = kind[j]
                            fluid_j = kj == FLUID
                            if not (fluid_i or fluid_j):
                                continue  # wall or body with wall or body: no pair, no distance
                            r0, r1, r2_, rr2 = separation(pos, xi0, xi1, xi2, j, DIM)
                            if rr2 >= support2 or rr2 < 1e-24:
                                continue
                            moves_j = fluid_j or (BODIES and kj == BODY)
                            u0 = vi0 - vel[0, j]
                            u1 = vi1 - vel[1, j]
                            u2 = vi2 - vel[2, j] if DIM == 3 else 0.0
                            m_j, rho_j = mass[j], rho[j]
                            w, f = kernel_wf(KERNEL, rr2, inv_h, alpha_k)
                            inv_r2e = 1.0 / (rr2 + eta2)  # shared by the diffusion and viscosity
                            vdotx = u0 * r0 + u1 * r1 + u2 * r2_  # u_ij.x_ij = u_ji.x_ji
                            fv = f * vdotx
                            if EQ19:  # eq. 19
                                dr += continuity_volume(rho_i, m_j, rho_j, fv)
                                dr_j = continuity_volume(rho_j, m_i, rho_i, fv)
                            else:  # eq. 18
                                dr += continuity_mass(m_j, fv)
                                dr_j = continuity_mass(m_i, fv)
                            if DIFF != 0 and fluid_i and fluid_j:
                                gdx = gx * r0 + gy * r1 + gz * r2_  # g.x_ij; g.x_ji = -gdx
                                d_ji = rho_j - rho_i
                                d_ij = rho_i - rho_j
                                if DIFF == 2:
                                    d_ji -= hydrostatic_drho(rc2_i, gdx)
                                    d_ij -= hydrostatic_drho(rc2[j], -gdx)
                                dr += density_diffusion(delta_h_c0, d_ji, vol[j], f, rr2, inv_r2e)
                                dr_j += density_diffusion(delta_h_c0, d_ij, vol_i, f, rr2, inv_r2e)
                            drho[j] += dr_j
                            if not (moves_i or moves_j):
                                continue
                            # pressure (eq. 23) and artificial viscosity (eq. 30), both sides: the
                            # coefficient per unit mass of the partner, then times m_j or m_i
                            cp = pressure_coefficient(1.0, pr_i, p_rho2[j])
                            mu = 0.0
                            if not LAMINAR:
                                pi_ij, mu = artificial_viscosity(visc, c0, h, vdotx, inv_r2e,
                                                                 0.5 * (rho_i + rho_j))
                                cp -= pi_ij
                            if moves_i:
                                k = cp * m_j * f
                                a0 += k * r0
                                a1 += k * r1
                                a2 += k * r2_
                                if LAMINAR:  # eq. 31
                                    k = laminar_viscosity(visc, m_j, rho_i, rho_j, f, rr2, inv_r2e)
                                    a0 += k * u0
                                    a1 += k * u1
                                    a2 += k * u2
                                elif mu < 0.0:
                                    mu_i = max(mu_i, -mu)
                            if moves_j:
                                k = cp * m_i * f
                                acc[0, j] -= k * r0
                                acc[1, j] -= k * r1
                                if DIM == 3:
                                    acc[2, j] -= k * r2_
                                if LAMINAR:
                                    k = laminar_viscosity(visc, m_i, rho_j, rho_i, f, rr2, inv_r2e)
                                    acc[0, j] -= k * u0
                                    acc[1, j] -= k * u1
                                    if DIM == 3:
                                        acc[2, j] -= k * u2
                                elif mu < 0.0:
                                    mu_max[j] = max(mu_max[j], -mu)
                    acc[0, i] += a0
                    acc[1, i] += a1
                    if DIM == 3:
                        acc[2, i] += a2
                    drho[i] += dr
                    mu_max[i] = max(mu_max[i], mu_i)

    def pair_loop(pos, vel, rho, mass, kind, p_rho2, normals, tau, corr, cell, cell_start,
                  cell_fluid, ncell, list_start, list_index, prm, acc, drho, xsph, mu_max, gradv,
                  shift):
        """The gather loop's signature and outputs (interaction.PairFields, CellList,
        PairRates), its sums in another order."""
        rc2 = np.empty(rho.size if DIFF == 2 else 0)
        vol = np.empty(rho.size if DIFF != 0 else 0)
        prepare(rho, mass, kind, prm, acc, drho, mu_max, rc2, vol)
        threads = numba.get_num_threads()
        counter = np.zeros(LAYER_COLOURS * BAND_COLOURS, np.int64)  # blocks taken, per colour
        for lc in range(LAYER_COLOURS):
            for bc in range(BAND_COLOURS):
                blocks(pos, vel, rho, mass, kind, p_rho2, cell, cell_start, cell_fluid, ncell,
                       prm, acc, drho, mu_max, rc2, vol, lc, bc, threads, counter,
                       schedule.DYNAMIC)

    def interact(fields, cells, prm, out) -> None:
        """Pair sums of every particle: fields, cells, prm (the P_* floats) -> out, in place."""
        pair_loop(*fields, *cells, prm, *out)

    interact.pair_loop = pair_loop
    return interact
