"""The free-surface level a rotor sees (sph_engine/diagnostics.py surface_near): the same level
as free_surface_level over the fluid columns in reach, found without sorting."""
import numpy as np
import pytest

from sph_engine.diagnostics import free_surface_level, surface_near
from sph_engine.kinds import BODY, FLUID, WALL


def reference(pos, kind, dp, xy, radius, exclude=None):
    """surface_near as it was written first: a mask of the fluid in reach, then the sort."""
    near = (kind == FLUID) & (np.sqrt(((pos[:-1] - np.asarray(xy)[:, None]) ** 2).sum(0)) <= radius)
    if exclude is not None:
        near &= ~np.all((pos[:-1] >= np.asarray(exclude[0])[:, None]) &
                        (pos[:-1] <= np.asarray(exclude[1])[:, None]), axis=0)
    if not near.any():
        return None
    return free_surface_level(pos, np.where(near, FLUID, WALL).astype(kind.dtype), dp)


def wavy_water(dim, dp, rng):
    """A jittered lattice of water 1 m deep under a wavy surface, some of it wall and body."""
    axes = [np.arange(0.5 * dp, 2.0, dp)] * (dim - 1) + [np.arange(0.5 * dp, 1.2, dp)]
    pts = np.stack([a.ravel() for a in np.meshgrid(*axes, indexing="ij")])
    surface = 1.0 + 0.1 * np.sin(3.0 * pts[0]) * (np.cos(2.0 * pts[1]) if dim == 3 else 1.0)
    pts = pts[:, pts[-1] < surface] + rng.uniform(-0.2 * dp, 0.2 * dp, (dim, 1))
    pts = pts + rng.normal(0.0, 0.05 * dp, pts.shape)
    kind = rng.choice(np.array([FLUID, FLUID, FLUID, WALL, BODY], np.int8), pts.shape[1])
    return np.ascontiguousarray(pts), kind


@pytest.mark.parametrize("dim,dp", [(2, 0.01), (3, 0.04)])
def test_the_level_is_the_sorted_columns_level(dim, dp):
    rng = np.random.default_rng(3)
    pos, kind = wavy_water(dim, dp, rng)
    h = dim - 1
    cases = [(np.full(h, 1.0), 0.3, None),
             (np.full(h, 0.7), 0.5, (np.full(h, 0.6), np.full(h, 0.9))),
             (np.full(h, 1.9), 0.25, None),          # at the tank's edge
             (np.full(h, 1.0), 50.0, None),          # a probe far wider than the tank
             (np.full(h, 1.0), 0.4, (np.full(h, 0.0), np.full(h, 2.0)))]  # all left out
    for xy, radius, exclude in cases:
        got = surface_near(pos, kind, dp, xy, radius, exclude)
        want = reference(pos, kind, dp, xy, radius, exclude)
        assert got == want, (xy, radius, exclude, got, want)
    assert surface_near(pos, kind, dp, np.full(h, 10.0), 0.5) is None  # no water in reach
    assert surface_near(pos, kind, dp, np.full(h, 1.0), float("nan")) is None
    spoilt = pos.copy()
    spoilt[:, np.flatnonzero(kind == FLUID)[0]] = np.nan  # one lost particle, far or near
    assert surface_near(spoilt, kind, dp, np.full(h, 1.0), 0.3) == \
        reference(spoilt, kind, dp, np.full(h, 1.0), 0.3)
    # a level that moves with the water: raise the fluid in reach and it follows exactly
    lifted = pos.copy()
    lifted[-1] += 0.125
    assert surface_near(lifted, kind, dp, np.full(h, 1.0), 0.3) == \
        reference(lifted, kind, dp, np.full(h, 1.0), 0.3)
