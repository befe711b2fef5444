"""Stiff and extreme cases: each runs stably or stops with a diagnostic (never silently bad)."""
import pytest

from services.stress import CASES, run_case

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


KNOWN = {"body-inside-fluid": "known: a body released inside the fluid ends with 2 fluid "
                              "particles inside it (DBC tunnelling); the monitors report it, the "
                              "guard does not stop it. Strict: a fix shows as XPASS"}


@pytest.mark.slow
@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=KNOWN[n]))
                                  if n in KNOWN else n for n in SLOW])
def test_slow_stress_case(name):
    check(run_case(name))
