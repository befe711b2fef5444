"""Replay and analysis of run logs: rotor re-runs, republishing on Zenoh, info/plot/export."""
import os
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest
import zenoh

import schemas
from services.cosim import transport
from services.logs.export import export_csv, export_vtk
from services.logs.info import info
from services.logs.plot import plot, time_histories
from services.cosim.launcher import launch
from services.logs.read import by_topic, records
from services.logs.replay import replay_rotor, republish

from conftest import check_png
from test_cosim import rotor_scene


@pytest.fixture(scope="module")
def rotor_log(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rotorlog")
    scene = rotor_scene(tmp, "cube-drop-2d", 0.5)
    res = launch(scene, {"sph.dp": 0.1, "time.end": 0.45}, out_dir=str(tmp), quiet=True)
    assert res.ok, res.message
    return res.log


def test_replay_with_the_same_model_reproduces_the_recorded_loads(rotor_log, tmp_path):
    res = replay_rotor(rotor_log, "constant-fraction", {"fraction": 0.5}, tmp_path / "same.mcap")
    assert res["identical_to_recorded"] is True and res["steps"] > 100
    recs, complete = records(tmp_path / "same.mcap")
    assert complete
    new = by_topic(recs, "/replay_rotor/loads")
    old = by_topic(recs, "/rotor/loads")  # the recorded ones are copied too
    assert [r.msg.force.z for r in new[:len(old)]] == [r.msg.force.z for r in old]


def test_replay_with_another_model_gives_other_loads(rotor_log, tmp_path):
    out = tmp_path / "mge.mcap"
    res = replay_rotor(rotor_log, "momentum-ground-effect", {"radius": 0.5, "fraction": 0.5}, out)
    assert res["identical_to_recorded"] is False
    recs, _ = records(out)
    new = np.array([r.msg.force.z for r in by_topic(recs, "/replay_rotor/loads")])
    old = np.array([r.msg.force.z for r in by_topic(recs, "/rotor/loads")])
    assert np.all(new[:len(old)] >= old) and np.any(new[:len(old)] > old)  # ground effect adds lift
    assert all(r.msg.source == "replay-rotor:momentum-ground-effect" for r in by_topic(recs, "/replay_rotor/loads"))


def test_ground_effect_sees_the_sph_surface_live_and_in_replay(tmp_path):
    """momentum-ground-effect over a cube dropping into water: the rotor's water level is the
    SPH free surface around the hub; a replay with the same model reproduces the loads exactly."""
    scene = rotor_scene(tmp_path, "cube-drop-2d", 0.5, "momentum-ground-effect",
                        "radius = 0.6\nhub = [0.0, 0.0, 0.5]\n")
    over = {"sph.dp": 0.1, "time.end": 0.45}
    res = launch(scene, over, out_dir=str(tmp_path), quiet=True)
    assert res.ok, res.message
    recs, _ = records(res.log)
    surf = [r.msg.level for r in by_topic(recs, "/sph/surface")]
    assert len(surf) == res.progress["steps"] and abs(np.median(surf) - 1.5) < 0.1
    lift = np.array([r.msg.force.z for r in by_topic(recs, "/rotor/loads")])
    assert lift[-1] > lift[0]  # more lift as the hub nears the water
    out = replay_rotor(res.log, "momentum-ground-effect", {"radius": 0.6, "fraction": 0.5},
                       tmp_path / "again.mcap")
    assert out["identical_to_recorded"] is True
    from services.scene import load_scene
    from services.assemble.run import build_run
    from sph_engine.solver import advance
    run = build_run(load_scene(scene, over))
    advance(run, 0.45)
    assert run.bodies[0].state.x[2] == pytest.approx(res.final_state.position.z, rel=1e-9)


def test_cli_replay_rotor_and_info_plot_export(rotor_log, tmp_path, saved_figures):
    env = dict(os.environ)
    r = subprocess.run([sys.executable, "-m", "services.cli", "replay", str(rotor_log), "--rotor",
                        "spool-down", "--param", "tau=0.2", "--param", "fraction=0.5", "--out",
                        str(tmp_path / "spool.mcap")], capture_output=True, text=True, env=env)
    assert r.returncode == 0 and "new loads identical: False" in r.stdout, r.stderr
    text = info(rotor_log)
    assert "ditch.v1.BodyState" in text and "cube-drop-2d-rotor" in text
    files = plot(rotor_log, tmp_path / "plots")
    assert {f.name for f in files} >= {"body_height.png", "vertical_acceleration.png", "forces.png"}
    # each time history draws the logged channel itself (7 x 3.5 in at 110 dpi), in its colour
    h = time_histories(records(rotor_log)[0])
    drawn = {f.name: saved_figures[str(f)] for f in files
             if [ax["xlabel"] for ax in saved_figures[str(f)]] == ["time [s]"]}
    assert set(drawn) >= {"body_height.png", "vertical_acceleration.png", "forces.png"}
    (height,) = drawn["body_height.png"]
    ((_, t, z, colour),) = height["lines"]
    assert np.array_equal(t, h["t"]) and np.array_equal(z, h["x"][:, 2]) and t.size > 100
    ((_, _, az, _),) = drawn["vertical_acceleration.png"][0]["lines"]
    assert np.array_equal(az, h["a"][:, 2])
    (forces,) = drawn["forces.png"]
    curves = {label: (x, y) for label, x, y, _ in forces["lines"]}
    assert set(curves) == {"fluid", "rotor"}
    assert np.array_equal(curves["rotor"][1], h["rotor_force"][:, 2] / 1e3)
    assert np.array_equal(curves["fluid"][1], h["sph_force"][:, 2] / 1e3)
    for name, axes in drawn.items():
        # a line's colour shows unless a line drawn after it covers it (pitch under roll in
        # this 2D run, both zero)
        visible = [c for ax in axes for k, (_, x, y, c) in enumerate(ax["lines"])
                   if x.size > 1 and not any(np.array_equal(y, later[2])
                                             for later in ax["lines"][k + 1:])]
        check_png(tmp_path / "plots" / name, 770, 385, visible)
    csvs = export_csv(rotor_log, tmp_path / "csv")
    assert {f.name for f in csvs} >= {"body_state.csv", "sph_loads.csv", "rotor_loads.csv"}
    vtks = export_vtk(rotor_log, tmp_path / "vtk")
    frames, index = vtks[:-1], vtks[-1]  # VTK XML frames, then the ParaView collection
    assert frames and index.name == "particles.pvd"
    mesh = meshio.read(frames[0])
    assert len(mesh.points) > 0 and {"pressure", "speed"} <= set(mesh.point_data)
    assert [d.get("file") for d in ET.parse(index).iter("DataSet")] == [f.name for f in frames]


@pytest.mark.slow
def test_replay_rate_one_follows_sim_time_and_delivers_everything(tmp_path):
    res = launch("floating-cube-2d", {"sph.dp": 1.0, "time.end": 10.0}, out_dir=str(tmp_path), quiet=True)
    assert res.ok, res.message
    port = transport.free_port()
    bus = zenoh.open(transport.config(listen=[transport.endpoint(port)], mode="router"))
    got = []
    sub = bus.declare_subscriber("ditch/replayed/body/state",
                                 lambda s: got.append((time.perf_counter(), bytes(s.payload.to_bytes()))))
    try:
        out = republish(res.log, rate=1.0, topics=["/body/state"], connect=transport.endpoint(port),
                        run_id="replayed", stream=open(os.devnull, "w"))
        time.sleep(0.5)
    finally:
        sub.undeclare()
        bus.close()
    n = res.progress["steps"] + 1
    assert out["published"] == n and len(got) == n
    sim = np.array([schemas.decode(schemas.BodyState, d).sim_time for _, d in got])
    wall = np.array([t for t, _ in got])
    assert np.array_equal(np.sort(sim), sim)
    span_sim, span_wall = sim[-1] - sim[0], wall[-1] - wall[0]
    assert span_sim > 9.9 and abs(span_wall / span_sim - 1) < 0.05
    assert np.abs((wall - wall[0]) - (sim - sim[0])).max() < 0.05 * span_sim
