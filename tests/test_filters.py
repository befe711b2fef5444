"""Density filters (sph_engine/filters.py, paper eqs. 43-46): Shepard reproduces a constant
density exactly and MLS a linear one, in a disordered particle set, in 2D and 3D, also at a
free surface; a filter runs every filter_every steps and a run without one never calls it; bad
keys are named."""
import numpy as np
import pytest

from services.scene import SceneError, load_scene
from sph_engine.kinds import FLUID
from sph_engine.options import SPHOptions
from sph_engine.particles import Particles
from sph_engine.solver import filter_density, prepare, sort_by_cell

DP = 0.05


def disordered_block(dim, n=8, seed=1):
    """A block of n^dim particles on a lattice jittered by up to 0.3 dp (no walls)."""
    rng = np.random.default_rng(seed)
    axes = [np.arange(n) * DP + DP / 2] * dim
    pos = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")])
    pos = pos + rng.uniform(-0.3, 0.3, pos.shape) * DP
    m = pos.shape[1]
    return pos, Particles(pos=pos, vel=np.zeros_like(pos), rho=np.full(m, 1000.0),
                          mass=np.full(m, 1000.0 * DP ** dim), kind=np.full(m, FLUID, np.int8),
                          pid=np.arange(m, dtype=np.int32))


def run_of(dim, method, rho_of):
    pos, p = disordered_block(dim)
    p = p._replace(rho=rho_of(pos))
    o = SPHOptions(dim=dim, dp=DP, c0=20.0, gravity=(0.0,) * dim, density_filter=method)
    run = prepare(p, o, [-3 * DP] * dim, [11 * DP] * dim)
    sort_by_cell(run)
    return run


@pytest.mark.parametrize("dim", [2, 3])
def test_shepard_keeps_a_constant_density_exactly(dim):
    run = run_of(dim, "shepard", lambda pos: np.full(pos.shape[1], 1012.5))
    filter_density(run)
    assert np.allclose(run.p.rho, 1012.5, rtol=1e-13, atol=0)


@pytest.mark.parametrize("dim", [2, 3])
def test_mls_keeps_a_linear_density_exactly_even_at_the_edges(dim):
    grad = np.array([40.0, -25.0, 60.0][:dim])

    def linear(pos):
        return 1000.0 + grad @ pos

    run = run_of(dim, "mls", linear)
    filter_density(run)
    assert np.allclose(run.p.rho, linear(run.p.pos), rtol=1e-11, atol=0)
    # Shepard does not: it smooths a gradient at a boundary of the particle set
    run = run_of(dim, "shepard", linear)
    filter_density(run)
    assert np.abs(run.p.rho - linear(run.p.pos)).max() > 0.1


def reference(pos, rho, mass, h, dim, method):
    """Eqs. 43-46 written out over all pairs with numpy (Wendland kernel)."""
    from sph_engine.kernels import normalisation
    from sph_engine.options import WENDLAND
    alpha = normalisation(WENDLAND, dim, h)
    d = pos[:, :, None] - pos[:, None, :]            # x_i - x_j
    q = np.sqrt((d ** 2).sum(0)) / h
    w = np.where(q < 2, alpha * (1 - q / 2) ** 4 * (2 * q + 1), 0.0)
    v = mass / rho
    if method == "shepard":
        return (w * mass).sum(1) / (w * v).sum(1)
    out = np.empty_like(rho)
    for i in range(rho.size):
        e = np.vstack([np.ones(rho.size), d[:, i, :] / h])  # (1, x_ij / h)
        a = (e[:, None, :] * e[None, :, :] * (w[i] * v)).sum(-1)
        beta = np.linalg.solve(a, np.eye(dim + 1)[0])
        out[i] = (mass * w[i] * (beta @ e)).sum()
    return out


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("method", ["shepard", "mls"])
def test_filters_are_eqs_43_to_46_and_smooth_noise(dim, method):
    rng = np.random.default_rng(3)
    run = run_of(dim, method, lambda pos: 1000.0 + rng.normal(0.0, 2.0, pos.shape[1]))
    p = run.p
    want = reference(p.pos, p.rho, p.mass, run.opts.h, dim, method)
    before = p.rho.copy()
    filter_density(run)
    assert np.allclose(run.p.rho, want, rtol=1e-12, atol=0)
    assert np.std(run.p.rho) < np.std(before) and abs(np.mean(run.p.rho) - np.mean(before)) < 0.5


def test_a_filter_runs_every_n_steps_and_no_filter_costs_nothing(monkeypatch):
    from services.assemble.run import build_run
    from sph_engine import solver
    calls = []
    real = solver.filter_density
    monkeypatch.setattr(solver, "filter_density", lambda run: (calls.append(run.step), real(run)))
    run = build_run(load_scene("dam-break-2d", {"sph.dp": 0.05, "sph.density_filter": "shepard",
                                                "sph.filter_every": 4}))
    for _ in range(13):
        solver.step(run)
    assert calls == [4, 8, 12]
    calls.clear()
    run = build_run(load_scene("dam-break-2d", {"sph.dp": 0.05}))
    assert run.density_filter is None
    for _ in range(5):
        solver.step(run)
    assert calls == []


@pytest.mark.parametrize("key, value, match", [
    ("sph.density_filter", "gaussian", "is not one of none, shepard, mls"),
    ("sph.filter_every", 0, "expected a whole number >= 1"),
    ("sph.filter_every", 2.5, "expected a whole number >= 1"),
    ("sph.filter_every", True, "expected a whole number >= 1"),
])
def test_bad_filter_keys_are_named(key, value, match):
    with pytest.raises(SceneError, match=f"{key}: .*{match}"):
        load_scene("dam-break-2d", {key: value})


def test_the_pressure_noise_measure_ignores_smooth_fields_and_sees_noise():
    from services.validation.filters import pressure_noise
    pos, _ = disordered_block(2, n=20)
    smooth = 1000.0 + 9810.0 * (1.0 - pos[1]) - 300.0 * pos[0]  # hydrostatic plus a tilt
    assert pressure_noise(pos, smooth, 2.6 * DP) < 1e-8
    noise = np.random.default_rng(5).normal(0.0, 10.0, pos.shape[1])
    assert 9.0 < pressure_noise(pos, smooth + noise, 2.6 * DP) < 13.0
