"""Particle shifting (Lind et al. 2012; the coefficient of Skillen et al. 2013, as DualSPHysics),
against the particle disorder behind the pressure noise the paper discusses (section 2.4):
after each step every fluid particle moves down the gradient of the particle concentration,

    dr_i = -D grad C_i,   D = A h |v_i| dt,   grad C_i = sum_j V_j grad_i W_ij   (Fick's law)

(V_j = m_j / rho_j; walls and bodies count, so fluid is not drawn into them). Velocity and
density are not re-interpolated to the shifted position: with D proportional to |v| dt the shift
is a fraction of the step's own motion, and DualSPHysics does the same.

Free-surface treatment (Lind et al. 2012, section 3.3): at a free surface the concentration falls
because the fluid ends, not because particles bunch; the plain shift pushes surface particles
out of the fluid. Surface particles, those whose divergence of position
div r_i = sum_j V_j (x_j - x_i) . grad_i W_ij falls below a threshold (dim inside a full
support; 1.5 in 2D and 2.75 in 3D by default, as DualSPHysics), shift only along the surface:
dr_i = -D (I - n n^T) grad C_i, with n the surface normal from the corrected gradient of the
unit field, n ~ M_i^-1 grad C_i (M_i of corrections.py; it differs from grad C_i where the
particles are disordered, which is what leaves a tangential part). A surface particle whose M_i
is singular (a droplet) does not shift. The particles within a support of a surface particle
(its vicinity, Sun et al. 2017) also shift only along the surface, normal to that of the nearest
surface particle: the layers below the surface, whose supports the surface cuts too, would
otherwise be pushed up into it and the fluid's volume grow (measured: +0.75 % on cube-drop-2d,
the body riding 3.6 cm lower). Their own M^-1 grad C would not do: it is nearly parallel to
grad C there and leaves ~5 % of the shift. `fixed-surface` leaves the surface particles in
place (as DualSPHysics) and treats the vicinity the same way.
Bodies with the repulsive boundary (one layer, no SPH volume) are not supported: parse refuses.

The pair loop sums, per fluid particle, grad C (dim), div r (1) and M (3 or 6) into one array
(`rows(dim)`); a scene without shifting has none of it in its loop.
"""
from numba import njit, prange

from .corrections import sym_inverse
from .kinds import FLUID
from .neighbours import distance2, row_span

LIND, FICKIAN, FIXED_SURFACE = 1, 2, 3  # options.SHIFTING
SURFACE_DIV = {2: 1.5, 3: 2.75}  # default div r below which a particle is at a free surface


def rows(dim: int) -> int:
    """Sums per particle: grad C (dim), div r, M (symmetric: 3 or 6)."""
    return dim + 1 + (3 if dim == 2 else 6)


@njit(inline="always", cache=True)
def surface_normal(sums, i, dim):
    """(n0, n1, n2, ok): the unit vector along M_i^-1 grad C_i (the corrected gradient of the
    unit field: into the fluid, normal to a free surface); ok False where M_i is near singular
    or the gradient vanishes (a droplet, or no surface)."""
    k = dim + 1
    g0, g1 = sums[0, i], sums[1, i]
    g2 = sums[2, i] if dim == 3 else 0.0
    if dim == 2:
        ok, i00, i01, i02, i11, i12, i22 = sym_inverse(
            sums[k, i], sums[k + 1, i], 0.0, sums[k + 2, i], 0.0, 0.0, 2)
    else:
        ok, i00, i01, i02, i11, i12, i22 = sym_inverse(
            sums[k, i], sums[k + 1, i], sums[k + 2, i], sums[k + 3, i], sums[k + 4, i],
            sums[k + 5, i], 3)
    n0 = i00 * g0 + i01 * g1 + i02 * g2
    n1 = i01 * g0 + i11 * g1 + i12 * g2
    n2 = i02 * g0 + i12 * g1 + i22 * g2
    nn = (n0 * n0 + n1 * n1 + n2 * n2) ** 0.5
    if not ok or nn == 0.0:
        return 0.0, 0.0, 0.0, False
    return n0 / nn, n1 / nn, n2 / nn, True


@njit(parallel=True, cache=True)
def mark_surface(sums, pos, kind, cell, cell_start, ncell, reach, support2, surface_div, surface,
                 normal):
    """surface[i] = 1 for a fluid particle whose div r is below surface_div, with normal[:, i]
    its surface normal (surface_normal; zeros for a droplet); 2 for a fluid particle within the
    support of one (its vicinity), with normal[:, i] that of the nearest surface particle
    (the first in cell order at equal distance: the same on any thread); else 0 and zeros."""
    dim, n = pos.shape
    nx, ny = ncell[0], ncell[1]
    nrows = (2 * reach + 1) ** (dim - 1)
    for i in prange(n):
        for d in range(dim):
            normal[d, i] = 0.0
        surface[i] = 1 if kind[i] == FLUID and sums[dim, i] < surface_div else 0
        if surface[i] == 1:
            n0, n1, n2, ok = surface_normal(sums, i, dim)
            if ok:
                normal[0, i], normal[1, i] = n0, n1
                if dim == 3:
                    normal[2, i] = n2
    for i in prange(n):  # each other fluid particle looks for the nearest surface particle
        if kind[i] != FLUID or surface[i] == 1:
            continue
        best, nearest = support2, -1
        c = cell[i]
        cx, cy, cz = c % nx, (c // nx) % ny, c // (nx * ny)
        for r in range(nrows):
            j0, j1 = row_span(cell_start, cx, cy, cz, r, ncell, reach, dim)
            for j in range(j0, j1):
                if surface[j] != 1:
                    continue
                rr2 = distance2(pos, i, j)
                if rr2 < best:
                    best, nearest = rr2, j
        if nearest >= 0:
            surface[i] = 2
            for d in range(dim):
                normal[d, i] = normal[d, nearest]


@njit(parallel=True, cache=True)
def shift_vectors(sums, vel, kind, a_h_dt, mode, surface, normal, out):
    """The shift dr (dim, N) of every particle into `out` (0 for walls and bodies), with
    a_h_dt = A h dt, for the particles `surface` (mark_surface) flags at (1) and near (2) a free
    surface per mode: LIND along the surface (normal to `normal`) at and near it; FIXED_SURFACE
    none at it, along it near it; FICKIAN the plain shift everywhere. A flagged particle with
    no normal (a droplet or its neighbours) does not shift."""
    dim, n = out.shape
    for i in prange(n):
        for d in range(dim):
            out[d, i] = 0.0
        if kind[i] != FLUID:
            continue
        speed2 = 0.0
        for d in range(dim):
            speed2 += vel[d, i] * vel[d, i]
        dcoef = a_h_dt * speed2 ** 0.5
        g0, g1 = sums[0, i], sums[1, i]
        g2 = sums[2, i] if dim == 3 else 0.0
        if mode != FICKIAN and surface[i] != 0:
            if surface[i] == 1 and mode == FIXED_SURFACE:
                continue
            n0, n1 = normal[0, i], normal[1, i]
            n2 = normal[2, i] if dim == 3 else 0.0
            gn = g0 * n0 + g1 * n1 + g2 * n2
            if n0 == 0.0 and n1 == 0.0 and n2 == 0.0:
                continue  # no surface to slide along
            g0, g1, g2 = g0 - gn * n0, g1 - gn * n1, g2 - gn * n2
        out[0, i] = -dcoef * g0
        out[1, i] = -dcoef * g1
        if dim == 3:
            out[2, i] = -dcoef * g2
