"""Kernel corrections (paper eqs. 39-42): the Shepard normalisation is a partition of unity, and
with the gradient correction the pair loop's gradients of linear fields (the velocity divergence
in continuity, the SPS velocity gradient) are exact at every particle, the free surface
included, where the plain kernel's are off by tens of per cent."""
import numpy as np
import pytest
from scipy.spatial import cKDTree

from sph_engine import kernels, solver
from sph_engine.options import SPHOptions
from sph_engine.particles import Particles, fluid_block


def blob(dim, dp, velocity, jitter=0.0, **opts):
    """A block of fluid in free space (a free surface all round), no gravity; `jitter` of dp
    moves the particles off the lattice."""
    pts, vol = fluid_block([0.0] * dim, [0.5] * dim, dp)
    pts = pts + jitter * dp * np.random.default_rng(9).uniform(-0.5, 0.5, pts.shape)
    n = pts.shape[1]
    o = SPHOptions(dim=dim, dp=dp, c0=20.0, gravity=(0.0,) * dim, **opts)
    p = Particles(pos=pts.copy(), vel=velocity(pts), rho=np.full(n, 1000.0),
                  mass=np.full(n, 1000.0 * vol), kind=np.zeros(n, np.int8),
                  pid=np.arange(n, dtype=np.int32))
    run = solver.prepare(p, o, [-5.0] * dim, [5.0] * dim)
    solver.sort_by_cell(run)
    solver.forces(run, run.p.pos, run.p.vel, run.p.rho)
    return run


def linear(a):
    return lambda x: a @ x


def corrected(run):
    """Particles whose L_i is a true inverse (not the identity fallback)."""
    dim = run.p.dim
    eye = np.eye(dim).ravel()[:, None]
    return ~np.all(run.work.corr == eye, axis=0)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("jitter", [0.0, 0.4])
def test_gradient_correction_makes_the_divergence_of_a_linear_field_exact(dim, jitter):
    """v = A x, rho uniform: continuity drho_i = -rho div v = -rho tr(A) exactly wherever L_i
    is M_i^-1 (over 97 % of the particles here, the edges of the free surface included; the
    rest, at corners, fall back to L = I); the plain kernel misses half its support at the
    surface."""
    a = np.array([[0.3, -0.2, 0.1], [0.5, 0.7, -0.4], [0.2, 0.1, -0.6]])[:dim, :dim]
    dp = 0.05 if dim == 2 else 0.1
    plain = blob(dim, dp, linear(a), jitter)
    kgc = blob(dim, dp, linear(a), jitter, kernel_correction="gradient")
    want = -1000.0 * np.trace(a)
    ok = corrected(kgc)
    assert ok.mean() > 0.97
    assert np.allclose(kgc.work.drho[ok], want, rtol=1e-9, atol=1e-9)
    surface = np.abs(plain.work.drho - want) > 0.2 * abs(want)  # the plain kernel at the edges
    assert surface.any()
    assert np.allclose(kgc.work.drho[surface & ok], want, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("dim", [2, 3])
def test_gradient_correction_makes_the_sps_velocity_gradient_exact(dim):
    """u_x = gamma y: the SPS gradient sum du/dy + dv/dx is gamma at every corrected particle
    (the plain lattice gives 0.979 gamma inside and about half at the surface)."""
    gamma = 4.0
    a = np.zeros((dim, dim))
    a[0, 1] = gamma
    run = blob(dim, 0.05 if dim == 2 else 0.1, linear(a), 0.3, kernel_correction="gradient",
               viscosity="laminar-sps", nu=1e-6)
    ok = corrected(run)
    assert np.allclose(run.work.gradv[1, ok], gamma, rtol=1e-9)
    assert np.abs(run.work.gradv[0, ok]).max() < 1e-9 * gamma


def test_shepard_correction_is_one_over_the_kernel_sum():
    """L_i = I / S_i with S_i = sum_j V_j W_ij over the neighbours (i included), summed here
    independently over KD-tree neighbours: a partition of unity, W / S_i, at the surface too."""
    run = blob(2, 0.05, lambda x: np.zeros_like(x), 0.3, kernel_correction="shepard")
    o = run.opts
    kid = o.kernel_id
    support = kernels.support_factor(kid) * o.h
    alpha = kernels.normalisation(kid, 2, o.h)
    x, vol = run.p.pos, run.p.mass / run.p.rho
    tree = cKDTree(x.T)
    for i in range(0, run.p.n, 7):
        s = 0.0
        for j in tree.query_ball_point(x[:, i], support):
            d = x[:, i] - x[:, j]
            r2 = float(d @ d)
            if r2 < support * support:
                s += vol[j] * kernel_py(kid, r2, 1.0 / o.h, alpha)[0]
        corr = run.work.corr[:, i]
        assert corr[0] * s == pytest.approx(1.0, rel=1e-12)
        assert corr[1] == corr[2] == 0.0 and corr[3] == corr[0]


def test_a_particle_with_too_few_neighbours_is_left_uncorrected():
    """Two particles alone: M has rank one (their line), so L = I, not a blown-up inverse."""
    o = SPHOptions(dim=2, dp=0.05, c0=20.0, gravity=(0.0, 0.0), kernel_correction="gradient")
    p = Particles(pos=np.array([[0.0, 0.05], [0.0, 0.0]]), vel=np.zeros((2, 2)),
                  rho=np.full(2, 1000.0), mass=np.full(2, 2.5), kind=np.zeros(2, np.int8),
                  pid=np.arange(2, dtype=np.int32))
    run = solver.prepare(p, o, [-1.0, -1.0], [1.0, 1.0])
    solver.sort_by_cell(run)
    solver.forces(run, run.p.pos, run.p.vel, run.p.rho)
    assert np.array_equal(run.work.corr, np.repeat(np.eye(2).ravel()[:, None], 2, 1))


def test_no_correction_means_no_pass_and_no_array():
    """Off (the default), no L array exists, no correction pass runs and the loop is compiled
    for the scheme without it (correction = 0)."""
    run = blob(2, 0.05, lambda x: 0.1 * np.ones_like(x) + 0.2 * x, 0.3)
    assert run.work.corr.shape == (4, 0) and run.kernel_correction is None
    assert solver.scheme_of(run.opts).correction == 0


@pytest.mark.parametrize("dim", [2, 3])
def test_every_sps_component_of_a_general_linear_field(dim):
    """u = A x with a full A, gradient-corrected: every stored gradient component (2D xx, xy, yy;
    3D xx, xy, xz, yy, yz, zz with the off-diagonal ones du_a/dx_b + du_b/dx_a) is that of A,
    and the stress is sps_stress of it over rho, slot by slot."""
    from sph_engine.terms import sps_stress
    a = np.array([[0.3, -0.2, 0.1], [0.5, 0.7, -0.4], [0.2, 0.9, -0.6]])[:dim, :dim]
    run = blob(dim, 0.05 if dim == 2 else 0.1, linear(a), 0.3, kernel_correction="gradient",
               viscosity="laminar-sps", nu=1e-6)
    ok = corrected(run)
    sym = a + a.T
    if dim == 2:
        want = [a[0, 0], sym[0, 1], a[1, 1]]
        g6 = (a[0, 0], a[1, 1], 0.0, sym[0, 1], 0.0, 0.0)
        slots = (0, 1, 3)
    else:
        want = [a[0, 0], sym[0, 1], sym[0, 2], a[1, 1], sym[1, 2], a[2, 2]]
        g6 = (a[0, 0], a[1, 1], a[2, 2], sym[0, 1], sym[0, 2], sym[1, 2])
        slots = range(6)
    for c, v in enumerate(want):
        assert np.allclose(run.work.gradv[c, ok], v, rtol=1e-9, atol=1e-10), c
    smag2, blin = (0.12 * run.opts.dp) ** 2, 2.0 / 3.0 * 0.0066 * run.opts.dp ** 2
    tau = np.array(sps_stress(*g6, smag2, blin))[list(slots)]
    # the stress pass ran after the loop on these gradients; it stores (tau / rho) / rho
    got = run.work.tau[:, ok] * run.p.rho[ok]
    assert np.allclose(got, tau[:, None], rtol=1e-7, atol=1e-12)


@pytest.mark.parametrize("key, value, match", [
    ("sph.kernel_correction", "mls", "is not one of none, shepard, gradient"),
])
def test_bad_correction_keys_are_named(key, value, match):
    from services.scene import SceneError, load_scene
    with pytest.raises(SceneError, match=f"{key}: .*{match}"):
        load_scene("dam-break-2d", {key: value})


def kernel_py(*args):
    """The kernel as Python (its source, also when the JIT is off: no py_func then)."""
    from sph_engine import kernels
    return getattr(kernels.kernel_wf, "py_func", kernels.kernel_wf)(*args)
