"""The pair-once loop gives the gather loop's sums (in another order), on any thread count the
same bits, and is chosen only where every term has its form."""
import dataclasses

import numba
import numpy as np
import pytest

from sph_engine import solver
from sph_engine.pairs import make_pairs
from sph_engine.solver import scheme_of

from conftest import small_tank
from test_neighbours import rates

VARIANTS = [{}, {"viscosity": "laminar", "continuity": "volume", "density_diffusion": "molteni",
                 "kernel": "cubic", "reach": 1}, {"density_diffusion": "none", "reach": 3}]


def _both(run):
    out = []
    for loop in ("gather", "pair-once"):
        run.interact = make_pairs(scheme_of(dataclasses.replace(run.opts, pair_loop=loop)))
        out.append(rates(run))
    return out


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("extra", VARIANTS)
def test_pair_once_equals_the_gather_loop(dim, extra):
    run = small_tank(dim, dp=0.1 if dim == 3 else 0.05, jitter=0.3, **extra)
    assert run.opts.pair_once  # "auto" takes it for these options
    gather, once = _both(run)
    for a, b in zip(gather, once):
        if a.size:
            assert np.abs(b - a).max() <= 1e-13 * max(np.abs(a).max(), 1.0)
    acc, drho, _, mu = gather
    assert np.abs(acc).max() > 0 and np.abs(drho).max() > 0
    if extra.get("viscosity") != "laminar":
        assert mu.max() > 0  # the viscous time-step sums are there, from both sides


def test_pair_once_keeps_momentum_between_fluid_particles():
    """Fluid only (walls carried away): sum_i m_i a_i = 0 to round-off, each pair's two shares
    being equal and opposite."""
    run = small_tank(3, dp=0.1, jitter=0.3)
    fluid = run.p.kind == 0
    run.p.pos[:, ~fluid] += 50.0  # walls far from the fluid (clamped into the last cells)
    _, once = _both(run)
    acc = once[0][:, run.p.kind == 0]
    m = run.p.mass[run.p.kind == 0]
    assert np.abs(acc @ m).max() < 1e-11 * np.abs(acc).max() * m.sum()


def test_pair_once_gives_the_same_bits_on_one_thread_and_on_all():
    run = small_tank(3, dp=0.1, jitter=0.3)
    run.interact = make_pairs(scheme_of(run.opts))
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = rates(run)
    finally:
        numba.set_num_threads(threads)
    every = rates(run)
    for a, b in zip(one, every):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("loop", ["pair-once", "gather"])
@pytest.mark.parametrize("dim, dp", [(2, 0.01), (3, 0.04)])
def test_either_loop_gives_the_same_bits_with_work_taken_or_dealt(monkeypatch, loop, dim, dp):
    """Work taken from the shared counter (the default) or dealt out statically: every
    particle gets its shares in the same order, so the same bits (in 2D ~260 pair-once blocks
    per colour: a grab holds several). The sums are spoilt before each evaluation, so a
    particle left out would show."""
    from sph_engine import schedule
    run = small_tank(dim, dp=dp, jitter=0.3, pair_loop=loop)
    assert run.opts.pair_once == (loop == "pair-once")
    out = []
    for dynamic in (True, False, True):
        monkeypatch.setattr(schedule, "DYNAMIC", dynamic)
        for a in (run.work.acc, run.work.drho, run.work.mu_max):
            a[...] = np.nan
        out.append(rates(run))
        assert not any(np.isnan(a).any() for a in out[-1])
    for other in out[1:]:
        for a, b in zip(out[0], other):
            assert np.array_equal(a, b)


@pytest.mark.parametrize("scene, over", [
    ("floating-cube-2d", {"sph.dp": 0.5}),
    ("dam-break-2d", {"sph.dp": 0.05, "sph.integrator": "verlet"}),
])
def test_runs_with_either_loop_agree(scene, over):
    """A floating body (DBC body particles take their share too) and the dam break: the two
    loops' runs agree to round-off."""
    from services.assemble.run import build_run
    from services.scene import load_scene
    out = []
    for loop in ("gather", "pair-once"):
        run = build_run(load_scene(scene, {**over, "sph.pair_loop": loop}))
        solver.advance(run, 100.0, max_steps=150)
        o = np.argsort(run.p.pid)
        out.append(run.p.pos[:, o])
    assert np.abs(out[1] - out[0]).max() < 1e-8


def test_auto_falls_back_and_an_impossible_choice_is_named():
    from services.scene import SceneError, load_scene
    assert load_scene("dam-break-2d").sph.pair_once
    for key, value in (("sph.neighbours", "verlet-list"), ("boundary.method", "mdbc"),
                       ("sph.kernel_correction", "shepard"), ("sph.viscosity", "laminar-sps"),
                       ("sph.xsph", 0.5), ("sph.shifting", "lind")):
        o = load_scene("dam-break-2d", {key: value}).sph
        assert not o.pair_once and key in o.gather_only
        with pytest.raises(SceneError, match=f"sph.pair_loop.*{key}"):
            load_scene("dam-break-2d", {key: value, "sph.pair_loop": "pair-once"})
    with pytest.raises(SceneError, match="sph.pair_loop"):
        load_scene("dam-break-2d", {"sph.pair_loop": "once"})
    assert not load_scene("dam-break-2d", {"sph.pair_loop": "gather"}).sph.pair_once
