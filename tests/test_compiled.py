"""The compiled code against what it was compiled from: each small njit function equals its
Python source (`.py_func`) bit for bit on random inputs, and the parallel loops give the same
bits on one thread as on two. (Without the JIT, NUMBA_DISABLE_JIT=1, there is nothing
compiled to compare: the file is skipped.)"""
import math
import zlib

import numba
import numpy as np
import pytest
from numba.core.registry import CPUDispatcher

from sph_engine import eos, terms
from sph_engine.kernels import KERNELS, kernel_wf, normalisation

from conftest import small_tank

pytestmark = pytest.mark.skipif(numba.config.DISABLE_JIT, reason="NUMBA_DISABLE_JIT: no compiled code")

N = 2000  # random inputs per function
H = 0.05


def u(rng, lo, hi):
    return float(rng.uniform(lo, hi))


def s(rng, scale):
    """A signed draw: both branches of sign tests get taken."""
    return float(rng.normal(0.0, scale))


# inputs per njit term, in the ranges the pair loop passes (SI; h = 0.05 m, c0 ~ 30 m/s)
TERM_INPUTS = {
    "continuity_mass": lambda r: (u(r, 0.1, 3), s(r, 1e3)),
    "continuity_volume": lambda r: (u(r, 900, 1100), u(r, 0.1, 3), u(r, 900, 1100), s(r, 1e3)),
    "hydrostatic_drho": lambda r: (u(r, 0.5, 2), s(r, 0.5)),
    "density_diffusion": lambda r: (u(r, 0, 1), s(r, 5), u(r, 1e-4, 3e-3), -u(r, 0, 1e5),
                                    u(r, 0, 4 * H * H), 1.0 / u(r, 0.01 * H * H, 4.01 * H * H)),
    "pressure_coefficient": lambda r: (u(r, 0.1, 3), s(r, 1e-2), s(r, 1e-2)),
    "artificial_viscosity": lambda r: (u(r, 0, 0.1), u(r, 10, 60), H, s(r, 0.05),
                                       1.0 / u(r, 0.01 * H * H, 4.01 * H * H), u(r, 900, 1100)),
    "laminar_viscosity": lambda r: (u(r, 1e-6, 1e-2), u(r, 0.1, 3), u(r, 900, 1100),
                                    u(r, 900, 1100), -u(r, 0, 1e5), u(r, 0, 4 * H * H),
                                    1.0 / u(r, 0.01 * H * H, 4.01 * H * H)),
    "xsph_coefficient": lambda r: (u(r, 0, 1), u(r, 0.1, 3), u(r, 900, 1100), u(r, 900, 1100),
                                   u(r, 0, 500)),
    # psi from behind the boundary to past the support, xi across and beyond dp
    "repulsive_force": lambda r: (u(r, -0.5 * H, 2.5 * H), u(r, 0, 1.5 * H / 1.3), H / 1.3, H,
                                  u(r, 10, 60), u(r, 0, 2)),
    # z above and below still water, deeper than the depth, approaching and receding
    "repulsive_epsilon": lambda r: (u(r, -2, 0.5), u(r, 0.5, 1.5), s(r, 2), u(r, 10, 60)),
    # velocity gradients of a splash (1/s), (C_s dp)^2 and (2/3) C_I dp^2 at dp = 0.02 m
    "sps_stress": lambda r: tuple(s(r, 20) for _ in range(6)) + (5.8e-6, 1.8e-6),
}


def njit_functions(module):
    return {name: f for name, f in vars(module).items()
            if isinstance(f, CPUDispatcher) and f.py_func.__module__ == module.__name__}


def same(a, b):
    return np.array_equal(np.atleast_1d(a), np.atleast_1d(b))


def test_every_term_has_inputs():
    assert set(njit_functions(terms)) == set(TERM_INPUTS)


@pytest.mark.parametrize("name", sorted(TERM_INPUTS))
def test_term_equals_its_python_source(name):
    f = getattr(terms, name)
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    for _ in range(N):
        args = TERM_INPUTS[name](rng)
        assert same(f(*args), f.py_func(*args)), (name, args, f(*args), f.py_func(*args))


@pytest.mark.parametrize("gamma", [7.0, 6.5])  # 7 takes the multiply-only branch
def test_eos_equals_its_python_source(gamma):
    rng = np.random.default_rng(7)
    rho0, c0 = 1000.0, 30.0
    b = eos.tait_b(rho0, c0, gamma)
    for rho in rng.uniform(500.0, 2000.0, N):
        rho = float(rho)
        assert eos.tait_pressure(rho, rho0, b, gamma) == eos.tait_pressure.py_func(rho, rho0, b, gamma)
        assert eos.sound_speed(rho, rho0, c0, gamma) == eos.sound_speed.py_func(rho, rho0, c0, gamma)


@pytest.mark.parametrize("kernel", sorted(KERNELS.values()))
def test_kernel_wf_equals_its_python_source(kernel):
    """Over q = 0 (the quadratic kernel's special case) to beyond the support, both sides of
    the cubic's joint at q = 1."""
    rng = np.random.default_rng(kernel)
    alpha = normalisation(kernel, 2, H)
    r2 = np.r_[0.0, H * H, (2 * H) ** 2, (3 * H) ** 2, rng.uniform(0, (3.5 * H) ** 2, N)]
    for x in r2:
        x = float(x)
        assert kernel_wf(kernel, x, 1 / H, alpha) == kernel_wf.py_func(kernel, x, 1 / H, alpha), x


def with_threads(n, fn):
    numba.set_num_threads(n)
    try:
        return fn()
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


needs_two = pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2,
                               reason="numba has one thread on this machine: nothing to compare")


@needs_two
@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("extra", [{}, {"viscosity": "laminar", "xsph": 0.5,
                                        "continuity": "volume", "density_diffusion": "molteni"},
                                   {"viscosity": "laminar-sps"}])
def test_parallel_interaction_equals_serial_bit_for_bit(dim, extra):
    """prange hands each thread a block of particles i; particle i's sums run over its
    neighbours in the same order on any thread, so acc, drho, xsph and mu_max must be the same
    bits with 1 thread as with 2 (a race or a shared accumulator would differ)."""
    from sph_engine.solver import forces, sort_by_cell
    run = small_tank(dim, dp=0.1 if dim == 3 else 0.05, jitter=0.3, **extra)
    sort_by_cell(run)
    w = run.work

    fluid = run.p.kind == 0
    tau0 = np.random.default_rng(2).normal(0.0, 1e-3, w.tau.shape)  # SPS stress in
    if tau0.size:
        tau0 *= fluid

    def rates():
        w.tau[:] = tau0  # the pass after the loop overwrites it: each call starts the same
        forces(run, run.p.pos, run.p.vel, run.p.rho)
        return [a.copy() for a in (w.acc, w.drho, w.xsph, w.mu_max, w.gradv, w.tau)]

    one, two = with_threads(1, rates), with_threads(2, rates)
    assert np.abs(one[0]).max() > 0 and np.abs(one[1]).max() > 0
    for a, b in zip(one, two):
        assert np.array_equal(a, b)


@needs_two
def test_parallel_run_equals_serial_bit_for_bit():
    """Every parallel pass of a step (sort, mDBC densities, EOS, pair loop, time-step limits,
    predictor, corrector, guard; reductions are max and integer counts, exact in any order)
    over 40 steps of a cube dropped into water: the same particles and body state on 1 thread
    as on 2."""
    from services.assemble.run import build_run
    from services.scene import load_scene
    from sph_engine.solver import advance
    scene = load_scene("cube-drop-2d", {"sph.dp": 0.1, "boundary.method": "mdbc",
                                        "body": [{"size": [0.5, 0.5], "center": [2.0, 1.8],
                                                  "density": 500.0, "velocity": [0.0, -2.0]}]})

    def run():
        r = build_run(scene)
        advance(r, 1.0, max_steps=40)
        b = r.bodies[0].state
        return r.t, r.p.pos.copy(), r.p.vel.copy(), r.p.rho.copy(), b.x.copy(), b.v.copy()

    one, two = with_threads(1, run), with_threads(2, run)
    assert one[0] == two[0] and math.isfinite(one[0])
    for a, b in zip(one[1:], two[1:]):
        assert np.array_equal(a, b)
