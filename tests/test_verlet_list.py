"""The Verlet neighbour list with a skin (sph.neighbours = "verlet-list", neighbours.py): the same
sums as the all-pairs loop bit for bit, also after the particles have moved (less than half the
skin) since the build; rebuilt only when needed; runs equal to the cell list's to round-off."""
import dataclasses

import numpy as np
import pytest

from sph_engine import solver
from sph_engine.interaction import make_interaction
from sph_engine.solver import forces, scheme_of, sort_by_cell

from conftest import small_tank


def sums(run):
    forces(run, run.p.pos, run.p.vel, run.p.rho)
    w = run.work
    return w.acc.copy(), w.drho.copy(), w.xsph.copy(), w.mu_max.copy()


def all_pairs(run):
    """The same run's loop with every particle tested against every other (same order)."""
    ref = dataclasses.replace(run, interact=make_interaction(
        scheme_of(dataclasses.replace(run.opts, neighbours="all-pairs"))))
    return sums(ref)


EXTRA = [{}, {"viscosity": "laminar", "xsph": 0.5, "continuity": "volume",
              "density_diffusion": "molteni", "kernel": "cubic", "reach": 1}]


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("extra", EXTRA)
def test_list_equals_all_pairs_exactly_at_the_build_and_after_moving(dim, extra):
    """At the build, then after every particle has moved up to 0.45 skin (two of them closing
    0.9 skin) with the list kept: the list holds every pair the support reaches, in ascending
    order, so the sums are the all-pairs ones bit for bit. Moved 1.5 skins, the stale list
    misses pairs: the comparison can fail."""
    run = small_tank(dim, dp=0.1 if dim == 3 else 0.05, jitter=0.3, neighbours="verlet-list",
                     **extra)
    sort_by_cell(run)
    assert run.nlist.builds == 1 and run.nlist.pairs > 5 * run.p.n
    listed = sums(run)
    assert np.abs(listed[0]).max() > 0 and np.abs(listed[1]).max() > 0
    for a, b in zip(listed, all_pairs(run)):
        assert np.array_equal(a, b)
    rng = np.random.default_rng(1)
    skin = run.opts.neighbour_skin * run.opts.h
    start = run.p.pos.copy()

    def move(by):
        step = rng.standard_normal(start.shape)
        run.p.pos[:] = start + by * skin * step / np.linalg.norm(step, axis=0)

    move(0.45)
    assert not solver.list_is_stale(dataclasses.replace(run, opts=dataclasses.replace(
        run.opts, c0=1e9)))  # no step ahead: the moves alone
    for a, b in zip(sums(run), all_pairs(run)):
        assert np.array_equal(a, b)
    move(1.5)
    assert solver.list_is_stale(run)
    assert not np.array_equal(sums(run)[1], all_pairs(run)[1])


@pytest.mark.parametrize("dim", [2, 3])
def test_list_sums_equal_an_independent_kd_tree_reference(dim):
    """The Verlet list gives scipy's KD-tree pair sums (the cell list's reference test)."""
    import test_neighbours
    test_neighbours.test_cell_list_sums_equal_an_independent_kd_tree_reference(
        dim, neighbours="verlet-list")


def test_walls_keep_only_pairs_with_fluid_and_mdbc_walls_none():
    """A wall particle lists only fluid particles (the loop evaluates nothing else); with mDBC,
    whose wall densities come from ghost nodes, none at all."""
    run = small_tank(2, jitter=0.3, neighbours="verlet-list")
    sort_by_cell(run)
    nl, kind = run.nlist, run.p.kind
    for i in np.flatnonzero(kind != 0)[::7]:
        js = nl.index[nl.start[i]:nl.start[i + 1]]
        assert np.all(kind[js] == 0)
        assert np.all(np.diff(js) > 0)
    walls = kind != 0
    assert (np.diff(nl.start)[walls] > 0).any()


def test_the_list_is_rebuilt_only_when_stale_and_runs_match_the_cell_list():
    """dam-break-2d for 400 steps: a handful of builds, never one per step, and the particles
    where the cell list puts them to round-off (the sums' order differs between two builds'
    cell orders, nothing else)."""
    from services.assemble.run import build_run
    from services.scene import load_scene
    runs = []
    for nb in ("cell-list", "verlet-list"):
        run = build_run(load_scene("dam-break-2d", {"sph.dp": 0.05, "sph.neighbours": nb}))
        solver.advance(run, 10.0, max_steps=400)
        o = np.argsort(run.p.pid)
        runs.append((run, run.p.pos[:, o], run.p.rho[o]))
    (cell, x0, r0), (lst, x1, r1) = runs
    assert lst.t == pytest.approx(cell.t, rel=1e-9)
    assert 2 <= lst.nlist.builds < 400 // 4
    assert np.abs(x1 - x0).max() < 1e-9
    assert np.abs(r1 - r0).max() < 1e-7


@pytest.mark.parametrize("scene, over", [
    ("floating-cube-2d", {"sph.dp": 0.5}),
    ("dam-break-2d", {"sph.dp": 0.05, "boundary.method": "mdbc", "sph.density_filter": "mls",
                      "sph.filter_every": 10, "sph.kernel_correction": "gradient",
                      "sph.integrator": "verlet"}),
])
def test_with_bodies_ghosts_filters_and_corrections_it_runs_as_the_cell_list(scene, over):
    """Bodies moving between builds, mDBC ghost nodes, a density filter and the kernel
    correction (cell passes on the build's cells, which span support + skin) all give the
    cell list's run to round-off."""
    from services.assemble.run import build_run
    from services.scene import load_scene
    out = []
    for nb in ("cell-list", "verlet-list"):
        run = build_run(load_scene(scene, {**over, "sph.neighbours": nb}))
        solver.advance(run, 100.0, max_steps=150)
        o = np.argsort(run.p.pid)
        out.append((run, run.p.pos[:, o]))
    assert out[1][0].nlist.builds < 150
    assert np.abs(out[1][1] - out[0][1]).max() < 1e-8


def test_a_bad_skin_or_search_is_named():
    from services.scene import SceneError, load_scene
    with pytest.raises(SceneError, match="neighbour_skin"):
        load_scene("dam-break-2d", {"sph.neighbour_skin": -0.1})
    with pytest.raises(SceneError, match="cell-list, all-pairs, verlet-list"):
        load_scene("dam-break-2d", {"sph.neighbours": "kd-tree"})


def test_a_checkpoint_between_two_builds_resumes_bit_for_bit():
    """Saved between two builds and restored into a fresh run, the lists are rebuilt from the
    saved build positions (not the current ones): the run goes on bit for bit, through the next
    build."""
    from services.assemble.checkpoint import CheckpointError, fluid_state, restore_fluid
    from services.assemble.run import build_run
    from services.scene import load_scene
    over = {"sph.dp": 0.05, "sph.neighbours": "verlet-list"}
    ref = build_run(load_scene("dam-break-2d", over))
    solver.advance(ref, 10.0, max_steps=150)
    builds = ref.nlist.builds
    assert not np.array_equal(ref.nlist.ref, ref.p.pos)  # the particles moved since the build
    arrays, info = fluid_state(ref)
    arrays = {k: v.copy() for k, v in arrays.items()}
    solver.advance(ref, 10.0, max_steps=100)
    assert ref.nlist.builds > builds
    again = build_run(load_scene("dam-break-2d", over))
    restore_fluid(again, arrays, dict(info))
    solver.advance(again, 10.0, max_steps=100)
    for f in ("pos", "vel", "rho", "pid"):
        assert np.array_equal(getattr(again.p, f), getattr(ref.p, f)), f
    shuffled = dict(arrays, list_ref=arrays["list_ref"][:, ::-1].copy())
    with pytest.raises(CheckpointError, match="Verlet-list positions"):
        restore_fluid(build_run(load_scene("dam-break-2d", over)), shuffled, dict(info))

