"""mDBC (sph_engine/mdbc.py): ghost geometry, the corrected interpolation, and a tank at rest."""
import numpy as np
import pytest

from sph_engine.interaction import FLUID, WALL
from sph_engine.mdbc import box_depth, solve_in_place, wall_geometry
from sph_engine.particles import make_particles
from sph_engine.solver import SPHOptions, prepare, sort_by_cell


def test_wall_ghosts_mirror_through_the_tank_surface():
    dp = 0.1
    p = make_particles([1.0, 0.8], [([0.0, 0.0], [0.5, 0.5])], dp, 3, 1000.0, 30.0, 7.0, 9.81)
    n, d = wall_geometry(p.pos, p.kind, [1.0, 0.8])
    wall = p.kind == WALL
    ghost = p.pos[:, wall] + 2 * d[wall] * n[:, wall]
    # every ghost lies inside the tank, as far from the surface as its particle is outside it
    assert np.all(ghost[0] > 0) and np.all(ghost[0] < 1.0) and np.all(ghost[1] > 0)
    floor = wall & (p.pos[1] < 0) & (p.pos[0] > 0) & (p.pos[0] < 1.0)
    assert np.allclose(n[:, floor], [[0.0], [1.0]]) and np.allclose(d[floor] % dp, 0.5 * dp)
    corner = wall & (p.pos[0] < 0) & (p.pos[1] < 0)
    r = -p.pos[:, corner]  # towards the tank's corner point (0, 0)
    assert np.allclose(n[:, corner], r / np.linalg.norm(r, axis=0))
    assert np.allclose(d[corner], np.linalg.norm(r, axis=0))
    assert np.all(n[:, ~wall] == 0) and np.all(d[~wall] == 0)


def test_box_depth_along_face_and_diagonal_normals():
    offs = np.array([[0.45, 0.0, 0.45], [0.0, 0.35, 0.35]])
    nrm = np.array([[1.0, 0.0, 2 ** -0.5], [0.0, 1.0, 2 ** -0.5]])
    assert np.allclose(box_depth(offs, nrm, [1.0, 0.8]), [0.05, 0.05, 0.05 * 2 ** 0.5])


def test_small_solver_against_numpy():
    rng = np.random.default_rng(1)
    for m in (3, 4):
        a = rng.standard_normal((m, m)) + 3 * np.eye(m)
        b = rng.standard_normal(m)
        aug = np.hstack([a, b[:, None]])
        det = solve_in_place(aug, m)
        assert np.isclose(det, np.linalg.det(a)) and np.allclose(aug[:, m], np.linalg.solve(a, b))


def _tank(dim, dp, field, **extra):
    size = [1.0] * (dim - 1) + [0.8]
    block = ([0.0] * dim, [1.0] * (dim - 1) + [0.5])
    o = SPHOptions(dim=dim, dp=dp, c0=30.0, gravity=tuple([0.0] * (dim - 1) + [-9.81]),
                   boundary_method="mdbc", **extra)
    p = make_particles(size, [block], dp, 3, o.rho0, o.c0, o.gamma, 9.81)
    fluid = p.kind == FLUID
    p.rho[fluid] = field(p.pos[:, fluid])
    p.mass[fluid] = p.rho[fluid] * dp ** dim  # V = m / rho = dp^dim
    geo = wall_geometry(p.pos, p.kind, size)
    pad = 4 * dp
    run = prepare(p, o, [-pad] * dim, [s + pad for s in size[:-1]] + [2.0], boundary_geometry=geo)
    sort_by_cell(run)
    run.boundary_density(run.p.pos, run.p.rho, run.p.mass, run.p.kind, run.p.pid, run.work.normals,
                         *run.boundary_geometry, run.work.cell_start, run.grid.origin,
                         1.0 / run.grid.cell, run.grid.ncell, run.prm)
    return run, geo


@pytest.mark.parametrize("dim", [2, 3])
def test_english_2022_mdbc_linear_density_is_extrapolated_exactly_to_the_floor(dim):
    """First-order consistency: a linear field is reproduced to round-off at wall particles
    whose ghost sees a full fluid support (floor, away from side walls and the surface)."""
    dp = 0.05 if dim == 2 else 0.1
    grad = np.array([30.0, -20.0, 50.0][:dim])
    field = lambda x: 1010.0 + grad @ x  # noqa: E731
    run, (n, d) = _tank(dim, dp, field)
    p = run.p
    horizontal = np.all((p.pos[:-1] > 0.3) & (p.pos[:-1] < 0.7), axis=0)
    floor = (p.kind == WALL) & horizontal & (p.pos[-1] < 0) & (p.pos[-1] > -2 * dp)
    assert floor.sum() >= 3
    expect = field(p.pos[:, floor])
    assert np.allclose(p.rho[floor], expect, rtol=0, atol=1e-9), (p.rho[floor] - expect)


def test_dry_walls_take_rho0_and_never_pull():
    """A wall particle whose ghost has no fluid gets rho0; a field below rho0 is clamped."""
    run, _ = _tank(2, 0.05, lambda x: 990.0 + 0.0 * x[0])
    p = run.p
    wall = p.kind == WALL
    assert np.all(p.rho[wall] == 1000.0)
    assert (wall & (p.pos[1] > 0.7)).sum() > 0  # dry ones among them


def test_hydrostatic_pressure_rho0_g_h_with_mdbc_walls_within_the_gate():
    """The still-water tank of `ditch validate hydrostatic` with mDBC walls: after 1 s the RMS
    pressure error is within the 2 % gate and the water's mass is kept (dp 0.05). Particle
    masses are constants, so their sum cannot change; what can is the volume the densities
    imply, sum m / rho: the tank is closed and the water still, so mass = int rho dV is kept
    only if that volume is. The ghost-node densities of the walls feed the fluid's density
    through continuity, so a wrong extrapolation shows as a drift. Bound: 1e-4, the relative
    density change of a pressure error of 2 % of rho0 g H (the gate), 0.02 g H / c0^2 with
    c0 = 10 sqrt(2 g H); measured 4e-5."""
    from services.scene import load_scene
    from services.assemble.run import build_run
    from services.validation.fluid import hydrostatic_error
    from sph_engine.solver import advance

    def volume(run):
        f = run.p.kind == FLUID
        return float((run.p.mass[f] / run.p.rho[f]).sum())

    for dp in (0.05,):
        scene = load_scene("hydrostatic-2d", {"sph.dp": dp, "boundary.method": "mdbc"})
        run = build_run(scene)
        v0 = volume(run)
        advance(run, 1.0)
        assert hydrostatic_error(run, 1.0, 1.0) < 0.02
        assert abs(volume(run) / v0 - 1) < 1e-4, (v0, volume(run))
        wall = run.p.kind == WALL
        assert run.p.rho[wall].min() >= 1000.0 and run.p.rho[wall].max() > 1005.0
