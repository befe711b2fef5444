"""The shaft-frame rotor: momentum theory in hover, climb, windmill and forward flight (Glauert)
against closed forms, the thrust at the hub and its moment r x F, the torque reaction and the
tail rotor, cyclic and blowback tilts, the ground effect with forward speed, spool-down, and
the errors of its parameters."""
import math

import numpy as np
import pytest

from rigid_body import quaternion as quat
from rigid_body.dynamics import initial_state
from rotor import Environment, RotorModelError, make_model, spool_factor
from rotor import momentum
from services.scene import parse_scene

W = 6.0 * 9.81
FAR = 1e6  # hub height [m]: out of ground effect
BASE = {"radius": 0.8, "omega": 66.0}


def state(v=(0.0, 0.0, 0.0), pitch_deg=0.0, omega=(0.0, 0.0, 0.0)):
    q = quat.from_matrix(_rot_y(math.radians(pitch_deg)))
    return initial_state([0.0, 0.0, 1.0], v=v, q=q, omega=omega)


def _rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rotor(**params):
    return make_model("shaft-rotor", BASE | params)


def env(hub=(0.0, 0.0, 0.0), z=FAR):
    return Environment(hub_height=z, weight=W, hub=hub)


def test_hover_thrust_is_the_trimmed_fraction_and_the_induced_velocity_momentum_theorys():
    for fraction in (2 / 3, 1.0, 0.3):
        out = rotor(fraction=fraction).evaluate(0.0, state(), env())
        assert out["thrust"] == pytest.approx(fraction * W, rel=1e-9)
        v_i = out["lam_i"] * 66.0 * 0.8
        assert v_i == pytest.approx(math.sqrt(out["thrust"] / (2 * 1.225 * math.pi * 0.8 ** 2)), rel=1e-9)
        assert np.allclose(out["force"], [0.0, 0.0, out["thrust"]], atol=1e-12)
        assert not out["vortex_ring"]


@pytest.mark.parametrize("mu", [0.0, 0.01, 0.05, 0.1, 0.2, 0.35])
def test_glauert_inflow_in_level_flight_is_the_quartics_root(mu):
    """alpha = 0: lambda_i^4 + mu^2 lambda_i^2 = lambda_h^4 (Leishman eq. 2.138)."""
    ct = 0.006
    lh = math.sqrt(ct / 2)
    exact = math.sqrt((-mu ** 2 + math.sqrt(mu ** 4 + 4 * lh ** 4)) / 2)
    assert momentum.induced_inflow(ct, mu, 0.0) == pytest.approx(exact, rel=1e-10)
    if mu >= 0.2:  # high speed: lambda_i -> C_T / (2 mu)
        assert momentum.induced_inflow(ct, mu, 0.0) == pytest.approx(ct / (2 * mu), rel=0.01)


@pytest.mark.parametrize("ratio", [0.5, 1.0, 3.0])
def test_axial_climb_and_windmill_branches_of_momentum_theory(ratio):
    ct = 0.006
    lh = math.sqrt(ct / 2)
    lc = ratio * lh  # climb: lambda_i = -lc/2 + sqrt((lc/2)^2 + lh^2)
    assert momentum.induced_inflow(ct, 0.0, lc) == pytest.approx(-lc / 2 + math.sqrt(lc ** 2 / 4 + lh ** 2), rel=1e-10)
    lc = -(2.0 + ratio) * lh  # descent faster than 2 v_h: the windmill-brake state
    assert momentum.induced_inflow(ct, 0.0, lc) == pytest.approx(-lc / 2 - math.sqrt(lc ** 2 / 4 - lh ** 2), rel=1e-9)
    assert momentum.vortex_ring(-lh, 0.0, ct) and not momentum.vortex_ring(-3 * lh, 0.0, ct)


def test_blade_element_and_inflow_are_solved_together():
    for mu, lc in ((0.0, 0.0), (0.1, 0.01), (0.25, -0.02), (0.05, 0.03)):
        lam, ct = momentum.trimmed_inflow(0.2, -0.14, mu, lc, 0.08, 5.73)
        assert ct == pytest.approx(momentum.thrust_coefficient(0.2, -0.14, mu, lam, 0.08, 5.73), rel=1e-12)
        assert lam - lc == pytest.approx(ct / (2 * math.hypot(mu, lam)), rel=1e-9)
    # a climb at fixed collective unloads the rotor; forward flight (translational lift) loads it
    ct0 = momentum.trimmed_inflow(0.2, -0.14, 0.0, 0.0, 0.08, 5.73)[1]
    assert momentum.trimmed_inflow(0.2, -0.14, 0.0, 0.02, 0.08, 5.73)[1] < ct0
    assert momentum.trimmed_inflow(0.2, -0.14, 0.1, 0.0, 0.08, 5.73)[1] > ct0


@pytest.mark.parametrize("pitch", [-10.0, 0.0, 15.0])
def test_thrust_acts_along_the_pitched_shaft_at_the_hub_with_moment_r_cross_f(pitch):
    """A hub ahead of the CG (0.1 m, body +x = the nose) and above it (0.3 m): the force lies
    along the body's up axis, and the moment about the CG is r_hub x F, whose pitching part is
    -a T (nose-up, about -y) for a hub a ahead of the CG, whatever the pitch."""
    hub = np.array([0.1, 0.0, 0.3])
    out = rotor().evaluate(0.0, state(pitch_deg=pitch), env(hub))
    r = _rot_y(math.radians(pitch))
    t = out["thrust"]
    assert np.allclose(out["force"], t * r[:, 2], rtol=0, atol=1e-9 * t)
    assert np.allclose(out["moment"], np.cross(r @ hub, out["force"]), rtol=0, atol=1e-9 * t)
    assert out["moment"][1] == pytest.approx(-0.1 * t, rel=1e-9)
    assert out["thrust"] == pytest.approx(2 / 3 * W, rel=1e-6)  # still air: the same thrust


def test_torque_reaction_about_the_shaft_and_the_tail_rotor_that_cancels_it():
    s = state(pitch_deg=5.0)
    shaft = _rot_y(math.radians(5.0))[:, 2]
    ideal = rotor().evaluate(0.0, s, env())
    assert abs(ideal["moment"] @ shaft) < 1e-12 and ideal["torque"] > 0
    for rotation, sense in (("ccw", 1.0), ("cw", -1.0)):
        free = rotor(anti_torque="none", rotation=rotation).evaluate(0.0, s, env())
        assert free["moment"] @ shaft == pytest.approx(-sense * free["torque"], rel=1e-12)
        assert free["power"] == pytest.approx(free["torque"] * 66.0, rel=1e-12)
    tail = np.array([-1.2, 0.0, 0.1])
    tr = rotor(anti_torque="tail-rotor", tail_rotor=list(tail)).evaluate(0.0, s, env())
    assert abs(tr["moment"] @ shaft) < 1e-9 * tr["torque"]
    f_tail = tr["force"] - tr["thrust"] * tr["disk"]
    r = _rot_y(math.radians(5.0)) @ tail
    assert abs(f_tail @ shaft) < 1e-12 and abs(f_tail @ r) < 1e-12  # sideways
    assert np.linalg.norm(f_tail) == pytest.approx(tr["torque"] / np.linalg.norm(np.cross(shaft, r)), rel=1e-12)


def test_torque_is_induced_plus_profile_power():
    out = rotor().evaluate(0.0, state(), env())
    ct, lam = out["ct"], out["lam"]
    cq = ct * lam + 0.08 * 0.008 / 8
    assert out["torque"] == pytest.approx(1.225 * math.pi * 0.8 ** 2 * (66.0 * 0.8) ** 2 * 0.8 * cq, rel=1e-12)


def test_cyclic_tilts_the_thrust_and_forward_speed_blows_the_disk_back():
    out = rotor(cyclic_long=5.0).evaluate(0.0, state(), env())
    assert out["disk"] @ [1, 0, 0] == pytest.approx(math.sin(math.radians(5.0)), rel=1e-12)
    out = rotor(cyclic_lat=3.0).evaluate(0.0, state(), env())  # right of x-forward, z-up is -y
    assert out["disk"] @ [0, -1, 0] == pytest.approx(math.sin(math.radians(3.0)), rel=1e-12)
    tilted = rotor(shaft_tilt=4.0).evaluate(0.0, state(), env())
    assert tilted["disk"] @ [1, 0, 0] == pytest.approx(math.sin(math.radians(4.0)), rel=1e-12)
    nose = rotor(forward=[-1, 0, 0], cyclic_long=5.0).evaluate(0.0, state(), env())
    assert nose["disk"] @ [-1, 0, 0] == pytest.approx(math.sin(math.radians(5.0)), rel=1e-12)
    fast = rotor().evaluate(0.0, state(v=(5.0, 0.0, 0.0)), env())  # flying nose-first
    a1 = momentum.blowback(fast["theta0"], math.radians(-8.0), fast["lam"], fast["mu"])
    assert a1 > 0 and fast["disk"] @ [1, 0, 0] == pytest.approx(-math.sin(a1), rel=1e-6)
    assert fast["mu"] == pytest.approx(5.0 * math.cos(a1) / (66.0 * 0.8), rel=1e-6)
    # the disk leans back, its underside to the wind: air comes up through it, lambda_c < 0
    assert fast["lam"] - fast["lam_i"] == pytest.approx(-5.0 * math.sin(a1) / (66.0 * 0.8), rel=1e-6)


def test_ground_effect_cheeseman_bennett_fades_with_forward_speed():
    m = rotor(collective=12.0)
    oge = m.evaluate(0.0, state(), env(z=FAR))
    ige = m.evaluate(0.0, state(), env(z=0.8))  # z/R = 1
    assert ige["k_ground"] == pytest.approx(1 - 1 / 16, rel=1e-9)
    assert ige["lam_i"] == pytest.approx(ige["k_ground"] * ige["ct"] / (2 * ige["lam"]), rel=1e-9)
    assert ige["thrust"] > oge["thrust"]
    fast = m.evaluate(0.0, state(v=(8.0, 0.0, 0.0)), env(z=0.8))
    ratio = fast["mu"] / fast["lam_i"]
    assert fast["k_ground"] == pytest.approx(1 - (1 / 16) / (1 + ratio ** 2), rel=1e-9)
    assert 1 - fast["k_ground"] < 0.25 * (1 - ige["k_ground"])
    assert m.evaluate(0.0, state(), env(z=0.05))["k_ground"] == pytest.approx(1 - (1 / 2) ** 2, rel=1e-12)


def test_spool_down_slows_the_rotor_and_the_hover_thrust_falls_as_omega_squared():
    m = rotor(collective=12.0, tau=0.5, t_start=0.2)
    t0 = m.evaluate(0.0, state(), env())["thrust"]
    for t in (0.2, 0.45, 0.7, 1.5):
        out = m.evaluate(t, state(), env())
        assert out["omega"] == pytest.approx(66.0 / (1 + (t - 0.2) / 0.5), rel=1e-12)
        assert out["thrust"] == pytest.approx(t0 * spool_factor(t - 0.2, 0.5, "quadratic"), rel=1e-9)
    stopped = rotor(tau=0.5, torque="constant").evaluate(0.6, state(), env())
    assert stopped["thrust"] == 0.0 and not np.any(stopped["moment"])


def test_rotation_of_the_body_moves_the_hub():
    """A body pitching at q rad/s moves a hub ahead of the CG up or down: the inflow sees it."""
    hub = (0.5, 0.0, 0.0)
    m = rotor(collective=12.0)
    still = m.evaluate(0.0, state(), env(hub))
    # omega about body +y (nose-down) drives the hub ahead of the CG down: the rotor "descends"
    down = m.evaluate(0.0, state(omega=(0.0, 1.0, 0.0)), env(hub))
    assert down["lam"] - down["lam_i"] == pytest.approx(-0.5 / (66.0 * 0.8), rel=1e-9)
    assert down["thrust"] > still["thrust"]


@pytest.mark.parametrize("params, match", [
    ({}, "radius is required"),
    ({"radius": 0.8}, "omega is required"),
    (BASE | {"collective": 10.0, "fraction": 0.5}, "collective or fraction, not both"),
    (BASE | {"anti_torque": "tail-rotor"}, "go together"),
    (BASE | {"tail_rotor": [1, 0, 0]}, "go together"),
    (BASE | {"rotation": "left"}, "rotation must be"),
    (BASE | {"forward": [0, 0, 2]}, "must not be parallel"),
    (BASE | {"up": [0, 0, 0]}, "non-zero 3-vector"),
    (BASE | {"cyclic_long": 40.0}, "cyclic_long must be within"),
    (BASE | {"shaft_tilt": "5"}, "shaft_tilt must be a number"),
    (BASE | {"torque": "constant"}, "give tau as well"),
    (BASE | {"z_min_over_R": 0.2}, "above 0.25"),
    (BASE | {"blades": 4}, "unknown parameter"),
])
def test_bad_parameters_are_named(params, match):
    with pytest.raises(RotorModelError, match=match):
        make_model("shaft-rotor", params)


def test_a_scene_passes_its_hub_to_the_model():
    from services.assemble.bodies import rigid_body_of
    from services.assemble.rotor import rotor_of
    scene = parse_scene({"tank": {"size": [2.0, 2.0, 2.0]}, "fluid": [{"min": [0, 0, 0], "max": [2, 2, 1]}],
                         "sph": {"dp": 0.1},
                         "body": [{"size": [0.4, 0.2, 0.2], "center": [1, 1, 1.5], "density": 500}],
                         "rotor": {"model": "shaft-rotor", "radius": 0.5, "omega": 80.0,
                                   "hub": [0.2, 0.0, 0.25]}}, "t")
    body, st = rigid_body_of(scene.bodies[0], scene.dim)
    f, m = rotor_of(scene, body)(0.0, st)
    assert f[2] == pytest.approx(2 / 3 * body.props.mass * 9.81, rel=1e-2)  # ground effect: > 2/3
    assert m[1] == pytest.approx(-0.2 * f[2], rel=1e-9)


def test_validate_rotor_inflow_case_passes_and_draws(tmp_path):
    from services.validation.common import format_table
    from services.validation.registry import run_case
    res = run_case("rotor-inflow", plot=str(tmp_path / "r.png"))
    assert res["passed"] and (tmp_path / "r.png").stat().st_size > 10_000
    power = [r for r in res["runs"] if r["check"] == "power full scale"]
    best = min(power, key=lambda r: r["value"])
    assert 20.0 <= best["x"] <= 50.0  # the bucket's bottom, between hover and high speed
    assert "Glauert mu/lh" in format_table(res)
