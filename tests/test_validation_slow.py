"""The validation gates at the cases' default resolutions (slow: `make test-slow`, run by CI)."""
import pytest

from services.validate import dam_break_2d, hydrostatic

pytestmark = pytest.mark.slow


def test_hydrostatic_gate():
    res = hydrostatic(quiet=True)
    assert res["passed"], res
    assert all(r["mass_conserved"] for r in res["runs"])


def test_dam_break_front_gate():
    res = dam_break_2d(quiet=True)
    assert res["passed"], res
