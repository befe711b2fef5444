"""Time loop: conservation, the stability guard and the dt floor, the compile-time scheme."""

import numpy as np
import pytest

from sph_engine.interaction import FLUID, Scheme, make_interaction
from sph_engine.particles import Particles, fluid_block
from sph_engine.solver import SPHOptions, StabilityError, advance, prepare, step

from conftest import small_tank
from services.scene import load_scene
from services.assemble.run import build_run


def free_blob(dim=2, dp=0.05, **opts):
    """A square of fluid in free space (no walls, no gravity), randomly stirred."""
    pts, vol = fluid_block([0.0] * dim, [0.5] * dim, dp)
    n = pts.shape[1]
    rng = np.random.default_rng(1)
    o = SPHOptions(dim=dim, dp=dp, c0=20.0, gravity=(0.0,) * dim, **opts)
    p = Particles(pos=pts.copy(), vel=0.5 * rng.standard_normal((dim, n)),
                  rho=1000.0 * (1 + 0.005 * rng.standard_normal(n)), mass=np.full(n, 1000.0 * vol),
                  kind=np.zeros(n, np.int8), pid=np.arange(n, dtype=np.int32))
    return prepare(p, o, [-5.0] * dim, [5.0] * dim)


@pytest.mark.parametrize("extra", [{}, {"viscosity": "laminar", "nu": 1e-3}])
def test_momentum_and_mass_conserved_without_walls(extra):
    run = free_blob(**extra)
    mom0 = (run.p.mass * run.p.vel).sum(1)
    ke0 = 0.5 * (run.p.mass * (run.p.vel ** 2).sum(0)).sum()
    m0 = run.p.mass.sum()
    advance(run, 1.0, max_steps=100)
    mom = (run.p.mass * run.p.vel).sum(1)
    scale = (run.p.mass * np.abs(run.p.vel).sum(0)).sum()
    assert np.all(np.abs(mom - mom0) < 1e-12 * scale)  # pair forces are antisymmetric
    assert run.p.mass.sum() == m0
    ke = 0.5 * (run.p.mass * (run.p.vel ** 2).sum(0)).sum()
    assert ke < ke0  # viscosity only dissipates this random stirring


def test_hydrostatic_tank_stays_still_short():
    run = build_run(load_scene("hydrostatic-2d", {"sph.dp": 0.05}))
    advance(run, 0.1)
    fluid = run.p.kind == FLUID
    assert np.abs(run.p.vel[:, fluid]).max() < 0.05  # m/s, against sqrt(g H) = 2.2 m/s


def test_nan_is_caught_with_a_diagnostic():
    run = small_tank(2, dp=0.05, dt_fixed=0.05)  # 100x the CFL step
    with pytest.raises(StabilityError) as e:
        advance(run, 5.0, max_steps=200)
    msg = str(e.value)
    assert "step" in msg and "particle" in msg and "Likely cause" in msg


def test_particle_leaving_domain_is_named():
    run = small_tank(2, dp=0.05, dt_fixed=1e-4)
    fluid = np.flatnonzero(run.p.kind == FLUID)
    run.p.vel[1, fluid[0]] = 1e4
    with pytest.raises(StabilityError, match=rf"left the domain, first {run.p.pid[fluid[0]]}"):
        advance(run, 1.0, max_steps=50)


def test_density_out_of_range_is_named():
    run = small_tank(2, dp=0.05)
    fluid = np.flatnonzero(run.p.kind == FLUID)
    run.p.rho[fluid[3]] = 2500.0
    with pytest.raises(StabilityError, match="outside \\[0.5, 2.0\\] rho0"):
        step(run)


def test_dt_floor_stops_instead_of_crawling():
    run = small_tank(2, dp=0.05, dt_min=1.0)
    with pytest.raises(StabilityError, match="fell below the floor"):
        step(run)


def test_schemes_compile_separately_and_disabled_terms_are_absent():
    """A term that is off is not in the machine code: the XSPH-off loop never touches the xsph
    array (zero-sized here), and the laminar loop has no artificial-viscosity mu."""
    base = Scheme(dim=2, kernel=3)
    assert make_interaction(base) is make_interaction(Scheme(dim=2, kernel=3))
    assert make_interaction(base) is not make_interaction(base._replace(xsph=True))
    run = small_tank(2, dp=0.05, viscosity="laminar", nu=1e-2)
    step(run)
    assert run.work.xsph.size == 0 and np.all(run.work.mu_max == 0.0)


def test_three_d_step_runs_and_conserves_mass():
    run = small_tank(3, dp=0.1)
    m0 = run.p.mass.sum()
    advance(run, 1.0, max_steps=20)
    assert run.step == 20 and run.p.mass.sum() == m0
