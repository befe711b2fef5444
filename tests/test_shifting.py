"""Particle shifting (sph.shifting, shifting.py): the pair loop's grad C, div r and M sums
against an independent KD-tree sum; the shift on a lattice, in a disordered set, at a free
surface with and without Lind's treatment; off costs nothing."""
import numpy as np
import pytest

from sph_engine import shifting
from sph_engine.kinds import FLUID
from sph_engine.solver import forces, sort_by_cell

from conftest import small_tank


def sums_of(run):
    sort_by_cell(run)
    forces(run, run.p.pos, run.p.vel, run.p.rho)
    return run.work.shift.copy()


def shift_of(run, sums, a_h_dt=1.0, lind=True, normals=False):
    """(dr, surface flags: 1 at, 2 near a free surface[, normals]) of the particles as sorted
    for `sums`."""
    p, w, g = run.p, run.work, run.grid
    out = np.zeros_like(p.pos)
    normal = np.zeros_like(p.pos)
    surface = np.zeros(p.n, np.int8)
    shifting.mark_surface(sums, p.pos, p.kind, w.cell, w.cell_start, g.ncell, run.opts.reach,
                          run.opts.support ** 2, shifting.SURFACE_DIV[p.dim], surface, normal)
    mode = shifting.LIND if lind is True else shifting.FICKIAN if lind is False else lind
    shifting.shift_vectors(sums, p.vel, p.kind, a_h_dt, mode, surface, normal, out)
    return (out, surface, normal) if normals else (out, surface)


@pytest.mark.parametrize("dim", [2, 3])
def test_sums_equal_an_independent_kd_tree_reference(dim):
    """grad C_i = sum_j V_j grad_i W_ij, div r_i = sum_j V_j (x_j - x_i) . grad_i W_ij and
    M_i = sum_j V_j grad_i W_ij (x) (x_j - x_i) over scipy's KD-tree pairs (every neighbour
    kind), in numpy, against the pair loop, on a jittered set."""
    from scipy.spatial import cKDTree
    from sph_engine import kernels
    from test_neighbours import kernel_py
    run = small_tank(dim, dp=0.1 if dim == 3 else 0.05, jitter=0.3, shifting="lind")
    got = sums_of(run)
    p, o = run.p, run.opts
    pairs = cKDTree(p.pos.T).query_pairs(o.support, output_type="ndarray")
    i, j = np.r_[pairs[:, 0], pairs[:, 1]], np.r_[pairs[:, 1], pairs[:, 0]]
    x = p.pos[:, i] - p.pos[:, j]
    r2 = (x * x).sum(0)
    alpha = kernels.normalisation(o.kernel_id, dim, o.h)
    f = np.array([kernel_py(o.kernel_id, float(v), 1.0 / o.h, alpha)[1] for v in r2])
    vf = p.mass[j] / p.rho[j] * f
    on = p.kind[i] == FLUID
    s = lambda v: np.bincount(i[on], v[on], minlength=p.n)
    ref = [s(vf * x[d]) for d in range(dim)] + [s(-vf * r2)]
    ref += [s(-vf * x[a] * x[b]) for a in range(dim) for b in range(a, dim)]
    ref = np.array(ref)
    fluid = p.kind == FLUID
    assert ref.shape == got.shape == (shifting.rows(dim), p.n)
    assert np.abs(got[:, ~fluid]).max() == 0.0
    for k in range(ref.shape[0]):
        assert np.abs(got[k, fluid] - ref[k, fluid]).max() < 1e-10 * np.abs(ref[k]).max(), k


@pytest.mark.parametrize("dim", [2, 3])
def test_on_a_lattice_only_the_surface_is_found_and_nothing_inside_moves(dim):
    """A still lattice: inside, grad C = 0 (to round-off) and div r = dim (to the kernel's
    lattice error), so nothing shifts; the top layer, and only it, is taken for free surface,
    and the layers within a support below it for its vicinity."""
    run = small_tank(dim, dp=0.05, shifting="lind")
    run.p.vel[:] = 1.0  # D > 0 everywhere
    run.p.rho[:] = run.opts.rho0  # equal volumes: a uniform concentration
    assert np.ptp(run.p.mass) == 0.0
    sums = sums_of(run)
    dr, surface = shift_of(run, sums, lind=False)
    p, dp = run.p, run.opts.dp
    fluid = p.kind == FLUID
    z = p.pos[-1]
    top = fluid & (z > z[fluid].max() - 0.5 * dp)
    middle = fluid.copy()  # away from the side wall and the side free surface at 0.5
    for d in range(dim - 1):
        middle &= (p.pos[d] > 3 * dp) & (p.pos[d] < 0.5 - 3 * dp)
    inside = middle & (z < z[fluid].max() - 3 * dp)
    assert inside.sum() > 20
    assert np.abs(sums[:dim, inside]).max() < 1e-9 / dp
    # the Wendland kernel's lattice sum at h = 1.3 dp: 1.948 in 2D (-2.6 %), 2.92 in 3D
    assert np.abs(sums[dim, inside] - dim).max() < 0.03 * dim
    assert np.abs(dr[:, inside]).max() < 1e-9
    assert (surface[top] == 1).all() and not surface[inside].any()
    # the layers within a support of the surface are its vicinity, deeper ones are not
    depth = z[fluid].max() - z
    near = middle & ~top & (depth < run.opts.support - 0.1 * dp)
    assert near.sum() >= 8 and (surface[near] == 2).all()
    assert not surface[middle & (depth > run.opts.support + 0.1 * dp)].any()
    assert np.abs(dr[:, ~fluid]).max() == 0.0


def test_shifting_evens_out_the_concentration_of_a_disordered_set():
    """A jittered still tank (equal volumes) with a uniform speed: repeated shifts move each
    particle down its concentration gradient, and the spread of the particle concentration
    (the Shepard sum S_i = sum_j V_j W_ij, 1 on a lattice) inside the fluid falls by a third."""
    run = small_tank(2, dp=0.025, jitter=0.3, shifting="lind", kernel_correction="shepard")
    p, dp = run.p, run.opts.dp
    p.vel[:] = 0.0
    p.vel[0] = 1.0
    p.rho[:] = run.opts.rho0
    fluid = p.kind == FLUID

    def spread():
        sums_of(run)  # also the Shepard pass: corr[0] = 1 / S_i
        p = run.p  # (the sort swaps the particle arrays)
        fluid = p.kind == FLUID
        z, x = p.pos[-1], p.pos[0]
        inner = fluid & (z < z[fluid].max() - 3 * dp) & (z > 3 * dp) & (x > 3 * dp) & (x < 0.4)
        assert inner.sum() > 100
        return np.std(1.0 / run.work.corr[0, inner])

    before = spread()
    for _ in range(40):
        sums = sums_of(run)
        p = run.p
        fluid = p.kind == FLUID
        dr, _ = shift_of(run, sums, a_h_dt=0.1 * run.opts.h ** 2)
        g = sums[:2]
        moving = fluid & (np.abs(dr).sum(0) > 0)
        assert moving.sum() > 0.9 * fluid.sum()
        assert np.all((dr[:, moving] * g[:, moving]).sum(0) <= 0.0)  # down the gradient
        p.pos[:] += dr
    after = spread()
    assert after < 0.67 * before, (before, after)


def test_lind_slides_surface_particles_along_the_surface_fickian_pushes_them_out():
    """With Lind's treatment a particle at or near the surface shifts with no component along
    its normal n = M^-1 grad C (to round-off), and the free surface of a jittered still tank stays where
    it was; the plain Fickian shift lifts it (the surface particles flee the fluid)."""
    tops = {}
    for lind in (True, False):
        run = small_tank(2, dp=0.05, jitter=0.2, shifting="lind")
        p = run.p
        p.vel[:] = 0.0
        p.vel[0] = 1.0
        fluid = p.kind == FLUID
        z0 = p.pos[-1, fluid].copy()
        pid_top = p.pid[fluid][z0 > z0.max() - 0.5 * run.opts.dp]
        z_top = p.pos[-1, np.isin(p.pid, pid_top)].mean()
        for k in range(30):
            sums = sums_of(run)
            p = run.p
            fluid = p.kind == FLUID
            dr, surface, normal = shift_of(run, sums, a_h_dt=0.05 * run.opts.h ** 2,
                                           lind=lind, normals=True)
            if lind and k == 0:
                s = (surface == 1) & fluid  # their normal is M^-1 grad C, as computed here
                n = np.stack([np.linalg.solve(np.array([[m00, m01], [m01, m11]]), g)
                              for m00, m01, m11, g in zip(sums[3, s], sums[4, s], sums[5, s],
                                                          sums[:2, s].T)]).T
                n /= np.linalg.norm(n, axis=0)
                assert np.abs(normal[:, s] - n).max() < 1e-12
                near = (surface == 2) & fluid  # their normal: a surface particle's
                assert s.sum() > 10 and near.sum() > s.sum()
                assert np.abs(np.linalg.norm(normal[:, near], axis=0) - 1.0).max() < 1e-12
                for m in (s, near):
                    along = (dr[:, m] * normal[:, m]).sum(0)
                    assert np.abs(dr[:, m]).max() > 0
                    assert np.abs(along).max() < 1e-12 * np.abs(dr).max() + 1e-18
                # along the surface the vicinity keeps most of its shift (70 % of the plain
                # one's size here; with its own normal it would keep ~5 %)
                plain, _ = shift_of(run, sums, a_h_dt=0.05 * run.opts.h ** 2, lind=False)
                kept = np.linalg.norm(dr[:, near], axis=0).sum() / np.linalg.norm(plain[:, near], axis=0).sum()
                assert kept > 0.5, kept
            p.pos[:] += dr
        top = np.isin(run.p.pid, pid_top)
        tops[lind] = run.p.pos[-1, top].mean() - z_top
    dp = 0.05
    assert abs(tops[True]) < 0.1 * dp, tops
    assert tops[False] > tops[True] + 0.1 * dp, tops


def test_no_speed_no_shift_and_off_costs_nothing():
    """D = A h |v| dt: a particle at rest does not move; a scene without shifting has no shift
    sums (zero-width arrays) and the same pair loop as before the option existed."""
    run = small_tank(2, dp=0.05, jitter=0.3, shifting="lind")
    run.p.vel[:] = 0.0
    dr, _ = shift_of(run, sums_of(run))
    assert np.abs(dr).max() == 0.0
    plain = small_tank(2, dp=0.05)
    assert plain.work.shift.size == 0 and plain.work.shift_dr.size == 0
    from sph_engine.solver import scheme_of
    assert scheme_of(plain.opts).shifting is False


def test_the_surface_treatment_keeps_a_dam_break_front():
    """dam-break-2d dp 0.04 to t = 0.3 s (1970 steps): every mode stable and the mass unchanged
    (shifting moves particles, it makes no mass). The front (the foremost particle) shows what
    the treatment is for: without it the surface particles flee the fluid and the front runs
    15 % ahead; Lind's, whose surface particles slide along the surface, 2.1 % ahead (the tip
    slides forward); with the surface particles left in place, 0.3 %."""
    from services.assemble.run import build_run
    from services.scene import load_scene
    from sph_engine import solver
    fronts = {}
    for sh in ("none", "lind", "fixed-surface", "fickian"):
        run = build_run(load_scene("dam-break-2d", {"sph.dp": 0.04, "sph.shifting": sh}))
        solver.advance(run, 0.3)
        fluid = run.p.kind == FLUID
        fronts[sh] = run.p.pos[0, fluid].max() / fronts.get("none", 1.0)
        assert run.p.mass.sum() == pytest.approx(run.mass0, rel=1e-12)
        if sh != "none":
            assert np.abs(run.work.shift_dr).max() > 0
    assert fronts["fickian"] > 1.10
    assert 1.0 < fronts["lind"] < 1.03
    assert abs(fronts["fixed-surface"] - 1.0) < 0.01


@pytest.mark.parametrize("key, value, match", [
    ("sph.shifting", "xu", "is not one of none, lind, fickian, fixed-surface"),
    ("sph.shifting_coefficient", -1.0, "must be >= 0"),
    ("sph.shifting_surface", 0.0, "must be positive"),
    ("sph.shifting_surface", 2.0, "not below 2"),
])
def test_bad_shifting_keys_are_named(key, value, match):
    from services.scene import SceneError, load_scene
    with pytest.raises(SceneError, match=key.replace(".", r"\.") + ".*" + match):
        load_scene("dam-break-2d", {key: value})


def test_shifting_with_a_repulsive_body_is_refused_by_name():
    from services.scene import SceneError, load_scene
    with pytest.raises(SceneError, match=r"sph\.shifting.*dbc boundary"):
        load_scene("cube-drop-2d", {"boundary.body": "repulsive", "sph.shifting": "lind"})
    load_scene("cube-drop-2d", {"boundary.body": "repulsive"})  # fine without shifting
