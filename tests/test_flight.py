"""Flight dynamics in the loop: fuselage aerodynamics, the flight controller (signs, hold, trim,
freeze at contact), the contact-triggered spool-down, the scene's errors, and the stack equal to
in-process with all of it on."""
import math

import numpy as np
import pytest

from rigid_body import quaternion as quat
from rigid_body.aero import fuselage_loads
from rotor.controller import attitude
from services.scene import SceneError, load_scene, parse_scene
from services.validation.flight import BOUNDS, fly, hold_errors

RHO = 1.225


def q_pitch(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return quat.from_matrix(np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]))


def test_fuselage_drag_is_quadratic_against_the_airspeed_and_acts_at_its_centre():
    q = np.array([1.0, 0, 0, 0])
    f, m = fuselage_loads([0, 0, 0], q, [3.0, 0, 0], [0, 0, 0], drag_area=[0.2, 0.5, 0.7])
    assert np.allclose(f, [-0.5 * RHO * 9.0 * 0.2, 0, 0], rtol=1e-12) and not np.any(m)
    f, _ = fuselage_loads([0, 0, 0], q, [3.0, 0, -4.0], [0, 0, 0], drag_area=[0.2, 0.5, 0.7])
    assert np.allclose(f, 0.5 * RHO * 5.0 * np.array([-0.2 * 3, 0, 0.7 * 4]), rtol=1e-12)
    # a tail wind of the body's speed: no air speed, no load
    f, _ = fuselage_loads([0, 0, 0], q, [3.0, 0, 0], [0, 0, 0], drag_area=[0.2, 0.5, 0.7], wind=[3.0, 0, 0])
    assert not np.any(f)
    # at a centre 0.4 m behind and 0.1 m above the CG, the drag makes r x F
    f, m = fuselage_loads([0, 0, 0], q, [3.0, 0, 0], [0, 0, 0], drag_area=[0.2, 0, 0], center=[-0.4, 0, 0.1])
    assert np.allclose(m, np.cross([-0.4, 0, 0.1], f), rtol=1e-12) and m[1] < 0


def test_fuselage_lift_is_normal_to_the_path_and_up_at_positive_incidence():
    # flying +x and descending: the path is below the nose, alpha = atan(1/4) > 0
    f, _ = fuselage_loads([0, 0, 0], [1.0, 0, 0, 0], [4.0, 0, -1.0], [0, 0, 0], drag_area=[0, 0, 0],
                          lift_slope_area=0.3)
    alpha = math.atan2(1.0, 4.0)  # C_L = C_L,alpha sin(alpha) cos(alpha)
    assert np.linalg.norm(f) == pytest.approx(0.5 * RHO * 17.0 * 0.3 * math.sin(alpha) * math.cos(alpha), rel=1e-12)
    assert f[2] > 0 and abs(f @ [4.0, 0, -1.0]) < 1e-12
    # the same with the nose along -x (forward = -x): the same lift
    g, _ = fuselage_loads([0, 0, 0], [1.0, 0, 0, 0], [-4.0, 0, -1.0], [0, 0, 0], drag_area=[0, 0, 0],
                          lift_slope_area=0.3, forward=[-1, 0, 0])
    assert np.allclose(g, [-f[0], 0, f[2]], rtol=1e-12)
    # edge-on (a vertical descent) and tail first: no lift along the nose, no flip of sign
    f, _ = fuselage_loads([0, 0, 0], [1.0, 0, 0, 0], [0, 0, -2.0], [0, 0, 0], drag_area=[0, 0, 0],
                          lift_slope_area=0.3)
    assert np.linalg.norm(f) < 1e-12
    up, _ = fuselage_loads([0, 0, 0], [1.0, 0, 0, 0], [-4.0, 0, 1e-9], [0, 0, 0], drag_area=[0, 0, 0],
                           lift_slope_area=0.3)
    down, _ = fuselage_loads([0, 0, 0], [1.0, 0, 0, 0], [-4.0, 0, -1e-9], [0, 0, 0], drag_area=[0, 0, 0],
                             lift_slope_area=0.3)
    assert np.linalg.norm(up) < 1e-6 and np.linalg.norm(down) < 1e-6


def test_attitude_signs_nose_up_and_right_wing_down():
    pitch, roll, _, _ = attitude(q_pitch(-5.0), [0, 0, 0])  # about +y by -5: the +x nose rises
    assert math.degrees(pitch) == pytest.approx(5.0, rel=1e-12) and abs(roll) < 1e-12
    pitch, _, _, _ = attitude(q_pitch(5.0), [0, 0, 0], forward=(-1, 0, 0))
    assert math.degrees(pitch) == pytest.approx(5.0, rel=1e-12)
    c, s = math.cos(0.1), math.sin(0.1)  # about +x by 0.1: the right (-y) wing goes down
    _, roll, q_rate, p_rate = attitude(quat.from_matrix(np.array([[1, 0, 0], [0, c, -s], [0, s, c]])),
                                       [0.3, 0, 0])
    assert roll == pytest.approx(0.1, rel=1e-12) and p_rate == pytest.approx(0.3) and abs(q_rate) < 1e-12


def test_the_approach_is_trimmed_and_held_in_the_air():
    scene = load_scene("heli-ditch-forward")
    ts, states, reports = fly(scene, 1.5)
    e = hold_errors(scene, ts, states)
    assert all(e[k] <= b for k, b in BOUNDS.items()), e
    # trimmed: the first step's vertical acceleration is already ~0
    assert abs(states[1].v[2] - states[0].v[2]) < 1e-4
    assert reports[0]["collective"] != 0.0 and not reports[-1]["in_contact"]


def test_the_controller_flies_to_a_new_pitch_the_right_way():
    scene = load_scene("heli-ditch-forward", {"controller.pitch": 8.0})
    ts, states, _ = fly(scene, 2.0)
    e = hold_errors(scene, ts, states, window=0.3)
    assert e["targets"][0] == pytest.approx(8.0) and e["pitch_deg"] < 0.5, e


@pytest.mark.parametrize("mode", ["hold-attitude", "freeze"])
def test_contact_holds_the_collective_and_starts_the_spool_down(mode):
    from services.assemble.rotor import contact_points
    scene = load_scene("heli-ditch-forward", {"controller.after_contact": mode})
    # the water at 0.8 m; contact: the first state whose lowest mesh vertex is at that level
    # (near t = (1.16 - 0.15 - 0.8) / 0.474 = 0.44 s; the ground effect slows the descent)
    pts = contact_points(scene.bodies[0].shape)
    ts, states, reports = fly(scene, 0.9, level=0.8)
    k = next(i for i, r in enumerate(reports) if r["in_contact"])
    lowest = [float((s.x[2] + (quat.to_matrix(s.q) @ pts)[2]).min()) for s in states]
    assert lowest[k] <= 0.8 < lowest[k - 1] and 0.4 < ts[k] < 0.5
    assert len({r["collective"] for r in reports[k:]}) == 1  # the collective holds
    lat = {r["cyclic_lat"] for r in reports[k:]}
    assert (len(lat) == 1) == (mode == "freeze")
    assert reports[k - 1]["omega"] == 85.4
    tau = 0.3
    for r, t in zip(reports[k:], ts[k:]):
        assert r["omega"] == pytest.approx(85.4 / (1 + (t - ts[k]) / tau), rel=1e-12)
    assert reports[-1]["thrust"] < 0.6 * reports[k]["thrust"]
    # the tail rotor stops with the engine; a frozen lateral cyclic (trimmed against its side
    # force) then rolls the fuselage over, the attitude hold keeps it near level
    s = states[-1]
    roll = math.degrees(attitude(s.q, quat.to_matrix(s.q) @ s.omega, (-1, 0, 0))[1])
    assert (abs(roll) > 20.0) if mode == "freeze" else (abs(roll) < 5.0)


def scene_with(**tables):
    base = {"tank": {"size": [2.0, 1.0, 1.0]}, "fluid": [{"min": [0, 0, 0], "max": [2, 1, 0.4]}],
            "sph": {"dp": 0.1}, "body": [{"size": [0.4, 0.2, 0.2], "center": [1, 0.5, 0.8], "density": 500}]}
    return base | tables


@pytest.mark.parametrize("tables, match", [
    ({"controller": {}}, "controller: a flight controller flies the rotor"),
    ({"rotor": {}, "controller": {}}, "rotor model 'constant-fraction' takes no controls"),
    ({"rotor": {"model": "shaft-rotor", "radius": 0.5, "omega": 80}, "controller": {"kp_pitch": -1}},
     "gain kp_pitch must be >= 0"),
    ({"rotor": {"model": "shaft-rotor", "radius": 0.5, "omega": 80}, "controller": {"gain": 1}},
     "unknown parameter"),
    ({"rotor": {"model": "shaft-rotor", "radius": 0.5, "omega": 80}, "controller": {"trim": "yes"}},
     "trim must be true or false"),
    ({"rotor": {"model": "shaft-rotor", "radius": 0.5, "omega": 80}, "controller": {"after_contact": "land"}},
     "after_contact must be"),
    ({"airframe": {}}, "airframe.drag_area: missing"),
    ({"airframe": {"drag_area": [0.1, -0.1, 0]}}, "airframe.drag_area: must not be negative"),
    ({"airframe": {"drag_area": [0.1, 0, 0], "forward": [1, 0, 1]}}, "must be perpendicular"),
    ({"airframe": {"drag_area": [0.1, 0, 0], "rho_air": 0}}, "airframe.rho_air: must be positive"),
    ({"airframe": {"drag_area": [0.1, 0, 0], "flaps": 1}}, "unknown key"),
])
def test_bad_flight_tables_are_named(tables, match):
    with pytest.raises(SceneError, match=match):
        parse_scene(scene_with(**tables), "t")


def test_one_nose_for_rotor_airframe_and_controller():
    rot = {"model": "shaft-rotor", "radius": 0.5, "omega": 80}
    scene = parse_scene(scene_with(rotor=rot, airframe={"drag_area": [0.1, 0, 0], "forward": [-2, 0, 0]},
                                   controller={"trim": False}), "t")
    assert scene.rotor.param_dict["forward"] == (-1.0, 0.0, 0.0)
    assert scene.controller.param_dict["forward"] == (-1.0, 0.0, 0.0)
    assert scene.airframe.forward == (-1.0, 0.0, 0.0)
    with pytest.raises(SceneError, match="controller.forward: .* differs from airframe.forward"):
        parse_scene(scene_with(rotor=rot, airframe={"drag_area": [0.1, 0, 0], "forward": [-1, 0, 0]},
                               controller={"forward": [1, 0, 0]}), "t")
    with pytest.raises(SceneError, match="must be perpendicular"):
        parse_scene(scene_with(rotor=rot, controller={"up": [1, 0, 0]}), "t")
    with pytest.raises(SceneError, match="controller: forward must be a non-zero 3-vector"):
        parse_scene(scene_with(rotor=rot, controller={"forward": 1}), "t")


def test_airframe_needs_a_3d_body():
    with pytest.raises(SceneError, match="need a 3D scene"):
        parse_scene({"tank": {"size": [2.0, 1.0]}, "fluid": [{"min": [0, 0], "max": [2, 0.4]}],
                     "sph": {"dp": 0.1}, "body": [{"size": [0.4, 0.2], "center": [1, 0.8], "density": 500}],
                     "airframe": {"drag_area": [0.1, 0, 0]}}, "t")


def test_flight_scene_round_trips_through_its_written_toml():
    from services.scene.write import scene_to_dict
    scene = load_scene("heli-ditch-forward")
    again = parse_scene(scene_to_dict(scene), scene.source)
    assert again.controller == scene.controller and again.airframe == scene.airframe
    assert again.rotor == scene.rotor


def test_stack_equals_in_process_with_rotor_controller_and_airframe(tmp_path):
    """The fuselage starts 0.2 m above the water and flies into it: the water's force (of the
    step before) tells the contact in the rotor process as in-process, the controller freezes
    and the spool-down starts; pose and rates agree."""
    from pathlib import Path
    from services.assemble.run import build_run
    from services.cosim.launcher import launch
    from sph_engine.solver import advance
    root = Path(__file__).parents[1] / "services/scene"
    text = (root / "scenes/heli-ditch-forward.toml").read_text()
    text = text.replace("center = [4.7, 0.5, 1.16]", "center = [4.7, 0.5, 0.75]")
    text = text.replace('"../meshes/generic_fuselage.stl"', f'"{root / "meshes/generic_fuselage.stl"}"')
    scene = tmp_path / "low.toml"
    scene.write_text(text)
    over = {"sph.dp": 0.1, "time.end": 0.25}
    run = build_run(load_scene(str(scene), over))
    advance(run, 0.25)
    ref = run.bodies[0].state
    res = launch(str(scene), over, out_dir=str(tmp_path), quiet=True)
    assert res.ok, res.message
    assert res.components == ["recorder", "sph", "body", "rotor"]
    s = res.final_state
    assert s.step == run.step
    q = [s.orientation.w, s.orientation.x, s.orientation.y, s.orientation.z]
    w = quat.to_matrix(ref.q) @ ref.omega
    assert np.allclose([s.position.x, s.position.y, s.position.z], ref.x, rtol=1e-9, atol=0)
    assert np.allclose([s.velocity.x, s.velocity.y, s.velocity.z], ref.v, rtol=1e-9, atol=1e-12)
    assert np.allclose(q, ref.q, rtol=0, atol=1e-12)
    assert np.allclose([s.angular_velocity.x, s.angular_velocity.y, s.angular_velocity.z], w,
                       rtol=1e-9, atol=1e-12)
    # the rotor's state is logged every step, and `ditch plot` draws the flight from it
    from services.logs.plot import plot
    from services.logs.read import by_topic, records
    recs, _ = records(res.log)
    rs = by_topic(recs, "/rotor/state")
    assert [r.msg.step for r in rs] == list(range(run.step))
    k = next(i for i, r in enumerate(rs) if r.msg.in_contact)  # the first step after the water's push
    assert 0 < k < len(rs) - 10 and run.bodies[0].rotor.flight.contact_time == rs[k].msg.sim_time
    sph = by_topic(recs, "/sph/loads")
    w = 6.0 * 9.81
    assert all(np.linalg.norm([m.msg.force.x, m.msg.force.y, m.msg.force.z]) <= 0.01 * w for m in sph[:k - 1])
    omega = [r.msg.omega for r in rs]
    assert omega[k - 1] == 85.4 and all(b < a for a, b in zip(omega[k:], omega[k + 1:]))  # spooling down
    files = plot(res.log, tmp_path / "plots")
    assert any(f.name == "flight.png" for f in files)
    # and the hold before the contact, from the log (python -m services.logs.flight)
    from services.logs.flight import approach_from_log
    a = approach_from_log(res.log, window=0.05)
    assert a["contact_time"] == rs[k].msg.sim_time and a["window"][1] == pytest.approx(a["contact_time"])
    assert a["descent_mps"] < 0.05 and a["pitch_deg"] < 0.5


def test_flight_state_saves_and_restores_for_resume():
    """The rotor service's checkpoint of a controlled rotor (model + controller + contact) gives
    the same loads after a restore, through the contact."""
    import json
    from services.assemble.bodies import rigid_body_of
    from services.assemble.checkpoint import _encode
    from services.assemble.rotor import rotor_of
    scene = load_scene("heli-ditch-forward")
    body, state = rigid_body_of(scene.bodies[0], 3)
    a = rotor_of(scene, body)
    states = []
    for k in range(60):  # a prescribed fall of 1 m/s: the lowest point meets 0.65 m near k = 36
        states.append(state._replace(x=state.x - np.array([0.0, 0.0, 0.01 * k])))
    for k in range(30):
        a(0.01 * k, states[k], 0.65)
    saved = json.loads(json.dumps(a.model.save_state(), default=_encode))
    rest = [a(0.01 * k, states[k], 0.65) for k in range(30, 60)]
    b = rotor_of(scene, body)
    b.model.restore_state(saved)
    again = [b(0.01 * k, states[k], 0.65) for k in range(30, 60)]
    assert all(np.array_equal(f1, f2) and np.array_equal(m1, m2) for (f1, m1), (f2, m2) in zip(rest, again))
    assert a.flight.contact_time > 0.3 and b.flight.contact_time == a.flight.contact_time  # after the save
