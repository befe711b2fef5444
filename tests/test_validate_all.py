"""validate --all machinery and the run monitors (the full sweep is `ditch validate --all`)."""
import json
import math

import numpy as np
import pytest

from services.scene import load_scene
from services.assemble.bodies import inside_bodies
from services.assemble.run import build_run
from services.validation.sweep import observed_order, plot, run_all, table, write_record
from sph_engine.diagnostics import monitors

from conftest import check_png


def test_observed_order_of_a_power_law():
    runs = [{"dp": dp, "error": 3.0 * dp ** 2} for dp in (0.1, 0.05, 0.025)]
    assert observed_order(runs) == pytest.approx(2.0)
    assert math.isnan(observed_order([{"dp": 0.1, "error": 0.0}]))


def test_all_with_a_tight_budget_runs_coarse_only_and_records(tmp_path, saved_figures):
    res = run_all(budget_s=1.0, cases=["hydrostatic", "buoyancy-tables"])
    hyd = res["cases"][0]
    assert [r["dp"] for r in hyd["runs"]] == [0.04]
    assert [s["dp"] for s in hyd["skipped"]] == [0.02, 0.01]
    assert res["git_commit"] and "numba" in res["versions"]
    write_record(res, tmp_path / "v.json")
    assert json.loads((tmp_path / "v.json").read_text())["cases"][1]["case"] == "buoyancy-tables"
    assert "hydrostatic" in table(res)
    plot(res, tmp_path / "v.png")
    # the figure shows error against wall time for the cases with a resolution ladder: here
    # hydrostatic's one run (buoyancy-tables counts, it has no ladder and no line)
    (ax,) = saved_figures[str(tmp_path / "v.png")]
    ((label, x, y, colour),) = ax["lines"]
    (run,) = hyd["runs"]
    assert label == "hydrostatic (order nan)"
    assert x.tolist() == [run["wall_s"]] and y.tolist() == [run["error"]]
    assert ax["xlabel"].startswith("wall time") and ax["ylabel"].startswith("error")
    check_png(tmp_path / "v.png", 900, 600, [colour])  # 7.5 x 5 in at 120 dpi


def test_monitors_count_leaks_and_fluid_inside_bodies():
    scene = load_scene("cube-drop-2d", {"sph.dp": 0.1})
    run = build_run(scene)
    m0 = monitors(run, scene.tank_size, inside_bodies(scene, run.bodies, scene.sph.dp))
    assert m0["leaked"] == 0 and m0["inside_body"] == 0 and m0["fluid_mass"] > 0
    fluid = np.flatnonzero(run.p.kind == 0)
    run.p.pos[0, fluid[0]] = -0.08             # through the left wall, beyond dp/2
    run.p.pos[:, fluid[1]] = [2.0, 2.25]        # inside the cube
    m1 = monitors(run, scene.tank_size, inside_bodies(scene, run.bodies, scene.sph.dp))
    assert m1["leaked"] == 1 and m1["inside_body"] == 1
    assert m1["kinetic"] == 0.0 and m1["potential"] > 0


def test_martin_moyce_1952_front_error_against_the_reference_and_its_release_shift():
    """The front metric: a front that follows the experiment exactly scores 0; the same front
    run 0.175 earlier scores > 0 raw and 0 with the release shift; a front 10 % ahead scores 0.1."""
    from services.validation.common import reference_csv
    from services.validation.fluid import DAM_RELEASE_SHIFT, dam_break_error
    ref = reference_csv("martin_moyce_1952.csv")
    big = ref["a_inch"] == 2.25          # one series, so the curve is a function of T
    # sampled at the reference's own T (and T - shift), so re-interpolation is exact there
    T = np.union1d(np.linspace(0.0, 4.0, 401),
                   np.concatenate([ref["T"][big], ref["T"][big] - DAM_RELEASE_SHIFT]))
    z = np.interp(T, ref["T"][big], ref["Z"][big])
    small = ref["T"][~big]
    # judged at both series' points: the exact curve of one series is not exact for the other
    _, rel, t_ref, _ = dam_break_error(T, z)
    on_big = np.isin(t_ref, ref["T"][big])
    assert np.allclose(rel[on_big], 0.0, atol=1e-12) and set(t_ref[~on_big]) <= set(small)
    early = np.interp(T + DAM_RELEASE_SHIFT, ref["T"][big], ref["Z"][big])
    raw, _, _, _ = dam_break_error(T, early)
    _, rel_s, _, _ = dam_break_error(T, early, DAM_RELEASE_SHIFT)
    assert raw > 0.1 and np.allclose(rel_s[on_big], rel[on_big], atol=1e-12)
    _, rel_a, _, _ = dam_break_error(T, 1.1 * z)
    assert np.allclose(rel_a[on_big], 0.1, atol=1e-12)


def test_validate_table_prints_a_cases_own_columns_and_notes():
    from services.validation.common import format_table
    from services.validation.fluid import DAM_COLUMNS
    row = dict(dp=0.04, particles=2093, steps=5170, wall_s=4.8, error=0.173, passed=False,
               particles_across=25, worst_T=1.212, lead_at_T2=0.125, release_corrected_error=0.062)
    text = format_table({"case": "dam-break-2d", "reference": "MM", "gate": "15 %",
                         "columns": DAM_COLUMNS, "notes": ["a note"], "runs": [row],
                         "passed": False})
    head, line = text.splitlines()[2:4]
    assert "lead T=2" in head and "shifted" in head
    assert line.split() == ["0.04", "2093", "5170", "4.80", "0.1730", "25", "1.212", "+0.1250",
                            "0.0620", "FAIL"]
    assert "a note" in text and text.endswith("FAILED")
