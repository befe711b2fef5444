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
    # the gather loop: the pair-once loop (test_pair_once.py) sums in another order
    run = small_tank(dim, dp=0.1 if dim == 3 else 0.05, jitter=0.3, pair_loop="gather", **extra)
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


@pytest.mark.parametrize("dim", [2, 3])
def test_cell_list_sums_equal_an_independent_kd_tree_reference(dim, neighbours="cell-list"):
    """The pairs from scipy's KD-tree (a search sharing no code with the engine's), summed with
    numpy: continuity drho_i = sum_j m_j v_ij . grad_i W_ij (walls included, fluid-or-fluid pairs
    only, as the loop) and the pressure acceleration of fluid particles, against the pair loop
    with every other term off. Same pairs, so agreement to round-off (the order of the sums
    differs)."""
    from scipy.spatial import cKDTree
    from sph_engine import kernels
    from sph_engine.eos import pressure_field
    run = small_tank(dim, dp=0.1 if dim == 3 else 0.05, jitter=0.3, density_diffusion="none",
                     alpha=0.0, neighbours=neighbours)
    cell = rates(run)
    p, o = run.p, run.opts
    kid = o.kernel_id
    support = kernels.support_factor(kid) * o.h
    pairs = cKDTree(p.pos.T).query_pairs(support, output_type="ndarray")
    i, j = np.r_[pairs[:, 0], pairs[:, 1]], np.r_[pairs[:, 1], pairs[:, 0]]  # both orders
    fluid = p.kind == 0
    keep = fluid[i] | fluid[j]
    i, j = i[keep], j[keep]
    x = p.pos[:, i] - p.pos[:, j]
    r2 = (x * x).sum(0)
    alpha = kernels.normalisation(kid, dim, o.h)
    f = np.array([kernel_py(kid, float(v), 1.0 / o.h, alpha)[1] for v in r2])
    u = p.vel[:, i] - p.vel[:, j]
    drho = np.bincount(i, p.mass[j] * f * (u * x).sum(0), minlength=p.n)
    pr = pressure_field(p.rho, o.rho0, run.b, o.gamma) / p.rho ** 2
    c = -p.mass[j] * (pr[i] + pr[j]) * f
    on = fluid[i]  # walls only evolve their density
    acc = np.stack([np.bincount(i[on], (c * x[d])[on], minlength=p.n) for d in range(dim)])
    scale = np.abs(drho).max()
    assert np.abs(cell[1] - drho).max() < 1e-11 * scale
    assert np.abs(cell[0][:, fluid] - acc[:, fluid]).max() < 1e-11 * np.abs(acc).max()
    assert len(pairs) > 5 * p.n  # a real neighbourhood (~15 neighbours each in 2D)


def kernel_py(*args):
    """The kernel as Python (its source, also when the JIT is off: no py_func then)."""
    from sph_engine import kernels
    return getattr(kernels.kernel_wf, "py_func", kernels.kernel_wf)(*args)
