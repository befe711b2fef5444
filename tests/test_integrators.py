"""The time integrators (paper section 2.6) on problems with a known solution: each particle a
damped harmonic oscillator x'' = -w^2 x - c x' with a relaxing density rho' = -lam (rho - rho0).
The solver's force evaluation is replaced by these rates (the update kernels, the history, the
variable-dt bookkeeping and the cell sort all run as in a real run), so the error against the
exact solution shows each scheme's order: symplectic, leap-frog and Verlet 2, semi-implicit
Euler 1. Verlet stays second order with its corrective Euler step every N steps (eq. 54), even
every second step: the Verlet step after it, v(n+2) = v(n) + 2 dt a(n+1), is the midpoint rule
over both and does not use the Euler step's v(n+1), whose O(dt^2) error reaches x and a only
times dt. What the Euler steps do is damp Verlet's computational mode (the odd and even
sequences drifting apart; with the damping -c v here it grows like exp(c t))."""
import math

import numpy as np
import pytest

from sph_engine import solver
from sph_engine.options import SPHOptions
from sph_engine.particles import Particles

W, C, LAM, RHO0 = 2.0 * math.pi, 0.3, 3.0, 1000.0


def oscillator_rates(run, pos, vel, rho):
    """Stand-in for solver.forces: the analytic rates at (pos, vel, rho); returns c0."""
    w = run.work
    w.acc[:] = -W * W * pos - C * vel
    w.drho[:] = -LAM * (rho - RHO0)
    w.mu_max[:] = 0.0
    return run.opts.c0


def exact(t, x0, v0, r0):
    """Underdamped oscillator and exponential density relaxation."""
    g = 0.5 * C
    wd = math.sqrt(W * W - g * g)
    a, b = x0, (v0 + g * x0) / wd
    e = math.exp(-g * t)
    x = e * (a * np.cos(wd * t) + b * np.sin(wd * t))
    v = e * ((-g * a + wd * b) * np.cos(wd * t) + (-g * b - wd * a) * np.sin(wd * t))
    return x, v, RHO0 + (r0 - RHO0) * math.exp(-LAM * t)


def oscillators(integrator, dt, **extra):
    rng = np.random.default_rng(3)
    n = 50
    x0 = rng.uniform(-0.4, 0.4, (2, n))
    v0 = rng.uniform(-1.0, 1.0, (2, n))
    r0 = RHO0 * (1.0 + 0.01 * rng.standard_normal(n))
    p = Particles(pos=x0.copy(), vel=v0.copy(), rho=r0.copy(), mass=np.ones(n),
                  kind=np.zeros(n, np.int8), pid=np.arange(n, dtype=np.int32))
    o = SPHOptions(dim=2, dp=0.05, c0=20.0, gravity=(0.0, 0.0), integrator=integrator,
                   dt_fixed=dt, rho_bounds=(0.1, 10.0), **extra)
    return solver.prepare(p, o, [-5.0, -5.0], [5.0, 5.0]), (x0, v0, r0)


def error_at(integrator, n, T=1.0, **extra):
    run, (x0, v0, r0) = oscillators(integrator, T / n, **extra)
    solver.advance(run, T, max_steps=n)
    order = np.argsort(run.p.pid)
    x, v, r = exact(run.t, x0, v0, r0)
    return (np.abs(run.p.pos[:, order] - x).max(), np.abs(run.p.vel[:, order] - v).max(),
            np.abs(run.p.rho[order] - r).max())


CASES = [("symplectic", {}, 2), ("leapfrog", {}, 2), ("verlet", {"verlet_every": 10 ** 9}, 2),
         ("verlet", {"verlet_every": 2}, 2), ("semi-implicit-euler", {}, 1)]


@pytest.mark.parametrize("integrator, extra, order", CASES,
                         ids=[f"{c[0]}{'-euler-every-2' if c[1].get('verlet_every') == 2 else ''}"
                              for c in CASES])
def test_integrator_order_against_the_exact_solution(monkeypatch, integrator, extra, order):
    monkeypatch.setattr(solver, "forces", oscillator_rates)
    # measured: 1.99-2.01 (second order), 1.02-1.09 (Euler, nearing 1 from above)
    errs = np.array([error_at(integrator, n, **extra) for n in (200, 400, 800, 1600)])
    observed = np.log2(errs[:-1] / errs[1:])  # per halving of dt, per field (x, v, rho)
    assert np.all(np.abs(observed - order) < 0.1), (errs, observed)
    assert errs[-1].max() < 0.01


def test_verlet_euler_steps_remove_the_computational_mode(monkeypatch):
    """DualSPHysics's default, an Euler step every 40: second order, and with the computational
    mode damped its error is far below pure Verlet's (measured 2.4e-4 against 1.5e-3 at n = 800)
    and semi-implicit Euler's (6.0e-3)."""
    monkeypatch.setattr(solver, "forces", oscillator_rates)
    n = 800
    e40 = max(error_at("verlet", n))
    e_pure = max(error_at("verlet", n, verlet_every=10 ** 9))
    e_euler = max(error_at("semi-implicit-euler", n))
    assert e40 < 0.3 * e_pure and e40 < 0.1 * e_euler, (e40, e_pure, e_euler)


def test_leapfrog_takes_variable_steps_at_second_order(monkeypatch):
    """With dt changing every step the leap-frog kick is (dt_prev + dt) / 2; a kick of dt
    would be first order."""
    monkeypatch.setattr(solver, "forces", oscillator_rates)
    errs = []
    for n in (100, 200, 400):
        run, (x0, v0, r0) = oscillators("leapfrog", None)
        base = 1.0 / n
        k = [0]

        def alternating(run_, c_max):  # dt alternates 0.7 and 1.3 of the base step
            k[0] += 1
            return base * (0.7 if k[0] % 2 else 1.3)
        monkeypatch.setattr(solver, "choose_dt", alternating)
        solver.advance(run, 1.0, max_steps=n)
        assert run.t == pytest.approx(1.0, rel=1e-9)
        order = np.argsort(run.p.pid)
        x, _, _ = exact(run.t, x0, v0, r0)
        errs.append(np.abs(run.p.pos[:, order] - x).max())
    observed = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(observed - 2.0) < 0.15), (errs, observed)


@pytest.mark.parametrize("integrator", ["verlet", "leapfrog"])
def test_the_history_follows_the_cell_sort(monkeypatch, integrator):
    """The stored v and rho of n-1 (n-1/2) are permuted with the particles every step: the
    result must not depend on the particles' initial order."""
    monkeypatch.setattr(solver, "forces", oscillator_rates)
    runs = []
    for flip in (False, True):
        run, _ = oscillators(integrator, 1e-3)
        if flip:
            p = run.p
            idx = np.arange(p.n)[::-1].copy()
            run.p = Particles(**{f: np.ascontiguousarray(getattr(p, f)[..., idx])
                                 for f in ("pos", "vel", "rho", "mass", "kind", "pid")})
            run.history = tuple(np.ascontiguousarray(a[..., idx]) for a in run.history)
        solver.advance(run, 1.0, max_steps=60)
        o = np.argsort(run.p.pid)
        runs.append((run.p.pos[:, o], run.p.vel[:, o], run.p.rho[o]))
    for a, b in zip(*runs):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("integrator, extra", [("verlet", {}), ("leapfrog", {}),
                                               ("symplectic", {"sph.viscosity": "laminar-sps"}),
                                               ("verlet", {"sph.viscosity": "laminar-sps"})])
def test_a_checkpoint_carries_the_history(integrator, extra):
    """Saved after 37 steps (Verlet's Euler steps at 0 and 40 on either side) and restored into a
    fresh run of the same scene, the run continues bit for bit as if never stopped: the
    integrator's history and the SPS stress (both permuted by every cell sort) travel along."""
    from services.assemble.checkpoint import fluid_state, restore_fluid
    from services.assemble.run import build_run
    from services.scene import load_scene
    over = {"sph.dp": 0.1, "sph.integrator": integrator, "sph.verlet_every": 40, **extra}
    ref = build_run(load_scene("dam-break-2d", over))
    solver.advance(ref, 10.0, max_steps=37)
    arrays, info = fluid_state(ref)
    arrays = {k: v.copy() for k, v in arrays.items()}
    solver.advance(ref, 10.0, max_steps=20)
    again = build_run(load_scene("dam-break-2d", over))
    restore_fluid(again, arrays, dict(info))
    solver.advance(again, 10.0, max_steps=20)
    assert again.step == ref.step == 57
    for f in ("pos", "vel", "rho", "pid"):
        assert np.array_equal(getattr(again.p, f), getattr(ref.p, f)), f
    if "sps" in str(extra):
        assert np.abs(again.work.tau).max() > 0
        with pytest.raises(Exception, match="SPS stress"):
            restore_fluid(again, {k: v for k, v in arrays.items() if k != "sps_tau"}, dict(info))
    if integrator != "symplectic":
        with pytest.raises(Exception, match="history"):
            restore_fluid(again, {k: v for k, v in arrays.items() if "hist" not in k}, dict(info))
    plain = build_run(load_scene("dam-break-2d", {"sph.dp": 0.1}))
    assert not fluid_state(plain)[0].keys() & {"vel_hist", "rho_hist", "sps_tau"}


@pytest.mark.parametrize("key, value, match", [
    ("sph.integrator", "rk4", "is not one of symplectic, verlet, leapfrog, semi-implicit-euler"),
    ("sph.verlet_every", 0, "expected a whole number >= 1"),
    ("sph.verlet_every", 1.5, "expected a whole number >= 1"),
])
def test_bad_integrator_keys_are_named(key, value, match):
    from services.scene import SceneError, load_scene
    with pytest.raises(SceneError, match=f"{key}: .*{match}"):
        load_scene("dam-break-2d", {key: value})


def test_a_density_filter_moves_the_stored_density_with_the_filtered_one(monkeypatch):
    """Verlet's rho+ = rho- + 2 dt D: filtering rho alone would leave rho- unfiltered, so the
    next step would start from an unfiltered density again. The stored density takes the same
    correction: rho - rho- (the rate the scheme carries) is what it was before the filter."""
    from services.assemble.run import build_run
    from services.scene import load_scene
    run = build_run(load_scene("dam-break-2d", {"sph.dp": 0.05, "sph.integrator": "verlet",
                                                "sph.density_filter": "shepard",
                                                "sph.filter_every": 5}))
    seen = []
    real = solver.filter_density

    def spy(r):
        before = r.p.rho.copy()
        real(r)
        seen.append((before, r.p.rho.copy()))
    monkeypatch.setattr(solver, "filter_density", spy)
    solver.advance(run, 10.0, max_steps=5)
    solver.sort_by_cell(run)
    monkeypatch.setattr(solver, "sort_by_cell", lambda r: None)  # keep this order for the check
    gap0 = run.p.rho - run.history[1]
    solver.begin_step(run)  # step 5: the filter's turn
    (before, filtered), = seen
    assert np.abs(filtered - before).max() > 1e-3  # the filter did change the densities
    assert np.allclose(run.p.rho - run.history[1], gap0, rtol=0, atol=1e-9)


@pytest.mark.parametrize("mode", [0, 1, 2, 3])
def test_ghost_boundary_densities_are_left_as_the_ghost_pass_wrote_them(mode):
    """With mDBC the boundary densities come from the ghost pass before each evaluation (drho =
    0 for them): no scheme may step them, or leap-frog would reset them to its half-step copy."""
    from sph_engine.integrator import single_update
    n = 6
    kind = np.array([0, 0, 1, 1, 2, 2], np.int8)  # fluid, wall, body
    rho = np.array([1000.0, 1001.0, 1010.0, 1020.0, 1030.0, 1040.0])
    rho_hist = np.full(n, 1000.0)
    drho = np.array([5.0, -5.0, 0.0, 0.0, 0.0, 0.0])
    pos, vel, acc = np.zeros((2, n)), np.zeros((2, n)), np.zeros((2, n))
    single_update(mode, pos, vel, rho, np.zeros((2, n)), rho_hist, acc, drho, np.zeros((2, 0)),
                  kind, np.zeros(2), 1000.0, 1e-3, 1e-3, True)
    assert np.array_equal(rho[2:], [1010.0, 1020.0, 1030.0, 1040.0])
    assert not np.array_equal(rho[:2], [1000.0, 1001.0])  # the fluid did move on
    if mode != 3:
        assert np.array_equal(rho_hist[2:], rho[2:])
