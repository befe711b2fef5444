"""Time loop: conservation, the stability guard and the dt floor, the compile-time scheme, the
order of the time integration."""
import dataclasses
import re

import numba
import numpy as np
import pytest

from sph_engine.interaction import FLUID, make_interaction
from sph_engine.options import VISCOSITY
from sph_engine.particles import Particles, fluid_block
from sph_engine.solver import SPHOptions, StabilityError, advance, prepare, scheme_of, step

from conftest import small_tank
from services.scene import load_scene
from services.assemble.run import build_run


def free_blob(dim=2, dp=0.05, **opts):
    """A square of fluid in free space (no walls, no gravity), randomly stirred."""
    pts, vol = fluid_block([0.0] * dim, [0.5] * dim, dp)
    n = pts.shape[1]
    rng = np.random.default_rng(1)
    o = SPHOptions(dim=dim, dp=dp, c0=20.0, gravity=(0.0,) * dim, **opts)
    p = Particles(pos=pts.copy(), vel=0.5 * rng.standard_normal((dim, n)),
                  rho=1000.0 * (1 + 0.005 * rng.standard_normal(n)), mass=np.full(n, 1000.0 * vol),
                  kind=np.zeros(n, np.int8), pid=np.arange(n, dtype=np.int32))
    return prepare(p, o, [-5.0] * dim, [5.0] * dim)


def by_pid(run, a):
    """A per-particle array in pid order (the solver re-sorts particles by cell every step)."""
    return a[..., np.argsort(run.p.pid)]


@pytest.mark.parametrize("extra", [{}, {"viscosity": "laminar", "nu": 1e-3}])
def test_momentum_conserved_and_every_particle_keeps_its_mass_without_walls(extra):
    run = free_blob(**extra)
    mom0 = (run.p.mass * run.p.vel).sum(1)
    ke0 = 0.5 * (run.p.mass * (run.p.vel ** 2).sum(0)).sum()
    mass0, rho0 = by_pid(run, run.p.mass).copy(), by_pid(run, run.p.rho).copy()
    advance(run, 1.0, max_steps=100)
    mom = (run.p.mass * run.p.vel).sum(1)
    scale = (run.p.mass * np.abs(run.p.vel).sum(0)).sum()
    assert np.all(np.abs(mom - mom0) < 1e-12 * scale)  # pair forces are antisymmetric
    # Particle masses are constants of WCSPH, so mass is conserved exactly if and only if no
    # particle is lost or duplicated and each keeps its own mass through the 100 cell sorts
    # (the sort swaps double buffers every step: a stale buffer or a wrong permutation would
    # scramble masses against pids). Meanwhile the continuity equation has changed the
    # densities, so the run did evolve.
    assert np.array_equal(np.sort(run.p.pid), np.arange(run.p.n))
    assert np.array_equal(by_pid(run, run.p.mass), mass0)
    assert np.abs(by_pid(run, run.p.rho) - rho0).max() > 1.0  # kg/m^3: the stirring compresses
    ke = 0.5 * (run.p.mass * (run.p.vel ** 2).sum(0)).sum()
    assert ke < ke0  # viscosity only dissipates this random stirring


def test_hydrostatic_equilibrium_tank_stays_still_short():
    run = build_run(load_scene("hydrostatic-2d", {"sph.dp": 0.05}))
    advance(run, 0.1)
    fluid = run.p.kind == FLUID
    assert np.abs(run.p.vel[:, fluid]).max() < 0.05  # m/s, against sqrt(g H) = 2.2 m/s


def test_nan_is_caught_with_a_diagnostic():
    """One NaN in the state (here a fluid particle's velocity, as a NaN from a coupled service
    or an overflow would arrive) spreads to every neighbour within the step; the guard stops at
    the end of that step and names a particle that is NaN, not a later symptom (a particle
    leaving the domain, a density out of range, the dt floor)."""
    run = small_tank(2, dp=0.05)
    fluid = np.flatnonzero(run.p.kind == FLUID)
    run.p.vel[0, fluid[5]] = np.nan
    with pytest.raises(StabilityError) as e:
        advance(run, 1.0, max_steps=5)
    msg = str(e.value)
    named = re.match(r"step 1, t = .*: particle (\d+) \((fluid|wall)\) is NaN/inf\. Likely cause",
                     msg)
    assert named, msg
    k = int(np.flatnonzero(run.p.pid == int(named.group(1)))[0])
    state = np.r_[run.p.pos[:, k], run.p.vel[:, k], run.p.rho[k]]
    assert np.isnan(state).any(), state


def test_particle_leaving_domain_is_named():
    run = small_tank(2, dp=0.05, dt_fixed=1e-4)
    fluid = np.flatnonzero(run.p.kind == FLUID)
    run.p.vel[1, fluid[0]] = 1e4
    with pytest.raises(StabilityError, match=rf"left the domain, first {run.p.pid[fluid[0]]}"):
        advance(run, 1.0, max_steps=50)


def test_density_out_of_range_is_named():
    run = small_tank(2, dp=0.05)
    fluid = np.flatnonzero(run.p.kind == FLUID)
    run.p.rho[fluid[3]] = 2500.0
    with pytest.raises(StabilityError, match="outside \\[0.5, 2.0\\] rho0"):
        step(run)


def test_dt_floor_stops_instead_of_crawling():
    run = small_tank(2, dp=0.05, dt_min=1.0)
    with pytest.raises(StabilityError, match="fell below the floor"):
        step(run)


def term_in_loop(ir: str, term: str) -> bool:
    """Does the loop's LLVM IR call the njit function sph_engine.terms.<term>? Every njit
    function numba compiles into a caller leaves its environment global
    (_ZN08NumbaEnv10sph_engine5terms<len><name>...) in the caller's module, also when LLVM
    inlines the call; a branch numba pruned before typing leaves nothing."""
    return f"NumbaEnv10sph_engine5terms{len(term)}{term}B" in ir


@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="NUMBA_DISABLE_JIT: no machine code")
def test_schemes_compile_separately_and_disabled_terms_are_absent():
    """A term that is off is not in the machine code: numba prunes the branch of a closure
    constant before typing, so the XSPH-off loop never compiles xsph_coefficient, the
    artificial-viscosity loop never compiles laminar_viscosity, and the laminar loop never
    compiles artificial_viscosity. (If a scheme flag became a run-time value, every loop would
    contain every term and this fails.) The cached dispatchers cannot be inspected (numba
    loads object code from its cache, without IR), so each loop is compiled afresh here from
    the same Python function and closure, with the dispatcher's own target options."""
    run = small_tank(2, dp=0.05, viscosity="laminar", nu=1e-2, pair_loop="gather")
    step(run)
    assert np.all(run.work.mu_max == 0.0)  # the laminar loop writes no artificial-viscosity mu
    base = scheme_of(dataclasses.replace(run.opts, viscosity="artificial"))
    assert make_interaction(base) is make_interaction(base._replace())
    assert make_interaction(base) is not make_interaction(base._replace(xsph=True))
    sig = run.interact.pair_loop.signatures[0]  # every scheme: the same argument types

    def llvm_ir(scheme):
        cached = make_interaction(scheme).pair_loop
        opts = {k: v for k, v in cached.targetoptions.items() if k != "cache"}
        fresh = numba.jit(**opts)(cached.py_func)  # opts hold nopython=True, parallel=True
        fresh.compile(sig)
        return fresh.inspect_llvm(sig)

    ir = {"base": llvm_ir(base), "xsph": llvm_ir(base._replace(xsph=True)),
          "laminar": llvm_ir(base._replace(viscosity=VISCOSITY["laminar"]))}
    present = {name: {t for t in ("artificial_viscosity", "laminar_viscosity", "xsph_coefficient",
                                  "pressure_coefficient") if term_in_loop(text, t)}
               for name, text in ir.items()}
    assert present == {"base": {"artificial_viscosity", "pressure_coefficient"},
                       "xsph": {"artificial_viscosity", "pressure_coefficient", "xsph_coefficient"},
                       "laminar": {"laminar_viscosity", "pressure_coefficient"}}


def test_three_d_step_runs_keeps_every_particle_and_leaks_nothing():
    """Mass is conserved exactly when no particle is lost, duplicated or re-massed by the cell
    sort (masses are constants), and the water stays in the tank: this tank's guard box is the
    padded domain, so a fluid particle pushed through a wall would not stop the run; count it
    here (a particle is dp wide: more than dp/2 past a wall surface is through it)."""
    run = small_tank(3, dp=0.1)
    mass0, kind0 = by_pid(run, run.p.mass).copy(), by_pid(run, run.p.kind).copy()
    advance(run, 1.0, max_steps=20)
    assert run.step == 20
    assert np.array_equal(np.sort(run.p.pid), np.arange(run.p.n))
    assert np.array_equal(by_pid(run, run.p.mass), mass0)
    assert np.array_equal(by_pid(run, run.p.kind), kind0)
    x = run.p.pos[:, run.p.kind == FLUID]
    tol = 0.5 * run.opts.dp
    inside = np.all((x[:2] > -tol) & (x[:2] < 1.0 + tol), axis=0) & (x[2] > -tol)
    assert inside.all(), x[:, ~inside]


def test_symplectic_scheme_is_second_order_in_dt():
    """The predictor-corrector of Monaghan 2005 (paper section 2.6) is second order: the
    half-step predictor gives the rates at n+1/2 (midpoint rule for v, trapezoid for x) and
    the density update rho^n (2 - eps)/(2 + eps) agrees with rho^n + dt drho^(n+1/2) to
    O(dt^3). So the state at fixed T = 20 ms has a global error ~ dt^2, and the difference of
    runs at dt and dt/2 falls by 4 per halving. The observed order
    log2(d(dt, dt/2) / d(dt/2, dt/4)) is 2 up to the O(dt) drift of the next error term
    (measured 1.96 to 2.11 at dt = T/20 ... T/160); a first-order slip (rates of step n reused
    for the whole step) would give 1."""
    T = 0.02
    states = []
    # dt = 1 ms ... 0.125 ms, all stable: the acoustic limit h / c0 is 3.3 ms (the solver's own
    # step, cfl 0.2, would be 0.65 ms)
    for n in (20, 40, 80, 160):
        run = free_blob(dt_fixed=T / n)
        advance(run, 1.0, max_steps=n)
        assert run.t == pytest.approx(T, rel=1e-12)
        states.append([by_pid(run, run.p.pos), by_pid(run, run.p.vel), by_pid(run, run.p.rho)])
    for field in range(3):  # position, velocity, density
        d = [np.abs(a[field] - b[field]).max() for a, b in zip(states, states[1:])]
        orders = np.log2(np.array(d[:-1]) / np.array(d[1:]))
        assert np.all(np.abs(orders - 2.0) < 0.2), (field, d, orders)


def test_step_windows_record_the_stepping_and_restart_with_the_wall_clock():
    """advance() keeps the wall seconds of every STEP_WINDOW steps (what `step time` in a run's
    summary is read from); restart_wall_clock clears them with the wall time."""
    from sph_engine.solver import STEP_WINDOW, restart_wall_clock
    from services.assemble.inprocess import step_time_line
    from services.assemble.inprocess import summary
    run = free_blob()
    advance(run, 1.0, max_steps=STEP_WINDOW + 3)
    assert len(run.step_windows) == 1
    restart_wall_clock(run)
    assert run.wall_s == 0.0 and run.wall_steps == 0 and run.step_windows == []
    assert run.window_wall == 0.0 and run.window_steps == 0  # the partial window goes too
    advance(run, 1.0, max_steps=5 * STEP_WINDOW + 3)
    assert run.wall_steps == 5 * STEP_WINDOW + 3 and len(run.step_windows) == 5
    assert 0.0 < sum(run.step_windows) < run.wall_s  # the 3 steps after the last window
    (line,) = step_time_line(run)
    assert line in summary(run)
    got = [float(x) for x in re.findall(r"([0-9.]+) (?:ms mean|median|ms in)", line)]
    ms = 1e3 * np.asarray(run.step_windows) / STEP_WINDOW
    # made-up windows tell mean, median and fifth apart: 1, 2, 3, 4, 10 ms per step
    run.step_windows = [1e-3 * STEP_WINDOW * v for v in (4, 1, 10, 3, 2)]
    (made,) = step_time_line(run)
    assert made.startswith("step time   4.000 ms mean, 3.000 median, 1.800 ms in the fastest fifth")
    assert got[0] == pytest.approx(ms.mean(), abs=1e-3)
    assert got[1] == pytest.approx(np.median(ms), abs=1e-3)
    assert got[2] == pytest.approx(np.quantile(ms, 0.2), abs=1e-3)
    assert "of its 5 windows" in line
    restart_wall_clock(run, 2.0, 7)  # a resumed segment's earlier time is kept
    assert (run.wall_s, run.wall_steps, run.step_windows, run.window_wall) == (2.0, 7, [], 0.0)
    assert step_time_line(run) == []  # fewer than five windows: no line
    # ... and its windows are whole ones of its own steps (not aligned to the earlier count)
    advance(run, 1.0, max_steps=STEP_WINDOW)
    assert len(run.step_windows) == 1 and run.window_steps == 0
    assert run.step_windows[0] == pytest.approx(run.wall_s - 2.0)
