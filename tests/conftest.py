import numpy as np
import pytest

from sph_engine.particles import make_particles
from sph_engine.solver import SPHOptions, prepare


def small_tank(dim=2, dp=0.05, jitter=0.0, seed=0, **opts):
    """A partly filled tank with optionally jittered, moving fluid: a generic test state."""
    size = [1.0] * (dim - 1) + [0.8]
    block = ([0.0] * dim, [0.5] * (dim - 1) + [0.5])
    g = 9.81
    c0 = 10 * np.sqrt(2 * g * 0.5)
    o = SPHOptions(dim=dim, dp=dp, c0=c0, gravity=tuple([0.0] * (dim - 1) + [-g]), **opts)
    p = make_particles(size, [block], dp, 3, o.rho0, c0, o.gamma, g)
    rng = np.random.default_rng(seed)
    fluid = p.kind == 0
    p.pos[:, fluid] += jitter * dp * rng.uniform(-1, 1, (dim, int(fluid.sum())))
    p.vel[:, fluid] = 0.3 * rng.standard_normal((dim, int(fluid.sum())))
    p.rho[fluid] *= 1 + 0.01 * rng.standard_normal(int(fluid.sum()))
    pad = 4 * dp
    return prepare(p, o, [-pad] * dim, [s + pad for s in size[:-1]] + [2.0])


@pytest.fixture
def tank():
    return small_tank
