"""Sub-particle-scale turbulence (paper eqs. 33-35): the stress term on its own, the velocity
gradient the pair loop sums, and the stress in a run: none in uniform flow, the Smagorinsky
value in a simple shear, momentum kept, energy taken."""
import numpy as np
import pytest

from sph_engine import solver
from sph_engine.options import SPHOptions
from sph_engine.particles import Particles, fluid_block
from sph_engine.terms import sps_stress

SMAG2, BLIN = (0.12 * 0.02) ** 2, 2.0 / 3.0 * 0.0066 * 0.02 ** 2


def test_stress_of_a_simple_shear():
    """u = gamma y: S_xy = gamma / 2, |S| = gamma, nu_t = (C_s dp)^2 gamma, so
    tau_xy / rho = 2 nu_t S_xy = (C_s dp)^2 gamma^2 and the diagonal is -(2/3) C_I dp^2 gamma^2."""
    g = 7.0
    xx, xy, xz, yy, yz, zz = sps_stress(0.0, 0.0, 0.0, g, 0.0, 0.0, SMAG2, BLIN)
    assert xy == pytest.approx(SMAG2 * g * g, rel=1e-14)
    assert xx == yy == zz == pytest.approx(-BLIN * g * g, rel=1e-14)
    assert xz == yz == 0.0


def test_a_rigid_rotation_or_a_uniform_flow_makes_no_stress():
    """A rotation u = (-w y, w x) has du/dy + dv/dx = 0: no strain, no stress."""
    assert sps_stress(0.0, 0.0, 0.0, -3.0 + 3.0, 0.0, 0.0, SMAG2, BLIN) == (0.0,) * 6


def test_the_deviatoric_part_is_trace_free():
    """With C_I = 0 the stress of any strain is 2 nu_t (S - tr(S) I / 3): trace 0."""
    rng = np.random.default_rng(4)
    for _ in range(20):
        g = rng.normal(0.0, 10.0, 6)
        xx, xy, xz, yy, yz, zz = sps_stress(*g, SMAG2, 0.0)
        assert abs(xx + yy + zz) < 1e-12 * (abs(xx) + abs(yy) + abs(zz))


def block(dim, dp, velocity, **opts):
    """A block of fluid in free space, no gravity, with velocity field velocity(pos)."""
    pts, vol = fluid_block([0.0] * dim, [0.6] * dim, dp)
    n = pts.shape[1]
    o = SPHOptions(dim=dim, dp=dp, c0=20.0, gravity=(0.0,) * dim, **opts)
    p = Particles(pos=pts.copy(), vel=velocity(pts), rho=np.full(n, 1000.0),
                  mass=np.full(n, 1000.0 * vol), kind=np.zeros(n, np.int8),
                  pid=np.arange(n, dtype=np.int32))
    return solver.prepare(p, o, [-5.0] * dim, [5.0] * dim)


def evaluate(run):
    solver.sort_by_cell(run)
    solver.forces(run, run.p.pos, run.p.vel, run.p.rho)


@pytest.mark.parametrize("dim", [2, 3])
def test_uniform_flow_has_no_sps_stress_and_the_laminar_forces(dim):
    """Every particle at one velocity: the gradient sums are exactly 0, so are the stress and
    its force; the accelerations are those of the laminar scheme bit for bit."""
    u = np.array([0.3, -0.2, 0.1][:dim])[:, None]
    runs = {v: block(dim, 0.05 if dim == 2 else 0.1, lambda x: np.repeat(u, x.shape[1], 1),
                     viscosity=v, nu=1e-3) for v in ("laminar", "laminar-sps")}
    for _ in range(3):  # the stress lags one evaluation: let it act
        for r in runs.values():
            evaluate(r)
    sps = runs["laminar-sps"].work
    assert not sps.gradv.any() and not sps.tau.any()
    assert np.array_equal(sps.acc, runs["laminar"].work.acc)


def lattice_moment(run, idx, axis):
    """M = sum_j (m_j / rho_j) (x_j - x_i)_a (grad_i W_ij)_a over the neighbours of particles idx,
    found with a KD-tree (scipy): the SPH gradient of x_a, 1 in the continuum, and what the pair
    loop's gradient of u = gamma x_a must be times gamma."""
    from scipy.spatial import cKDTree
    from sph_engine import kernels
    o = run.opts
    kid = o.kernel_id
    support = kernels.support_factor(kid) * o.h
    alpha = kernels.normalisation(kid, o.dim, o.h)
    x = run.p.pos
    vol = run.p.mass / run.p.rho
    tree = cKDTree(x.T)
    out = []
    for i in idx:
        m = 0.0
        for j in tree.query_ball_point(x[:, i], support):
            d = x[:, i] - x[:, j]
            r2 = float(d @ d)
            if r2 == 0.0 or r2 >= support * support:
                continue
            _, f = kernel_py(kid, r2, 1.0 / o.h, alpha)
            m += vol[j] * (-d[axis]) * f * d[axis]
        out.append(m)
    return np.array(out)


@pytest.mark.parametrize("dim", [2, 3])
def test_a_simple_shear_gives_the_smagorinsky_stress_inside(dim):
    """u_x = gamma y on a regular lattice. The summed gradient du/dy + dv/dx is gamma M_yy, M the
    lattice's own SPH gradient of y (summed independently over KD-tree neighbours); inside (a
    support from the edges) M_yy = 0.979 in 2D at h = 1.3 dp, the kernel's discretisation error
    (what the kernel gradient correction removes). The stress is then the Smagorinsky value of
    that gradient, and du/dx, dv/dy vanish."""
    dp, gamma = (0.02, 5.0) if dim == 2 else (0.05, 5.0)

    def shear(x):
        v = np.zeros_like(x)
        v[0] = gamma * x[1]
        return v
    run = block(dim, dp, shear, viscosity="laminar-sps", nu=1e-6, sps_smagorinsky=0.12,
                sps_blin=0.0066)
    evaluate(run)
    x, w = run.p.pos, run.work
    inside = np.flatnonzero(np.all((x > 2.0 * run.opts.h + 1e-9) & (x < 0.6 - 2.0 * run.opts.h),
                                   axis=0))
    assert inside.size > 20
    g = gamma * lattice_moment(run, inside, 1)
    assert np.allclose(w.gradv[1, inside], g, rtol=1e-10)  # du/dy + dv/dx
    assert np.all(np.abs(g / gamma - 1.0) < 0.03)  # the lattice's error: a few per cent
    assert np.abs(w.gradv[0, inside]).max() < 1e-9 * gamma  # du/dx
    smag2, blin = (0.12 * dp) ** 2, 2.0 / 3.0 * 0.0066 * dp * dp
    rho = run.p.rho[inside]
    assert np.allclose(w.tau[1, inside] * rho, smag2 * np.abs(g) * g, rtol=1e-10)  # tau_xy / rho
    assert np.allclose(w.tau[0, inside] * rho, -blin * g * g, rtol=1e-10)


def test_sps_keeps_momentum_and_takes_energy():
    """Random stirring in free space: the stress term is antisymmetric in the pair (tau_i + tau_j
    times grad_i W_ij), so momentum is kept to round-off; the eddy viscosity adds to the
    laminar one, so kinetic energy falls faster than with laminar viscosity alone."""
    rng = np.random.default_rng(1)
    stir = 0.5 * rng.standard_normal((2, 144))
    ke = {}
    for v in ("laminar", "laminar-sps"):
        run = block(2, 0.05, lambda x: stir[:, :x.shape[1]].copy(), viscosity=v, nu=1e-4)
        mom0 = (run.p.mass * run.p.vel).sum(1)
        solver.advance(run, 1.0, max_steps=100)
        mom = (run.p.mass * run.p.vel).sum(1)
        scale = (run.p.mass * np.abs(run.p.vel).sum(0)).sum()
        assert np.all(np.abs(mom - mom0) < 1e-12 * scale), v
        ke[v] = 0.5 * (run.p.mass * (run.p.vel ** 2).sum(0)).sum()
    assert ke["laminar-sps"] < ke["laminar"]


@pytest.mark.parametrize("key, value, match", [
    ("sph.viscosity", "sps", "is not one of artificial, laminar, laminar-sps"),
    ("sph.sps_smagorinsky", -0.1, "must be >= 0"),
    ("sph.sps_blin", "big", "expected a number"),
])
def test_bad_sps_keys_are_named(key, value, match):
    from services.scene import SceneError, load_scene
    with pytest.raises(SceneError, match=f"{key}: .*{match}"):
        load_scene("dam-break-2d", {key: value})


def kernel_py(*args):
    """The kernel as Python (its source, also when the JIT is off: no py_func then)."""
    from sph_engine import kernels
    return getattr(kernels.kernel_wf, "py_func", kernels.kernel_wf)(*args)
