"""The validation gates at the cases' default resolutions (slow: `make test-slow`, run by CI).
Each case runs through the registry (services.validation.registry.run_case), which supplies its
default resolutions, as `ditch validate CASE` does."""
import math

import pytest

from services.assemble.run import build_run
from services.validation.registry import run_case
from sph_engine.kinds import FLUID

from conftest import check_png

pytestmark = pytest.mark.slow


def sph_volume(run) -> float:
    """The volume the water's densities imply: sum over fluid particles of m / rho [m^2 in 2D]."""
    f = run.p.kind == FLUID
    return float((run.p.mass[f] / run.p.rho[f]).sum())


def test_hydrostatic_pressure_rho0_g_h_gate(monkeypatch):
    """p = rho0 g (H - z) within the gate at dp = 0.04 and 0.02, and the water's mass kept.
    Particle masses are constants, so a mass array's sum against its start cannot fail. What
    can (and what the case now gates on as well): the tank is closed and the water still, so its
    volume is fixed, and mass = int rho dV is conserved only if the volume its densities imply,
    sum m / rho, stays put; density diffusion or the wall densities adding or removing density
    show there. Bound: 1e-4, the relative density change of a pressure error of 2 % of
    rho0 g H (the gate), 0.02 g H / c0^2 with c0 = 10 sqrt(2 g H); measured 3e-5 at dp 0.05."""
    from services.validation import fluid
    volumes = []
    timed = fluid.timed_run

    def timed_and_measured(scene, **kw):
        v0 = sph_volume(build_run(scene))
        run, compile_s = timed(scene, **kw)
        volumes.append((scene.sph.dp, v0, sph_volume(run)))
        return run, compile_s

    monkeypatch.setattr(fluid, "timed_run", timed_and_measured)
    res = run_case("hydrostatic", quiet=True)
    assert res["passed"], res
    assert [dp for dp, _, _ in volumes] == [r["dp"] for r in res["runs"]] == [0.04, 0.02]
    for dp, v0, v1 in volumes:
        assert abs(v1 / v0 - 1) < 1e-4, (dp, v0, v1)


@pytest.fixture(scope="module")
def dam_break():
    return run_case("dam-break-2d", quiet=True)


def test_martin_moyce_1952_front_leads_experiment_and_respects_shallow_water_speed(dam_break):
    """SPH leads Martin & Moyce (no gate, no bed friction) and never outruns 2 sqrt(gH)."""
    for run in dam_break["runs"]:
        assert all(e > 0 for e in run["signed_error"].values()), run
        assert run["max_slope"] < 2.0, run


def test_martin_moyce_1952_front_leads_like_established_codes_at_T2(dam_break):
    """The project's reference data (PySPH, DualSPHysics, SPlisHSPlasH run on Martin & Moyce): two
    established SPH codes at ~33 particles across led the
    experiment by 12-14 % at T = 2; at 33 across we must lead by as much, not less, not more."""
    run = next(r for r in dam_break["runs"] if r["particles_across"] == 33)
    assert 0.12 <= run["lead_at_T2"] <= 0.14, run


def test_martin_moyce_1952_front_within_gate_after_the_experiments_release_delay(dam_break):
    """With the release delay T = 0.175 that VOF comparisons add (Lethe's Martin & Moyce
    example), the front is within the case's 10 % gate at every resolution (measured 6-8 %)."""
    from services.validation.fluid import DAM_SHIFTED_GATE
    for run in dam_break["runs"]:
        assert run["release_corrected_error"] <= DAM_SHIFTED_GATE, run


def test_martin_moyce_1952_front_gate(dam_break):
    """The case's gate (services/validation/fluid.py): the lead at T = 2 within 15 %, the
    release-delayed error within 10 %, dZ/dT < 2, at 25, 33 and 50 particles across."""
    assert dam_break["passed"], dam_break


def test_martin_moyce_1952_raw_front_leads_by_17_to_20_pct_at_T_1_21(dam_break):
    """Without the release delay the front leads the experiment most at T = 1.21, by more
    than 15 %, and the lead grows with resolution (measured 17.3, 19.1, 19.4 %) towards the
    converged instantaneous-release answer, 20.6 % at 66 across (benchmarks/dam_break_study.py):
    the experiment's gate took time to open. Hence the gate judges the lead at T = 2 and the
    delay-shifted error instead."""
    runs = dam_break["runs"]  # coarse to fine
    errors = [r["error"] for r in runs]
    assert all(r["worst_T"] == 1.212 for r in runs), runs
    assert all(0.15 < e <= 0.206 for e in errors) and errors == sorted(errors), errors


def test_archimedes_floating_cube_2d_equilibrium_within_half_dp():
    from services.validation.bodies import floating_cube_2d
    res = floating_cube_2d([1.0, 0.5], quiet=True)
    assert res["passed"], res


def test_archimedes_floating_cube_3d_equilibrium_within_half_dp():
    from services.validation.bodies import floating_cube_3d
    res = floating_cube_3d([2.0], quiet=True)
    assert res["passed"], res


def test_woodgate_2013_fig_7_cube_drop_dbc_oscillates_more_than_repulsive(tmp_path,
                                                                          saved_figures):
    from services.validation.bodies import _oscillation
    png = str(tmp_path / "drop.png")
    res = run_case("cube-drop-2d", quiet=True, plot=png)
    assert res["passed"], res
    dbc, rep, mdbc = res["runs"]
    assert dbc["velocity_oscillation_rms"] > 2 * rep["velocity_oscillation_rms"]
    # mDBC densities remove DBC's bounce (measured 0.035 vs 0.113 m/s)
    assert mdbc["boundary"] == "mdbc"
    assert dbc["velocity_oscillation_rms"] > 2 * mdbc["velocity_oscillation_rms"]
    # the figure draws the curves the gate judged: each boundary's velocity, whose oscillation
    # after the impact (t = sqrt(2 g 0.5) / g, released 0.5 m above the water) + 50 ms is the
    # row's, and its acceleration below it (8 x 6 in at 120 dpi)
    vel, acc = saved_figures[png]
    assert [ln[0] for ln in vel["lines"]] == [ln[0] for ln in acc["lines"]] == [
        "dbc", "repulsive", "mdbc"]
    t_impact = math.sqrt(2 * 0.5 / 9.81)
    for row, (label, t, v, _) in zip(res["runs"], vel["lines"]):
        assert _oscillation(t, v, t_impact + 0.05) == pytest.approx(
            row["velocity_oscillation_rms"], abs=5e-6), label  # the row rounds to 5 decimals
    check_png(png, 960, 720, [ln[3] for ax in (vel, acc) for ln in ax["lines"]])


@pytest.mark.parametrize("added_mass", [0.0, 25.0])
def test_light_body_explicit_coupling_stays_bounded(added_mass):
    """A 100 kg/m^3 body (mass 25 kg/m, added mass of the same order) dropped with explicit
    coupling: measured stable with and without stabilisation (issue 3 notes)."""
    import numpy as np
    from services.scene import load_scene
    from services.assemble.run import build_run
    from sph_engine.solver import advance
    scene = load_scene("cube-drop-2d", {"body": [{"size": [0.5, 0.5], "center": [2.0, 2.25],
                                                  "density": 100.0, "added_mass": added_mass}],
                                        "time.end": 1.0, "sph.dp": 0.05})
    run = build_run(scene)
    advance(run, 1.0)
    a = np.array([h[3][2] for h in run.bodies[0].history])
    assert np.all(np.isfinite(a)) and np.abs(a).max() < 2000.0
    assert abs(run.bodies[0].state.v[2]) < 3.5


def test_wedge_entry_force_between_von_karman_and_wagner_and_peak_cp_within_25pct():
    """30-degree wedge at constant speed, three resolutions: the
    force coefficient between the two theories and the peak Cp within 25 % of Wagner's, at
    each (c/dp at the end of the run 16 to 33); measured 16.5 / 16.3 / 15.6 and 7.49 / 6.72 /
    8.05."""
    res = run_case("wedge-entry-2d", quiet=True)
    assert len(res["runs"]) >= 3
    for r in res["runs"]:
        th = r["theory"]
        assert th["von_karman"] <= r["force_coefficient"] <= th["wagner"], r
        assert r["cp_error"] <= 0.25, r
    assert res["passed"]


def test_probes_read_hydrostatics_and_gauges_the_level_and_the_front():
    res = run_case("probes-hydrostatic", quiet=True)
    assert len(res["runs"]) >= 3
    for r in res["runs"]:
        assert r["error"] <= 0.02 and r["max_gauge_error_dp"] <= 0.25, r
        assert r["front_gap_over_tolerance"] <= 1.0, r
    assert res["passed"]


def test_standing_wave_keeps_its_height_at_ten_particles_per_height():
    """waves-2d's options (h = 2 dp) damp a standing wave of its wavelength by under 5 % per
    period, its period within 2 % of linear theory, at the coarsest resolution (10 particles per
    wave height; ~2 min). The flume itself (ditch validate waves-2d, ~30 min per resolution) is
    not run here."""
    from services.validation.waves import DPS
    res = run_case("standing-wave", dps=[DPS[0]])
    (r,) = res["runs"]
    assert r["error"] <= 0.05 and abs(r["period_error"]) <= 0.02, r
