"""Probes (sph_engine/probes.py, services/assemble/probes.py, the [probes] scene keys): the
interpolation against exact fields, gauges against a still level, body probes moving with
their body, section loads adding up to the body's loads, clear errors, and the log channels
through the co-simulation stack (plot and CSV)."""
import numpy as np
import pytest

from services.assemble.probes import ProbeSampler
from services.assemble.run import build_run
from services.scene import SceneError, load_scene, parse_scene
from sph_engine.kinds import FLUID
from sph_engine.probes import pressure_at, surface_at


def still_tank(dp=0.02, **extra):
    data = {"tank": {"size": [1.0, 0.8]}, "fluid": [{"min": [0, 0], "max": [1.0, 0.5]}],
            "sph": {"dp": dp}, "time": {"end": 0.01}}
    data.update(extra)
    return parse_scene(data, "t.toml")


def test_interpolation_reproduces_the_hydrostatic_start_and_a_constant_field():
    scene = still_tank()
    run = build_run(scene)
    p, o = run.p, run.opts
    z = np.array([0.05, 0.15, 0.25, 0.35, 0.45])
    pts = np.stack([np.full(5, 0.5), z])
    got = pressure_at(pts, p.pos, p.rho, p.mass, p.kind, o, run.b)
    exact = o.rho0 * 9.81 * (0.5 - z)
    np.testing.assert_allclose(got, exact, atol=0.002 * o.rho0 * 9.81 * 0.5)
    # Shepard normalisation: a uniform density reads its pressure exactly, even near a wall
    rho = np.full_like(p.rho, 1.001 * o.rho0)
    near_wall = np.array([[0.01, 0.5], [0.01, 0.25]])
    from sph_engine.eos import pressure_field
    np.testing.assert_allclose(pressure_at(near_wall, p.pos, rho, p.mass, p.kind, o, run.b),
                               pressure_field(rho[:1], o.rho0, run.b, o.gamma)[0], rtol=1e-12)
    # in the air: no fluid within the support reads zero
    assert pressure_at(np.array([[0.5], [0.75]]), p.pos, p.rho, p.mass, p.kind, o, run.b)[0] == 0.0


@pytest.mark.parametrize("dp", [0.04, 0.02, 0.01])
def test_gauges_read_the_still_level_within_dp_over_4(dp):
    scene = still_tank(dp)
    run = build_run(scene)
    p = run.p
    levels = surface_at(np.array([[0.1, 0.5, 0.93]]), p.pos, p.rho, p.mass, p.kind, run.opts)
    assert np.abs(levels - 0.5).max() < 0.25 * dp
    # a dry column (beyond the fluid) reads NaN
    dry = parse_scene({"tank": {"size": [1.0, 0.8]}, "fluid": [{"min": [0, 0], "max": [0.4, 0.5]}],
                       "sph": {"dp": dp}, "time": {"end": 0.01}}, "t.toml")
    r2 = build_run(dry)
    assert np.isnan(surface_at(np.array([[0.8]]), r2.p.pos, r2.p.rho, r2.p.mass, r2.p.kind, r2.opts))[0]


def test_a_gauge_follows_a_raised_surface():
    """Lift the top particles by s: the gauge rises by s."""
    scene = still_tank(0.02)
    run = build_run(scene)
    p = run.p
    fluid = p.kind == FLUID
    top = fluid & (p.pos[1] > 0.5 - 0.02) & (p.pos[0] > 0.4) & (p.pos[0] < 0.6)
    before = surface_at(np.array([[0.5]]), p.pos, p.rho, p.mass, p.kind, run.opts)[0]
    p.pos[1, top] += 0.005
    after = surface_at(np.array([[0.5]]), p.pos, p.rho, p.mass, p.kind, run.opts)[0]
    assert 0.001 < after - before < 0.006


def _floating_box_scene(**probes):
    return still_tank(0.02, body=[{"shape": "box", "size": [0.2, 0.1], "center": [0.5, 0.6],
                                   "density": 500.0}], probes=probes)


def test_body_probes_move_with_the_body_and_sample_outside_its_skin():
    scene = _floating_box_scene(pressure=[{"name": "bottom", "body": 0, "position": [0.0, -0.05]}])
    run = build_run(scene)
    s = ProbeSampler(scene, run)
    np.testing.assert_allclose(s.points(run)[:, 0], [0.5, 0.55 - 0.02])  # one dp below the skin
    link = run.bodies[0]
    link.state = link.state._replace(x=link.state.x + np.array([0.1, 0.0, -0.2]))
    np.testing.assert_allclose(s.points(run)[:, 0], [0.6, 0.35 - 0.02])


def test_sections_covering_the_body_add_up_to_its_loads():
    scene = _floating_box_scene(section=[
        {"name": "left", "body": 0, "axis": "x", "min": -0.2, "max": 0.0},
        {"name": "right", "body": 0, "axis": "x", "min": 0.0, "max": 0.2}])
    scene = parse_scene({"tank": {"size": [1.0, 0.8]}, "fluid": [{"min": [0, 0], "max": [1.0, 0.5]}],
                         "sph": {"dp": 0.02}, "time": {"end": 0.01},
                         "body": [{"shape": "box", "size": [0.2, 0.1], "center": [0.5, 0.52],
                                   "density": 500.0}],
                         "probes": {"section": [s.__dict__ for s in scene.probes.sections]}}, "t.toml")
    from sph_engine.solver import advance
    run = build_run(scene)
    advance(run, 0.005)
    s = ProbeSampler(scene, run).sample(run)
    f_total = run.bodies[0].history[-1][4]
    np.testing.assert_allclose(s.section_force.sum(axis=0), f_total[[0, 2]], rtol=1e-12, atol=1e-9)
    assert abs(f_total[2]) > 1.0  # the box sits in the water: the test has a load to split
    # the box is symmetric: its halves carry the same vertical load
    assert s.section_force[0, 1] == pytest.approx(s.section_force[1, 1], rel=0.05)


@pytest.mark.parametrize("probes,key,text", [
    ({"pressure": [{"position": [1.5, 0.2]}]}, r"probes\.pressure\[0\]\.position", "outside the tank"),
    ({"pressure": [{"position": [0.5, -0.1]}]}, r"probes\.pressure\[0\]\.position", "outside the tank"),
    ({"pressure": [{"position": [0.5]}]}, r"probes\.pressure\[0\]\.position", "expected 2 entries"),
    ({"pressure": [{"position": [0.5, 0.2], "body": 3}]}, r"probes\.pressure\[0\]\.body", "index"),
    ({"pressure": [{"position": [0.5, 0.2], "offset": 0.01}]}, r"probes\.pressure\[0\]\.offset",
     "only for a probe on a body"),
    ({"pressure": [{"name": "a", "position": [0.5, 0.2]}, {"name": "a", "position": [0.6, 0.2]}]},
     r"probes\.pressure\[1\]\.name", "already"),
    ({"gauge": [{"position": [2.0]}]}, r"probes\.gauge\[0\]\.position", "outside the tank"),
    ({"gauge": [{"position": [0.01]}]}, r"probes\.gauge\[0\]\.position", "kernel support"),
    ({"section": [{"body": 0, "axis": "x", "min": 0.3, "max": 0.5}]}, r"probes\.section\[0\]",
     "misses body 0"),
    ({"gauge": [{"position": [0.5, 0.5]}]}, r"probes\.gauge\[0\]\.position", "expected 1 entries"),
    ({"section": [{"body": 0, "axis": "x", "min": 0.2, "max": 0.1}]}, r"probes\.section\[0\]", "below"),
    ({"section": [{"body": 0, "axis": "q", "min": 0.0, "max": 0.1}]}, r"probes\.section\[0\]\.axis",
     "not one of"),
    ({"every": 0}, r"probes\.every", "whole number"),
    ({"speed": []}, r"probes\.speed", "unknown key"),
])
def test_bad_probe_input_is_named(probes, key, text):
    with pytest.raises(SceneError, match=rf"{key}: .*{text}"):
        _floating_box_scene(**probes)


def test_a_probe_on_a_body_needs_a_body():
    with pytest.raises(SceneError, match=r"probes\.pressure\[0\]\.body: the scene has no \[\[body\]\]"):
        still_tank(probes={"pressure": [{"position": [0.5, 0.2], "body": 0}]})


def test_a_body_probe_off_the_skin_is_refused():
    with pytest.raises(SceneError, match=r"probes\.pressure\[0\]\.position: .* from the surface of body 0"):
        _floating_box_scene(pressure=[{"body": 0, "position": [0.0, 0.0]}])


def test_probe_channels_go_through_the_stack_to_plot_and_csv(tmp_path, saved_figures):
    import csv
    from services.cosim.launcher import launch
    from services.logs.export import export_csv
    from services.logs.plot import plot
    from services.logs.read import probe_table, records
    scene = tmp_path / "probed.toml"
    scene.write_text("""
[tank]
size = [1.0, 0.8]
[[fluid]]
min = [0.0, 0.0]
max = [1.0, 0.5]
[[body]]
shape = "box"
size = [0.2, 0.1]
center = [0.5, 0.58]
density = 500.0
velocity = [0.0, -0.5]
[sph]
dp = 0.04
[time]
end = 0.05
output_every = 0.025
[probes]
every = 2
pressure = [{ name = "deep", position = [0.3, 0.1] }, { name = "keel", body = 0, position = [0.0, -0.05] }]
gauge = [{ name = "g", position = [0.2] }]
section = [{ name = "left", body = 0, axis = "x", min = -0.1, max = 0.0 },
           { name = "right", body = 0, axis = "x", min = 0.0, max = 0.1 }]
""")
    res = launch(str(scene), out_dir=str(tmp_path), quiet=True)
    assert res.ok, res.message
    recs, complete = records(res.log)
    assert complete
    t, steps, names, cols = probe_table(recs, "/sph/pressure_probes")
    assert names == ["deep", "keel"] and np.all(np.diff(steps) == 2)
    assert cols["pressure"][0, 0] == pytest.approx(1000 * 9.81 * 0.4, rel=0.01)  # t = 0: still
    _, _, gnames, g = probe_table(recs, "/sph/wave_gauges")
    assert gnames == ["g"] and abs(g["level"][0, 0] - 0.5) < 0.01
    # sections are stamped like the loads: left + right = the fluid force of that step
    st, sst, _, sec = probe_table(recs, "/sph/section_loads")
    loads = {r.msg.step: (r.msg.sim_time, r.msg.force.z) for r in recs if r.topic.endswith("/sph/loads")}
    assert sst[0] == 1  # none before the first step: the first is step 1's loads (sampled at 2)
    for k, t_k, s in zip(sst, st, sec["force"]):
        assert t_k == loads[int(k)][0]  # the same stamp, bit for bit
        assert s[:, 2].sum() == pytest.approx(loads[int(k)][1], rel=1e-9, abs=1e-9)
    files = {p.name for p in export_csv(res.log, tmp_path / "csv")}
    assert {"pressure_probes.csv", "wave_gauges.csv", "section_loads.csv"} <= files
    with open(tmp_path / "csv" / "pressure_probes.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["step", "t_s", "deep_pressure_Pa", "keel_pressure_Pa"]
    assert len(rows) - 1 == len(t)
    drawn = {p.name for p in plot(res.log, tmp_path / "plots")}
    assert {"pressure_probes.png", "wave_gauges.png", "section_loads.png"} <= drawn
    fig = saved_figures[str(tmp_path / "plots" / "pressure_probes.png")][0]
    assert [ln[0] for ln in fig["lines"]] == ["deep", "keel"]
    np.testing.assert_allclose(fig["lines"][0][2], cols["pressure"][:, 0] / 1e3)


def test_a_scene_without_probes_has_no_probe_channels():
    scene = load_scene("cube-drop-2d")
    assert not scene.probes
