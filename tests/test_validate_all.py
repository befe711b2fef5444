"""validate --all machinery and the run monitors (the full sweep is `ditch validate --all`)."""
import json
import math

import numpy as np
import pytest

from services.scene import load_scene
from services.simulate import build_run, inside_bodies
from services.validate_all import observed_order, plot, run_all, table, write_record
from sph_engine.diagnostics import monitors


def test_observed_order_of_a_power_law():
    runs = [{"dp": dp, "error": 3.0 * dp ** 2} for dp in (0.1, 0.05, 0.025)]
    assert observed_order(runs) == pytest.approx(2.0)
    assert math.isnan(observed_order([{"dp": 0.1, "error": 0.0}]))


def test_all_with_a_tight_budget_runs_coarse_only_and_records(tmp_path):
    res = run_all(budget_s=1.0, cases=["hydrostatic", "buoyancy-tables"])
    hyd = res["cases"][0]
    assert [r["dp"] for r in hyd["runs"]] == [0.04]
    assert [s["dp"] for s in hyd["skipped"]] == [0.02, 0.01]
    assert res["git_commit"] and "numba" in res["versions"]
    write_record(res, tmp_path / "v.json")
    assert json.loads((tmp_path / "v.json").read_text())["cases"][1]["case"] == "buoyancy-tables"
    assert "hydrostatic" in table(res)
    plot(res, tmp_path / "v.png")
    assert (tmp_path / "v.png").stat().st_size > 5000


def test_monitors_count_leaks_and_fluid_inside_bodies():
    scene = load_scene("cube-drop-2d", {"sph.dp": 0.1})
    run = build_run(scene)
    m0 = monitors(run, scene.tank_size, inside_bodies(scene, run))
    assert m0["leaked"] == 0 and m0["inside_body"] == 0 and m0["fluid_mass"] > 0
    fluid = np.flatnonzero(run.p.kind == 0)
    run.p.pos[0, fluid[0]] = -0.08             # through the left wall, beyond dp/2
    run.p.pos[:, fluid[1]] = [2.0, 2.25]        # inside the cube
    m1 = monitors(run, scene.tank_size, inside_bodies(scene, run))
    assert m1["leaked"] == 1 and m1["inside_body"] == 1
    assert m1["kinetic"] == 0.0 and m1["potential"] > 0
