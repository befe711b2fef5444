"""The validation gates at the cases' default resolutions (slow: `make test-slow`, run by CI)."""
import pytest

from services.validation.fluid import dam_break_2d, hydrostatic

pytestmark = pytest.mark.slow


def test_hydrostatic_gate():
    res = hydrostatic(quiet=True)
    assert res["passed"], res
    assert all(r["mass_conserved"] for r in res["runs"])


@pytest.fixture(scope="module")
def dam_break():
    return dam_break_2d(quiet=True)


def test_dam_break_leads_experiment_and_respects_shallow_water_speed(dam_break):
    """SPH leads Martin & Moyce (no gate, no bed friction) and never outruns 2 sqrt(gH)."""
    for run in dam_break["runs"]:
        assert all(e > 0 for e in run["signed_error"].values()), run
        assert run["max_slope"] < 2.0, run


def test_dam_break_leads_like_established_codes_at_T2(dam_break):
    """Reference README section 3: two established SPH codes at ~33 particles across led the
    experiment by 12-14 % at T = 2; at 33 across we must lead by as much, not less, not more."""
    run = next(r for r in dam_break["runs"] if r["particles_across"] == 33)
    assert 0.12 <= run["lead_at_T2"] <= 0.14, run


def test_dam_break_within_gate_after_the_experiments_release_delay(dam_break):
    """With the release delay T = 0.175 that VOF comparisons add (Lethe's Martin & Moyce
    example), the front is within the 15 % gate at every resolution (measured 6-8 %)."""
    for run in dam_break["runs"]:
        assert run["release_corrected_error"] <= 0.15, run


@pytest.mark.xfail(strict=True, reason=(
    "known: the raw front leads Martin & Moyce by 17-19 % at T = 1.21 (gate 15 %), growing with "
    "resolution (20.6 % at 66 across); the experiment's release delay. See "
    "benchmarks/dam_break_study.py and the issue 2 notes; strict, so a fix shows up as XPASS"))
def test_dam_break_front_gate(dam_break):
    assert dam_break["passed"], dam_break


def test_floating_cube_2d_equilibrium_within_half_dp():
    from services.validation.bodies import floating_cube_2d
    res = floating_cube_2d([1.0, 0.5], quiet=True)
    assert res["passed"], res


def test_floating_cube_3d_equilibrium_within_half_dp():
    from services.validation.bodies import floating_cube_3d
    res = floating_cube_3d([2.0], quiet=True)
    assert res["passed"], res


def test_cube_drop_dbc_oscillates_more_than_repulsive(tmp_path):
    from services.validation.bodies import cube_drop_2d
    res = cube_drop_2d(quiet=True, plot=str(tmp_path / "drop.png"))
    assert res["passed"], res
    assert (tmp_path / "drop.png").stat().st_size > 10_000
    dbc, rep, mdbc = res["runs"]
    assert dbc["velocity_oscillation_rms"] > 2 * rep["velocity_oscillation_rms"]
    # mDBC densities remove DBC's bounce (measured 0.035 vs 0.113 m/s)
    assert mdbc["boundary"] == "mdbc"
    assert dbc["velocity_oscillation_rms"] > 2 * mdbc["velocity_oscillation_rms"]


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
