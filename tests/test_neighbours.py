"""The cell-linked list gives exactly the all-pairs sums (same pairs, same order)."""
import dataclasses

import numpy as np
import pytest

from sph_engine.neighbours import counting_sort
from sph_engine.solver import forces, scheme_of, sort_by_cell
from sph_engine.interaction import WALL, fluid_near, make_interaction

from conftest import small_tank


def rates(run):
    sort_by_cell(run)
    forces(run, run.p.pos, run.p.vel, run.p.rho)
    w = run.work
    return w.acc.copy(), w.drho.copy(), w.xsph.copy(), w.mu_max.copy()


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("extra", [{}, {"viscosity": "laminar", "xsph": 0.5,
                                        "continuity": "volume", "density_diffusion": "molteni",
                                        "kernel": "cubic", "reach": 1}])
def test_cell_list_equals_all_pairs_exactly(dim, extra):
    """Cells of side support (reach 1) or support / 2 (the default): the same sums bit for bit."""
    run = small_tank(dim, dp=0.1 if dim == 3 else 0.05, jitter=0.3, **extra)
    cell = rates(run)
    ref_opts = dataclasses.replace(run.opts, neighbours="all-pairs")
    run.interact = make_interaction(scheme_of(ref_opts))
    ref = rates(run)  # already sorted: same order
    assert np.abs(cell[0]).max() > 0 and np.abs(cell[1]).max() > 0
    # the cell list skips wall particles with no fluid in their cells: some must be skipped
    # here (and the all-pairs loop, which skips none, must agree with them)
    w, g = run.work, run.grid
    c = w.cell[run.p.kind == WALL]
    nx, ny = g.ncell[0], g.ncell[1]
    idle = [not fluid_near(w.cell_fluid, k % nx, (k // nx) % ny, k // (nx * ny), nx, ny,
                           g.ncell[2], run.opts.reach) for k in c]
    assert 0 < sum(idle) < len(idle)
    for a, b in zip(cell, ref):
        assert np.array_equal(a, b)


def test_counting_sort_is_stable_and_complete():
    cell = np.array([3, 1, 3, 0, 1, 1], np.int64)
    perm = np.empty(6, np.int64)
    start = np.zeros(5, np.int64)
    counting_sort(cell, 4, perm, start)
    assert perm.tolist() == [3, 1, 4, 5, 0, 2]
    assert start.tolist() == [0, 1, 4, 4, 6]


def test_sort_keeps_particle_identity():
    run = small_tank(2, jitter=0.3)
    before = {int(i): tuple(run.p.pos[:, k]) for k, i in enumerate(run.p.pid)}
    sort_by_cell(run)
    after = {int(i): tuple(run.p.pos[:, k]) for k, i in enumerate(run.p.pid)}
    assert before == after
    assert np.all(np.diff(run.work.cell) >= 0)


def test_mark_fluid_cells_flags_only_cells_holding_fluid():
    from sph_engine.neighbours import mark_fluid_cells
    out = np.full(5, 7, np.int8)
    mark_fluid_cells(np.array([0, 2, 2, 3, 4], np.int64), np.array([1, 0, 1, 2, 0], np.int8), 0, out)
    assert out.tolist() == [0, 0, 1, 0, 1]
