"""The water-entry case (services/validation/entry.py) and the probe checks case, at their
coarsest resolutions (the gates at three resolutions are in test_validation_slow.py)."""

import numpy as np
import pytest

from services.scene import SceneError, load_scene
from services.validation.entry import face_probes, peak_pressure, theory, wedge_entry_2d
from services.validation.registry import cases, run_case


def test_wedge_theory_constants_are_the_references():
    th = theory(30.0)
    assert th["von_karman"] == pytest.approx(9.425, abs=1e-3)
    assert th["wagner"] == pytest.approx(23.25, abs=1e-2)
    assert th["cp"] == pytest.approx(7.40, abs=1e-2)


def test_face_probes_lie_on_both_faces_every_half_dp():
    shape = load_scene("wedge-entry-2d").bodies[0].shape
    probes = face_probes(shape, 0.01)
    pts = np.array([p["position"] for p in probes]).T - shape.origin[:, None]
    d, _ = shape.surface(pts)
    assert np.abs(d).max() < 1e-12
    stbd = np.array([p["position"] for p in probes if p["name"].startswith("stbd")])
    np.testing.assert_allclose(np.diff(np.hypot(*stbd.T)), 0.005)
    assert len(probes) == 2 * len(stbd)


def test_peak_pressure_is_the_largest_average_over_five_probes():
    names = [f"port{k:03d}" for k in range(6)] + [f"stbd{k:03d}" for k in range(6)]
    p = np.zeros((1, 12))
    p[0, 8] = 50.0                       # one spike: averaged over 5 probes
    p[0, :5] = 6.0                       # a plateau of 5 on the other face wins
    assert peak_pressure(p, names)[0] == pytest.approx(10.0)
    p[0, :5] = 11.0
    assert peak_pressure(p, names)[0] == pytest.approx(11.0)


def test_wedge_entry_at_the_coarsest_resolution(saved_figures, tmp_path):
    png = tmp_path / "wedge.png"
    res = run_case("wedge-entry-2d", [0.01], quiet=True, plot=str(png))
    (r,) = res["runs"]
    th = r["theory"]
    assert th["von_karman"] <= r["force_coefficient"] <= th["wagner"]
    assert r["cp_error"] <= 0.25 and r["error"] == r["cp_error"]
    assert r["c_over_dp_end"] >= 15 and r["wall_s"] > 0 and r["particles"] > 5000
    assert res["passed"]
    (ax,) = saved_figures[str(png)]
    labels = [ln[0] for ln in ax["lines"]]
    assert labels == ["SPH dp = 0.01 m", "Wagner", "von Karman"]
    t, wagner = ax["lines"][1][1], ax["lines"][1][2]
    np.testing.assert_allclose(wagner, th["wagner"] * 1000.0 * t)


def test_wedge_entry_too_coarse_says_so():
    with pytest.raises(SceneError, match="too coarse"):
        wedge_entry_2d([0.03], quiet=True)


def test_water_entry_cases_are_registered_with_three_resolutions():
    reg = cases()
    for name in ("wedge-entry-2d", "probes-hydrostatic"):
        assert len(reg[name].dps) >= 3 and reg[name].ladder


def test_probes_hydrostatic_at_the_coarsest_resolution():
    res = run_case("probes-hydrostatic", [0.04], quiet=True)
    (r,) = res["runs"]
    assert r["error"] <= 0.02 and max(r["gauge_error_dp"]) <= 0.25
    assert r["front_gap_over_tolerance"] <= 1.0 and res["passed"]
