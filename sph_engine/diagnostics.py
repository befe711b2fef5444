"""Measurements on a particle state: free-surface level, fluid mass."""
import numpy as np
from numba import njit

from .kinds import FLUID


def free_surface_level(pos, kind, dp, exclude_lo=None, exclude_hi=None) -> float:
    """Still-water level [m]: the median over dp-wide fluid columns of the highest particle,
    plus dp/2 (a particle stands for a cell of side dp). Columns whose horizontal position is
    inside [exclude_lo, exclude_hi] (e.g. around a body) are left out."""
    fluid = kind == FLUID
    horiz, z = pos[:-1, fluid], pos[-1, fluid]
    keep = np.ones(z.size, bool)
    if exclude_lo is not None:
        keep = ~np.all((horiz >= np.asarray(exclude_lo)[:, None]) &
                       (horiz <= np.asarray(exclude_hi)[:, None]), axis=0)
    cols = np.floor(horiz[:, keep] / dp).astype(np.int64)
    if cols.size == 0:
        raise ValueError("no fluid columns outside the excluded region")
    key = cols[0] if cols.shape[0] == 1 else cols[0] * 1_000_003 + cols[1]
    order = np.lexsort((z[keep], key))
    key_sorted = key[order]
    last = np.r_[key_sorted[1:] != key_sorted[:-1], True]
    return float(np.median(z[keep][order][last]) + 0.5 * dp)


def surface_near(pos, kind, dp, xy, radius, exclude=None):
    """Free-surface level [m] around the horizontal position xy: the free_surface_level of the
    fluid columns within `radius`, leaving out the box `exclude` = (lo, hi) (the body's own
    footprint: the water under a hull is not the surface a rotor sees). None if no column.
    Asked every step for a rotor: the highest particle of each column is found in one pass
    over a dense grid of the probe's columns (the sort free_surface_level does took 8 % of a
    step on heli-drop-calm), with the same columns, tops and median, so the same level."""
    h = pos.shape[0] - 1
    xy = np.ascontiguousarray(xy, np.float64).reshape(h)
    if not radius >= 0.0:  # NaN or negative: no particle is within it
        return None
    # the probe's columns, a column wider on each side than any point within radius can reach,
    # and no wider than the particles' own span (a probe far larger than the tank; fmin/fmax
    # pass over a NaN particle, which no distance test keeps either)
    span_lo, span_hi = np.fmin.reduce(pos[:-1], axis=1), np.fmax.reduce(pos[:-1], axis=1)
    lo = np.floor(np.maximum(xy - radius, span_lo) / dp).astype(np.int64) - 1
    ncol = np.maximum(np.floor(np.minimum(xy + radius, span_hi) / dp).astype(np.int64) - lo + 2, 1)
    ex_lo, ex_hi = ((np.zeros(h), np.zeros(h)) if exclude is None else
                    (np.ascontiguousarray(v, np.float64).reshape(h) for v in exclude))
    tops = np.full(int(np.prod(ncol)), -np.inf)
    if _column_tops(pos, kind, FLUID, xy, float(radius), ex_lo, ex_hi, exclude is not None,
                    float(dp), lo, ncol, tops) == 0:
        return None
    return float(np.median(tops[tops > -np.inf]) + 0.5 * dp)


@njit(cache=True)
def _column_tops(pos, kind, fluid_kind, xy, radius, ex_lo, ex_hi, exclude, dp, col_lo, ncol,
                 tops):
    """tops[c] = the highest fluid particle of dp-wide column c (columns col_lo + [0, ncol),
    row-major) among those within radius of xy horizontally and outside the box [ex_lo, ex_hi]
    if `exclude`; returns how many particles counted. The tests are free_surface_level's and
    surface_near's, written the same way (distance as sqrt of the summed squares, column
    floor(x / dp)), so the same particles fall in the same columns."""
    dim, n = pos.shape
    h = dim - 1
    counted = 0
    for i in range(n):
        if kind[i] != fluid_kind:
            continue
        r2 = 0.0
        for d in range(h):
            r2 += (pos[d, i] - xy[d]) ** 2
        if not np.sqrt(r2) <= radius:
            continue
        if exclude:
            out = False
            for d in range(h):
                if not (ex_lo[d] <= pos[d, i] <= ex_hi[d]):
                    out = True
            if not out:
                continue
        c = 0
        inside = True
        for d in range(h):
            k = np.int64(np.floor(pos[d, i] / dp)) - col_lo[d]
            inside = inside and 0 <= k < ncol[d]  # always, by the grid's margin: a guard
            c = c * ncol[d] + k
        if not inside:
            continue
        if pos[dim - 1, i] > tops[c]:
            tops[c] = pos[dim - 1, i]
        counted += 1
    return counted


def monitors(run, tank_size, inside_body=None) -> dict:
    """Conservation and leakage monitors of a run: fluid mass [kg], fluid kinetic and potential
    energy [J] (potential relative to z = 0; the elastic energy of the weakly-compressible fluid
    is not included), fluid particles leaked out of the tank interior by more than dp/2
    (through a wall or the floor), and fluid particles inside a body (inside_body: callable
    pos -> bool mask)."""
    p, o = run.p, run.opts
    fluid = p.kind == FLUID
    m, x, v = p.mass[fluid], p.pos[:, fluid], p.vel[:, fluid]
    g = np.asarray(o.gravity, float)
    size = np.asarray(tank_size, float)
    tol = 0.5 * o.dp  # the stability guard's tolerance: a particle is dp/2 wide
    out_side = np.any((x[:-1] < -tol) | (x[:-1] > size[:-1, None] + tol), axis=0) | (x[-1] < -tol)
    return {
        "fluid_mass": float(m.sum()),
        "kinetic": float(0.5 * (m * (v * v).sum(0)).sum()),
        "potential": float(-(m * (g[:, None] * x).sum(0)).sum()),
        "leaked": int(out_side.sum()),
        "inside_body": int(inside_body(x).sum()) if inside_body is not None else 0,
    }
