"""The validation gates at the cases' default resolutions (slow: `make test-slow`, run by CI)."""
import pytest

from services.validate import dam_break_2d, hydrostatic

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


@pytest.mark.xfail(strict=True, reason=(
    "known: the front leads Martin & Moyce by 17-20% at T = 1.21 (gate 15%); 4-15% for "
    "1.6 <= T <= 3. See issue 2 notes; strict, so a fix shows up as XPASS"))
def test_dam_break_front_gate(dam_break):
    assert dam_break["passed"], dam_break
