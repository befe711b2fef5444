"""Stiff and extreme cases: each runs stably or stops with a diagnostic (never silently bad)."""
import pytest

from services.validation.stress import CASES, run_case

FAST = [n for n, (_, _, fast) in CASES.items() if fast]
SLOW = [n for n, (_, _, fast) in CASES.items() if not fast]


def check(row):
    assert row["outcome"] in ("stable", "stopped"), row
    if row["outcome"] == "stopped":
        assert "Likely cause" in row["detail"] and "step" in row["detail"], row
    else:
        assert row["max_rho_over_rho0"] < 2.0 and row["body_min_z"] > -0.05, row


@pytest.mark.parametrize("name", FAST)
def test_fast_stress_case(name):
    row = run_case(name)
    check(row)
    if name == "dt-above-cfl":
        assert row["outcome"] == "stopped" and "dt_fixed" in row["detail"]
    if name == "lift-above-weight":
        assert row["outcome"] == "stable" and row["body_vz"] > 0  # it lifts off
    if name == "empty-scene":
        assert row["outcome"] == "stable" and row["body_vz"] == pytest.approx(-9.81 * 0.1, rel=0.02)


@pytest.mark.slow
@pytest.mark.parametrize("name", SLOW)
def test_slow_stress_case(name):
    check(run_case(name))


def test_fluid_tunnelling_into_a_box_body_is_stopped():
    """Push a fluid particle past the outer layer of the cube: the guard names it."""
    from services.scene import load_scene
    from services.assemble.run import build_run
    from sph_engine.solver import StabilityError, check
    run = build_run(load_scene("cube-drop-2d", {"sph.dp": 0.1}))
    fluid = [i for i in range(run.p.n) if run.p.kind[i] == 0]
    run.p.pos[:, fluid[0]] = [2.0, 2.25]  # the cube's centre
    with pytest.raises(StabilityError, match="tunnelled into a body.*Likely cause"):
        check(run)
