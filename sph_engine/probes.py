"""Measurements at points of the fluid: pressure probes and free-surface gauges.

Pressure at a point x (a probe):
    p(x) = sum_j p_j V_j W(x - x_j) / sum_j V_j W(x - x_j),   V_j = m_j / rho_j
over the fluid particles j within the kernel support (Shepard-normalised kernel interpolation,
paper eq. 39 applied to p), with p_j from the Tait EOS (eq. 36). A point with no fluid within
the support reads 0 (gauge pressure of the air). Wall and body particles are not used, so a
probe at a body's skin reads the fluid just outside it.

Free-surface elevation at a horizontal position (a gauge): the highest z on the vertical line
where the kernel sum of volumes sigma(z) = sum_j V_j W reaches 1/2 (the fluid's colour
function: ~1 inside, 0 outside, 1/2 on the surface; a still lattice puts it exactly at the
top layer + dp/2). Found from above in steps of dp/8, then linearly between them. A dry column
(sigma never reaches 1/2: no fluid, or a film thinner than about a particle) reads NaN.

Both sum over candidates found by sorting the fluid by x once per sample and slicing the
support box around each point: exact whatever the sort state of the particle arrays, and
O(N log N + points x neighbours) however far apart the points are.
"""
import math

import numpy as np
from numba import njit, prange

from .eos import pressure_field
from .kernels import kernel_wf, normalisation, support_factor
from .kinds import FLUID


@njit(parallel=True, cache=True)
def _interpolate(points, start, cand, pos, value, vol, kernel, inv_h, alpha, radius2, out):
    """Probe k sums over the candidates cand[start[k]:start[k + 1]] (particle indices)."""
    dim, m = points.shape
    for k in prange(m):
        num = 0.0
        den = 0.0
        for c in range(start[k], start[k + 1]):
            j = cand[c]
            r2 = 0.0
            for a in range(dim):
                d = points[a, k] - pos[a, j]
                r2 += d * d
            if r2 >= radius2:
                continue
            w, _ = kernel_wf(kernel, r2, inv_h, alpha)
            num += value[j] * vol[j] * w
            den += vol[j] * w
        out[k] = num / den if den > 0.0 else 0.0


def _candidates(points, pos, fluid, radius):
    """Per point, the fluid particles within the support box around it, as (start, indices)
    into the fluid subset: each probe pays for its own neighbourhood, however far apart the
    probes are."""
    x = pos[0, fluid]
    order = np.argsort(x, kind="stable")
    xs = x[order]
    lists = []
    for k in range(points.shape[1]):
        lo, hi = np.searchsorted(xs, [points[0, k] - radius, points[0, k] + radius])
        idx = order[lo:hi]
        for a in range(1, points.shape[0]):
            idx = idx[np.abs(pos[a, fluid][idx] - points[a, k]) < radius]
        lists.append(idx)
    start = np.zeros(len(lists) + 1, np.int64)
    start[1:] = np.cumsum([len(i) for i in lists])
    return start, (np.concatenate(lists) if lists else np.zeros(0, np.int64)).astype(np.int64)


def pressure_at(points, pos, rho, mass, kind, opts, b):
    """Shepard-normalised kernel pressure [Pa, gauge] at world points (dim, M)."""
    points = np.ascontiguousarray(np.asarray(points, float).reshape(opts.dim, -1))
    out = np.zeros(points.shape[1])
    if points.shape[1] == 0:
        return out
    radius = support_factor(opts.kernel_id) * opts.h
    fluid = np.flatnonzero(kind == FLUID)
    if fluid.size == 0:
        return out
    start, cand = _candidates(points, pos, fluid, radius)
    p = pressure_field(rho[fluid], opts.rho0, b, opts.gamma)
    _interpolate(points, start, cand, np.ascontiguousarray(pos[:, fluid]), p,
                 mass[fluid] / rho[fluid], opts.kernel_id, 1.0 / opts.h,
                 normalisation(opts.kernel_id, opts.dim, opts.h), radius * radius, out)
    return out


@njit(cache=True)
def _colour(x, z, pos, vol, kernel, inv_h, alpha, radius2):
    dim, n = pos.shape
    s = 0.0
    for j in range(n):
        dz = z - pos[dim - 1, j]
        r2 = dz * dz
        for a in range(dim - 1):
            d = x[a] - pos[a, j]
            r2 += d * d
        if r2 < radius2:
            w, _ = kernel_wf(kernel, r2, inv_h, alpha)
            s += vol[j] * w
    return s


@njit(cache=True)
def _level(x, pos, vol, kernel, inv_h, alpha, radius, step):
    """Highest z where the colour sum reaches 1/2, searched down from above the fluid."""
    dim, n = pos.shape
    if n == 0:
        return math.nan
    top = pos[dim - 1, 0]
    bottom = top
    for j in range(n):
        top = max(top, pos[dim - 1, j])
        bottom = min(bottom, pos[dim - 1, j])
    z = top + radius
    above = _colour(x, z, pos, vol, kernel, inv_h, alpha, radius * radius)
    while z > bottom - radius:
        zn = z - step
        s = _colour(x, zn, pos, vol, kernel, inv_h, alpha, radius * radius)
        if s >= 0.5:
            return zn + step * (s - 0.5) / (s - above)
        z, above = zn, s
    return math.nan


def surface_at(xy, pos, rho, mass, kind, opts):
    """Free-surface elevation [m] at horizontal positions xy (dim - 1, G)."""
    xy = np.asarray(xy, float).reshape(opts.dim - 1, -1)
    radius = support_factor(opts.kernel_id) * opts.h
    inv_h, alpha = 1.0 / opts.h, normalisation(opts.kernel_id, opts.dim, opts.h)
    fluid = np.flatnonzero(kind == FLUID)
    order = fluid[np.argsort(pos[0, fluid], kind="stable")]  # by x: each gauge takes a slice
    xs = pos[0, order]
    out = np.empty(xy.shape[1])
    for g in range(xy.shape[1]):
        lo, hi = np.searchsorted(xs, [xy[0, g] - radius, xy[0, g] + radius])
        sel = order[lo:hi]
        if opts.dim == 3:
            sel = sel[np.abs(pos[1, sel] - xy[1, g]) < radius]
        out[g] = _level(np.ascontiguousarray(xy[:, g]), np.ascontiguousarray(pos[:, sel]),
                        mass[sel] / rho[sel], opts.kernel_id, inv_h, alpha, radius,
                        opts.dp / 8.0)
    return out
