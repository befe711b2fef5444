"""Measurements on a particle state: free-surface level, fluid mass."""
import numpy as np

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
    footprint: the water under a hull is not the surface a rotor sees). None if no column."""
    fluid = kind == FLUID
    near = fluid & (np.sqrt(((pos[:-1] - np.asarray(xy)[:, None]) ** 2).sum(0)) <= radius)
    if exclude is not None:
        near &= ~np.all((pos[:-1] >= np.asarray(exclude[0])[:, None]) &
                        (pos[:-1] <= np.asarray(exclude[1])[:, None]), axis=0)
    if not near.any():
        return None
    kinds = np.where(near, FLUID, FLUID + 1).astype(kind.dtype)
    return free_surface_level(pos, kinds, dp)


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
