"""Waves: the theory (dispersion, Biesel, Madsen, Miche, Stokes II), the scene's [waves] checks,
the paddle's motion as a body link, the absorbers, the gauge analysis, and a short tank run.
The validated wave train (three resolutions, ~1-3 h) is `ditch validate waves-2d`."""
import math

import numpy as np
import pytest

from services.scene import SceneError, load_scene
from sph_engine import waves as wv
from sph_engine.kinds import WALL

G = 9.81


def test_dispersion_and_transfer_functions_match_the_reference_worked_examples():
    # ../shared/reference/README.md section 5
    w = wv.regular_wave(0.1, 0.5, G, period=1.5)
    assert w.length == pytest.approx(2.8265, abs=1e-4)
    assert w.kd == pytest.approx(1.1115, abs=1e-4)
    assert wv.piston_ratio(w.kd) == pytest.approx(1.0821, abs=1e-4)
    assert wv.flap_ratio(w.kd) == pytest.approx(0.5906, abs=1e-4)
    deep = wv.regular_wave(0.1, 15.0, G, period=5.0)
    assert deep.length == pytest.approx(38.457, abs=1e-3)
    assert wv.piston_ratio(deep.kd) == pytest.approx(1.8366, abs=1e-4)
    # omega^2 = g k tanh(kd) holds to round-off, and the period round-trips through L
    assert w.omega ** 2 == pytest.approx(G * w.k * math.tanh(w.kd), rel=1e-12)
    assert wv.regular_wave(0.1, 0.5, G, length=w.length).period == pytest.approx(1.5, rel=1e-12)


def test_transfer_functions_tend_to_their_limits():
    # shallow water: piston H/S -> kd, flap H/S -> kd/2; deep: both -> 2
    assert wv.piston_ratio(1e-3) == pytest.approx(1e-3, rel=1e-3)
    assert wv.flap_ratio(1e-3) == pytest.approx(0.5e-3, rel=1e-3)
    assert wv.piston_ratio(30.0) == 2.0
    kd = 20.0  # the deep-water branch meets the formula where it takes over
    full = (4 * (math.sinh(kd) / kd) * (kd * math.sinh(kd) - math.cosh(kd) + 1)
            / (math.sinh(2 * kd) + 2 * kd))
    assert wv.flap_ratio(20.0001) == pytest.approx(full, rel=1e-5)
    assert 2 * (1 - 1 / kd) == pytest.approx(full, rel=1e-8)


def test_second_order_terms():
    w = wv.regular_wave(0.14132, 0.5, G, period=1.5)
    a = 0.5 * w.height
    kd = w.kd
    bound = w.k * a * a / 4 * math.cosh(kd) * (2 + math.cosh(2 * kd)) / math.sinh(kd) ** 3
    assert wv.bound_second_harmonic(w.height, w.k, w.depth) == pytest.approx(bound)
    # Madsen's term: small at kd ~ 1.1 (its two parts nearly cancel), large in shallow water
    mid = wv.madsen_second_order(w.height, w.k, w.depth)
    shallow = wv.regular_wave(0.05, 0.5, G, period=4.0)
    assert 0 < mid < 1e-3
    assert wv.madsen_second_order(0.05, shallow.k, 0.5) > 10 * mid * (0.05 / 0.14132) ** 2
    # the free wave a first-order piston makes: Madsen's term times the piston ratio at 2 omega,
    # written out here with the dispersion relation solved by scipy
    from scipy.optimize import brentq
    m1 = lambda kh: 2 * (math.cosh(2 * kh) - 1) / (math.sinh(2 * kh) + 2 * kh)
    madsen = w.height ** 2 / (32 * 0.5) * (3 * math.cosh(kd) / math.sinh(kd) ** 3 - 2 / m1(kd))
    k2 = brentq(lambda k: G * k * math.tanh(0.5 * k) - (2 * w.omega) ** 2, 1e-3, 100.0)
    assert wv.first_order_free_harmonic(w.height, w.k, w.depth, G) == pytest.approx(
        madsen * m1(0.5 * k2), rel=1e-9)
    assert 0.4e-3 < madsen * m1(0.5 * k2) < 0.5e-3  # 0.45 mm: a tenth of what the flume shows


def test_sea_state_mapping_gives_the_papers_wave():
    w = wv.sea_state_wave(4, 1.0, 100.0, G)  # deep water, full scale
    assert w.height == pytest.approx(4.0)     # 1.6 x 2.5 m, the paper's sea-state-4 wave
    assert w.steepness == pytest.approx(0.1)
    model = wv.sea_state_wave(4, 10.0, 0.8, G)
    assert model.height == pytest.approx(0.4) and model.length == pytest.approx(4.0)
    with pytest.raises(wv.WaveError, match="sea state 9"):
        wv.sea_state_wave(9, 1.0, 10.0, G)


@pytest.mark.parametrize("height, period, dp, key, text", [
    (0.4, 1.0, 0.005, "height", "breaking limit"),
    (0.42, 8.0, 0.005, "height", "0.78 of the depth"),
    (0.1, 1.5, 0.02, "height", "5.0 particles"),
    (0.08, 0.4, 0.008, "period", "wavelength 0.2498 m spans 31.2"),
])
def test_waves_that_cannot_be_made_are_named(height, period, dp, key, text):
    w = wv.regular_wave(height, 0.5, G, period=period)
    with pytest.raises(wv.WaveError, match=text) as e:
        wv.check_wave(w, dp)
    assert e.value.key == key


def test_ramp_and_stroke():
    w = wv.regular_wave(0.1, 0.5, G, period=1.5)
    s = wv.regular_stroke(w, "piston", ramp_periods=2.0)
    assert s.at(0.0) == (0.0, 0.0)
    assert s.amplitude == pytest.approx(0.5 * 0.1 / wv.piston_ratio(w.kd))
    # after the ramp: S/2 sin(w t); the velocity is the derivative everywhere (ramp included)
    for t in (0.7, 2.9, 3.4, 5.0):
        eps = 1e-6
        x, v = s.at(t)
        assert v == pytest.approx((s.at(t + eps)[0] - s.at(t - eps)[0]) / (2 * eps), rel=1e-5, abs=1e-9)
    assert s.at(4.0)[0] == pytest.approx(s.amplitude * math.sin(w.omega * 4.0))
    ts = wv.series_stroke([0.0, 1.0, 2.0], [0.0, 0.1, -0.1])
    assert ts.at(0.5) == pytest.approx((0.05, 0.1))
    assert ts.at(3.0) == pytest.approx((-0.1, 0.0))
    assert wv.stroke_extent(ts, 5.0) == (-0.1, 0.1)


def _maker(kind, stroke, dim=2):
    from sph_engine.bodies import BodyParticles, box_surface
    from sph_engine.wavemaker import WaveMaker
    size = [0.06, 0.8] if dim == 2 else [0.06, 0.3, 0.8]
    off, nrm = box_surface(size, 0.02, layers=40)
    centre = [0.27, 0.4] if dim == 2 else [0.27, 0.15, 0.4]
    hinge = [0.3, 0.0] if dim == 2 else [0.3, 0.0, 0.0]
    return WaveMaker(BodyParticles(off, nrm, 0), kind, stroke, centre, dim, hinge=hinge, arm=0.5)


@pytest.mark.parametrize("dim", [2, 3])
def test_flap_turns_about_its_hinge_and_moves_its_face_by_the_stroke(dim):
    s = wv.Stroke(amplitude=0.1, omega=2.0)
    m = _maker("flap", s, dim)
    for t in (0.3, 1.1, 2.0):
        x, rot, v, w = m.pose_at(t)
        hinge = np.array([0.3, 0.0] if dim == 2 else [0.3, 0.0, 0.0])
        face_swl = hinge.copy()
        face_swl[-1] = 0.5  # the face's point at the still water level, at rest
        c0 = m.c0
        moved = x + rot @ (face_swl - c0)
        # the face point is on the rotated face line: its horizontal offset is X at z = 0.5 /
        # cos(beta) along the face, i.e. tan(beta) = X / 0.5
        beta = math.atan2(s.at(t)[0], 0.5)
        assert moved[0] - 0.3 == pytest.approx(0.5 * math.sin(beta))
        assert moved[-1] == pytest.approx(0.5 * math.cos(beta))
        assert np.allclose(x + rot @ (hinge - c0), hinge)  # the hinge stays put
        # velocity and angular velocity are the derivatives of the pose
        eps = 1e-6
        xp, rp, _, _ = m.pose_at(t + eps)
        xm, rm, _, _ = m.pose_at(t - eps)
        assert np.allclose(v, (xp - xm) / (2 * eps), atol=1e-7)
        drot = (rp - rm) / (2 * eps) @ rot.T  # skew(w)
        wz = drot[1, 0] if dim == 2 else drot[0, 2]  # 2D: counter-clockwise; 3D: about +y
        assert (w[0] if dim == 2 else w[1]) == pytest.approx(wz, abs=1e-6)


def test_piston_translates_by_the_stroke():
    s = wv.Stroke(amplitude=0.05, omega=3.0)
    m = _maker("piston", s)
    x, rot, v, w = m.pose_at(0.4)
    assert np.allclose(rot, np.eye(2)) and w[0] == 0.0
    assert x[0] - 0.27 == pytest.approx(0.05 * math.sin(1.2))
    assert v[0] == pytest.approx(0.15 * math.cos(1.2))
    m.advance(np.ones(3), 0.01, 0.4)
    assert m.t == pytest.approx(0.41)
    m.resume_at(2.0)
    assert m.pose()[0][0] == pytest.approx(m.pose_at(2.0)[0][0])


def test_damping_zone_relaxes_velocity_only_inside_it():
    from sph_engine.kinds import FLUID, WALL
    from sph_engine.wavemaker import damp_zone
    pos = np.array([[0.5, 1.5, 2.0, 3.0, 2.5], [0.1] * 5])
    vel = np.ones((2, 5))
    kind = np.array([FLUID, FLUID, FLUID, FLUID, WALL], np.int8)
    damp_zone(pos, vel, kind, 1.0, 2.0, 10.0, 0.01)
    assert np.all(vel[:, 0] == 1.0) and np.all(vel[:, 4] == 1.0)
    assert vel[0, 1] == pytest.approx(math.exp(-10 * 0.25 * 0.01))
    assert vel[0, 2] == pytest.approx(math.exp(-0.1)) and vel[0, 3] == pytest.approx(math.exp(-0.1))


def test_beach_particles_lie_under_the_slope_within_the_layers():
    from sph_engine.wavemaker import beach_particles, beach_surface
    pts, nrm, depth = beach_particles([4.0, 1.0], 0.02, 3, 2.0, 0.25)
    surf = beach_surface(pts[0], 2.0, 0.25)
    assert np.all(pts[1] < surf) and np.all(pts[0] > 2.0)
    # as the tank's walls: the first layer dp/2 under the surface, three layers deep
    assert depth.max() < 3.5 * 0.02 and depth.min() >= 0.5 * 0.02
    assert np.allclose(nrm[:, 0], [-0.25, 1.0] / np.hypot(0.25, 1.0))
    # along x, each column holds ~ 3 dp / cos(slope) of wall
    col = np.isclose(pts[0], pts[0, np.argmin(np.abs(pts[0] - 3.0))])
    assert abs(col.sum() - 3 * math.hypot(1, 0.25)) <= 1.5


def test_gauge_analysis_recovers_a_synthetic_train():
    from services.validation.wave_analysis import analyse
    w = wv.regular_wave(0.14132, 0.5, G, period=1.5)
    xs = w.length * (1 + np.arange(9) / 8)
    t = np.arange(0.0, 13.5, 0.02)
    k, mu, refl = w.k * 0.985, 0.01, 0.05
    xc = 0.5 * (xs[0] + xs[-1])
    eta = np.empty((t.size, xs.size))
    for j, x in enumerate(xs):
        eta[:, j] = (0.5 * w.height * np.exp(-mu * x) * np.cos(k * x - w.omega * t + 0.4)
                     # reflected: grows along +x as it decays along its own travel, -x
                     + refl * 0.5 * w.height * np.exp(mu * (x - 2 * xc)) * np.cos(-k * x - w.omega * t + 2.0)
                     + 0.012 * np.cos(2 * (k * x - w.omega * t + 0.4))
                     + 0.003 * np.cos(wv.wavenumber(2 * w.omega, 0.5, G) * x - 2 * w.omega * t)
                     + 0.001)
    a = analyse(t, eta, xs, w, 9.0, 13.5)
    assert a["wavelength_error"] == pytest.approx(1 / 0.985 - 1, abs=1e-6)
    assert a["height"] == pytest.approx(w.height * math.exp(-mu * 1.5 * w.length), rel=1e-6)
    assert a["reflection"] == pytest.approx(refl, rel=1e-6)
    assert a["second_bound"] == pytest.approx(0.012, rel=1e-6)
    assert a["second_free"] == pytest.approx(0.003, rel=1e-6)
    # the free part's phase relative to the bound one: 0 - 2 x 0.4
    assert a["second_free_phase"] == pytest.approx(-0.8, abs=1e-6)
    assert a["mean_level"] == pytest.approx(0.001, rel=1e-6)


def _scene(tmp_path, waves, fluid_min=0.3, extra="", top=""):
    body = "\n".join(f"{k} = {v}" for k, v in waves.items())
    path = tmp_path / "w.toml"
    path.write_text(f"""{top}
[tank]
size = [3.0, 0.5]
[[fluid]]
min = [{fluid_min}, 0.0]
max = [3.0, 0.3]
[waves]
{body}
[sph]
dp = 0.01
c0 = 15.0
[time]
end = 0.3
output_every = 0.1
{extra}
""")
    return str(path)


GOOD = {"height": 0.1, "period": 1.0, "position": 0.3}


@pytest.mark.parametrize("waves", [
    {"height": 0.1, "length": 1.2, "crest": "[1.0, 0.5]", "start": "'waves'"},
    {"sea_state": 3, "scale": 20.0, "steepness": 0.05, "order": 2, "phase": 0.3, "ramp": 1.0},
    {"stroke": "[[0.0, 0.0], [0.5, 0.01], [1.0, -0.01]]", "absorber": "'beach'",
     "beach": "{ start = 1.8, slope = 0.3 }", "maker": "'flap'", "position": 0.45},
])
def test_every_form_of_waves_writes_back_to_the_same_scene(tmp_path, waves):
    from services.scene import scene_to_dict, to_toml
    s = load_scene(_scene(tmp_path, {"position": 0.3, **waves}, fluid_min=waves.get("position", 0.3)))
    back = tmp_path / "back.toml"
    back.write_text(to_toml(scene_to_dict(s)))
    assert load_scene(str(back)).waves == s.waves


def test_a_stroke_file_is_recorded_inline(tmp_path):
    from services.scene import scene_to_dict, to_toml
    rows = tmp_path / "stroke.csv"
    rows.write_text("0.0, 0.0\n0.5, 0.02\n1.0, -0.02\n")
    s = load_scene(_scene(tmp_path, {"file": f"'{rows}'", "damping": "{ start = 2.0, strength = 5.0 }"}))
    rows.unlink()  # the recorded scene does not need the file
    back = tmp_path / "back.toml"
    back.write_text(to_toml(scene_to_dict(s)))
    assert load_scene(str(back)).waves == s.waves


def test_scene_waves_resolve_and_write_back(tmp_path):
    from services.scene import scene_to_dict, to_toml
    s = load_scene(_scene(tmp_path, GOOD))
    w = s.waves
    assert w.depth == pytest.approx(0.3) and w.maker == "piston"
    assert w.damping[1] == 3.0 and w.damping[0] == pytest.approx(3.0 - w.wave.length)
    assert w.damping[2] == pytest.approx(2 * w.wave.omega)
    assert s.sph.body_boundary == "dbc"
    back = tmp_path / "back.toml"
    back.write_text(to_toml(scene_to_dict(s)))
    assert load_scene(str(back)).waves == w


@pytest.mark.parametrize("waves, key, text", [
    ({**GOOD, "maker": "'paddle'"}, "waves.maker", "not one of"),
    ({"period": 1.0}, "waves.height", "one way"),
    ({**GOOD, "sea_state": 4}, "waves.sea_state", "one way"),
    ({"height": 0.1}, "waves.period", "one of them"),
    ({**GOOD, "height": 0.25, "period": 3.0}, "waves.height", "0.78 of the depth"),
    ({**GOOD, "position": 0.05}, "waves.position", "larger than the tank allows"),
    ({**GOOD, "maker": "'flap'", "position": 0.1}, "waves.position", "top of its back"),
    ({**GOOD, "order": 3}, "waves.order", "1 or 2"),
    ({**GOOD, "maker": "'flap'", "order": 2}, "waves.order", "for the piston"),
    ({**GOOD, "start": "'calm'"}, "waves.start", "not one of"),
    ({**GOOD, "absorber": "'beach'"}, "waves.beach.start", "missing"),
    ({**GOOD, "absorber": "'beach'", "beach": "{ start = 2.5, slope = 0.2 }"}, "waves.beach",
     "below the crests"),
    ({**GOOD, "damping": "{ start = 0.1 }"}, "waves.damping", "must lie between"),
    ({**GOOD, "crest": "[1.0]"}, "waves.crest", r"expected \[x, t\]"),
    ({**GOOD, "phase": 0.1, "crest": "[1.0, 0.0]"}, "waves.crest", "not both"),
    ({**GOOD, "wobble": 1}, "waves.wobble", "unknown key"),
    ({"file": "'nofile.csv'"}, "waves.file", "cannot read"),
    ({"sea_state": 0}, "waves.sea_state", "calm water"),
    ({"height": 0.1, "period": 1e170}, "waves.period", "no wave that can be made"),
    ({"height": 0.1, "length": 1e200}, "waves.length", "no wave that can be made"),
    ({"height": 0.1, "length": 0.2, "position": 0.3}, "waves.length", "wavelength 0.2 m spans"),
    ({"sea_state": 4, "scale": 1e-300}, "waves.sea_state", "no wave that can be made"),
    ({**GOOD, "period": 3.0, "ramp": 1e308}, "waves.ramp", "never ends"),
    ({**GOOD, "maker": "'flap'", "position": 0.45, "ramp": 0.0, "phase": 1.0}, "waves.phase",
     "start tilted"),
    ({"stroke": "[[0.0, 0.0]]"}, "waves.stroke", "at least two rows"),
])
def test_bad_waves_are_named(tmp_path, waves, key, text):
    with pytest.raises(SceneError, match=text) as e:
        load_scene(_scene(tmp_path, waves, fluid_min=waves.get("position", 0.3)))
    assert key in str(e.value)


def test_water_behind_the_paddle_is_refused(tmp_path):
    with pytest.raises(SceneError, match="behind the paddle"):
        load_scene(_scene(tmp_path, {**GOOD, "position": 0.5}))


def test_depth_and_gravity_are_the_papers_setting(tmp_path):
    with pytest.raises(SceneError, match="stands on the floor against the paddle"):
        load_scene(_scene(tmp_path, {**GOOD, "position": 0.2}))
    with pytest.raises(SceneError, match="gravity down the vertical"):
        load_scene(_scene(tmp_path, GOOD, top="gravity = [9.81, 0.0]"))


def test_a_time_series_drives_the_paddle(tmp_path):
    rows = tmp_path / "stroke.csv"
    rows.write_text("# t, X\n0.0, 0.0\n0.5, 0.02\n1.0, -0.02\n")
    s = load_scene(_scene(tmp_path, {"file": f"'{rows}'", "damping": "{ start = 2.0, strength = 5.0 }"}))
    assert s.waves.wave is None
    assert s.waves.stroke().at(0.25) == pytest.approx((0.01, 0.04))


def test_a_short_tank_run_makes_the_paddle_push_water(tmp_path):
    """The piston moves as its stroke says, the water in front of it rises when it advances,
    the load on it is the water's push, and the damping zone takes no mass."""
    from services.assemble.run import build_run
    from sph_engine.solver import advance
    from sph_engine.probes import surface_at
    s = load_scene(_scene(tmp_path, {**GOOD, "ramp": 0.0}))
    run = build_run(s)
    maker = run.bodies[-1]
    n0, m0 = run.p.n, run.p.mass.sum()
    advance(run, 0.25)
    stroke = s.waves.stroke()
    g = maker.geometry
    mine = (run.p.pid >= g.first_pid) & (run.p.pid < g.first_pid + g.n)
    face = s.waves.position + stroke.at(run.t)[0]  # the plate, 3 layers thick, moved with X(t)
    assert run.p.pos[0, mine].max() == pytest.approx(face - 0.005, abs=1e-12)
    assert run.p.pos[0, mine].min() == pytest.approx(face - 0.025, abs=1e-12)
    # its foot reaches the floor's lowest wall layer: no slit under the sliding plate
    floor = run.p.pos[1, run.p.kind == WALL].min()
    assert run.p.pos[1, mine].min() == pytest.approx(floor, abs=1e-12) and floor < 0
    assert run.p.pos[1, mine].max() == pytest.approx(0.5 - 0.005, abs=1e-12)
    eta = surface_at(np.array([[0.4]]), run.p.pos, run.p.rho, run.p.mass, run.p.kind, s.sph)[0] - 0.3
    assert eta > 0.3 * stroke.amplitude  # the face advanced ~S/2 by t = T/4: water piled up
    # the water pushes back on the plate, not as at rest (hydrostatic: rho g d^2 / 2 per metre;
    # at T/4 the piston decelerates at its furthest point, so the water's inertia eases the push)
    hydrostatic = 0.5 * 1000 * 9.81 * 0.3 ** 2
    assert -3 * hydrostatic < maker.wrench[0] < -0.3 * hydrostatic
    assert abs(maker.wrench[0] + hydrostatic) > 0.1 * hydrostatic
    assert run.p.n == n0 and run.p.mass.sum() == pytest.approx(m0)


def test_a_tank_started_with_waves_holds_the_linear_field(tmp_path):
    from services.assemble.run import build_run
    from sph_engine.kinds import FLUID
    s = load_scene(_scene(tmp_path, {**GOOD, "start": "'waves'", "crest": "[1.5, 0.0]"}))
    run = build_run(s)
    p = run.p
    fluid = p.kind == FLUID
    w = s.waves.wave
    # the highest fluid near x = 1.5 is within dp of the crest, the water near a trough lower
    near = fluid & (np.abs(p.pos[0] - 1.5) < 0.01)
    assert p.pos[1, near].max() == pytest.approx(0.3 + 0.5 * w.height, abs=0.011)
    trough = fluid & (np.abs(p.pos[0] - (1.5 + 0.5 * w.length)) < 0.01)
    assert p.pos[1, trough].max() == pytest.approx(0.3 - 0.5 * w.height, abs=0.011)
    # under the crest the water moves with the wave (u > 0), under the trough against it
    assert p.vel[0, near].mean() > 0 > p.vel[0, trough].mean()
    assert len(np.unique(p.pid)) == p.n
    # the piston starts off its rest position (no ramp), with its face on the water: the gap
    # between the plate's outer particles and the first water is dp, as at a wall
    g = run.bodies[-1].geometry
    mine = (p.pid >= g.first_pid) & (p.pid < g.first_pid + g.n)
    assert s.waves.stroke().at(0.0)[0] != 0.0
    assert p.pos[0, fluid].min() - p.pos[0, mine].max() == pytest.approx(0.01, abs=1e-9)


def test_a_restored_run_continues_the_paddle_bit_for_bit(tmp_path):
    """Checkpoint and resume: the paddle's pose is a function of the run's clock, so a run
    restored from a saved fluid state steps exactly as the uninterrupted one."""
    from services.assemble import checkpoint
    from services.assemble.run import build_run
    from sph_engine.solver import advance, step
    s = load_scene(_scene(tmp_path, {**GOOD, "ramp": 0.0, "damping": "{ start = 0.35 }"}))
    a = build_run(s)
    advance(a, 0.02)
    arrays, info = checkpoint.fluid_state(a)
    b = build_run(s)
    checkpoint.restore_fluid(b, {k: np.array(v) for k, v in arrays.items()}, info)
    assert b.bodies[-1].t == a.bodies[-1].t > 0
    for _ in range(5):
        step(a)
        step(b)
    assert np.array_equal(a.p.pos, b.p.pos) and np.array_equal(a.p.vel, b.p.vel)


def test_waves_with_a_floating_body_over_the_stack_equal_in_process(tmp_path):
    """The paddle lives in the SPH process (no process of its own); a body beside it is coupled
    over Zenoh exactly as in one process."""
    from services.assemble.run import build_run
    from services.cosim.launcher import launch
    from sph_engine.solver import advance
    body = """
[[body]]
shape = "box"
size = [0.2, 0.1]
center = [1.5, 0.31]
density = 500.0
"""
    path = _scene(tmp_path, {**GOOD, "ramp": 0.5}, extra=body)
    over = {"time.end": 0.04}
    run = build_run(load_scene(path, over))
    advance(run, 0.04)
    ref = run.bodies[0].state
    res = launch(path, over, out_dir=str(tmp_path / "out"), quiet=True)
    assert res.ok, res.message
    assert res.components == ["recorder", "sph", "body"]
    s = res.final_state
    assert s.step == run.step
    x = np.array([s.position.x, s.position.y, s.position.z])
    assert np.allclose(x, ref.x, rtol=1e-9, atol=0)


@pytest.mark.parametrize("maker", ["piston", "flap"])
def test_mdbc_takes_the_paddle_and_the_beach_normals(tmp_path, maker):
    from services.assemble.run import build_run
    from sph_engine.solver import advance
    waves = {**GOOD, "maker": f"'{maker}'", "position": 0.45 if maker == "flap" else 0.3,
             "absorber": "'beach'", "beach": "{ start = 1.5, slope = 0.3 }"}
    path = _scene(tmp_path, waves, fluid_min=waves["position"], extra="[boundary]\nmethod = \"mdbc\"\n")
    s = load_scene(path)
    run = build_run(s)
    normals, depth = run.boundary_geometry
    beach = (run.p.kind == 1) & (run.p.pos[0] > 1.5) & (run.p.pos[0] < 3.0) & (run.p.pos[1] > 0.0)
    pid = run.p.pid[beach]
    assert np.allclose(normals[:, pid].T, [-0.3, 1.0] / np.hypot(0.3, 1.0))
    assert np.all((depth[pid] >= 0.5 * s.sph.dp) & (depth[pid] < 3.5 * s.sph.dp))
    # no water within dp/2 of the slope (the surface is half-way, as at the walls)
    fl = run.p.kind == 0
    above = (run.p.pos[1, fl] - 0.3 * (run.p.pos[0, fl] - 1.5)) / np.hypot(1.0, 0.3)
    assert above[run.p.pos[0, fl] > 1.5].min() >= 0.5 * s.sph.dp - 1e-12
    plate = run.bodies[-1].geometry
    ids = plate.first_pid + np.arange(plate.n)
    # within half the plate of its surface (corners: along their diagonal normal)
    assert np.all(depth[ids] > 0) and depth[ids].max() <= 0.5 * 0.03 * math.sqrt(2) + 1e-12
    advance(run, 0.05)
    assert run.step > 10
    if maker == "flap":  # the plate's normals turn with it: the face's stays normal to the face
        x, rot, _, _ = run.bodies[-1].pose()
        mine = (run.p.pid >= plate.first_pid) & (run.p.pid < plate.first_pid + plate.n)
        k = np.flatnonzero(mine)[np.argmax(run.p.pos[0, mine] - 10 * np.abs(run.p.pos[1, mine] - 0.15))]
        face = rot @ np.array([1.0, 0.0])
        assert np.allclose(run.work.normals[:, k], face, atol=1e-12)
        assert abs(face[1]) > 1e-4  # it has turned


def test_wave_case_figures_and_saved_records_from_a_synthetic_train(tmp_path):
    """The cases' reading of a run without running one: a linear train at waves-2d's gauges
    gives theory back through train(), the figures draw, and saved records analyse again."""
    from services.validation import waves as case
    scene = load_scene("waves-2d")
    w = scene.waves
    wave = w.wave
    xs, pic = case.gauge_rows(scene)
    x_all = np.concatenate([xs, pic])
    t = np.arange(0.0, scene.time.end, 0.02)
    theta = wave.k * (x_all[None, :] - w.position) - wave.omega * t[:, None]
    level = 0.5 * wave.height * np.cos(theta)
    a = case.train(scene, t, level, xs, pic)
    assert abs(a["wavelength_error"]) < 1e-9 and abs(a["height_error"]) < 1e-9
    assert a["reflection"] < 1e-9 and a["second_gauges"] >= 3
    assert a["window"][1] <= scene.time.end and a["window"][1] - a["window"][0] >= 2 * wave.period - 1e-9
    r = {"dp": scene.sph.dp, "wall_s": 1.0, "maker": "piston", **a}
    case.draw(tmp_path / "w.png", [r], [(scene, t, level, xs, pic)])
    case.draw_makers(tmp_path / "m.png", [r], [(scene, t, level, xs, pic)])
    assert (tmp_path / "w.png").stat().st_size > 1000 and (tmp_path / "m.png").stat().st_size > 1000
    case.save_records(tmp_path / "w.png", [(scene, t, level, xs, pic)])
    again = case.reanalyse(tmp_path / f"w-dp{scene.sph.dp:g}.npz")
    assert again["height"] == pytest.approx(a["height"], rel=1e-12)


def test_standing_decay_reads_a_damped_oscillation():
    from services.validation.waves import standing_decay
    t = np.arange(0.0, 4.5 + 1e-9, 1.5 / 40)
    w = 2 * math.pi / 1.5 * 1.01  # 1 % faster than theory
    mode = 0.07 * np.exp(-0.05 * t) * np.cos(w * t) + 0.004 * np.cos(2 * w * t)
    amps, decay, period = standing_decay(t, mode, 2 * math.pi / 1.5, 1.5, 3)
    assert decay == pytest.approx(1 - math.exp(-0.05 * 1.5), rel=0.02)
    assert period == pytest.approx(1.5 / 1.01, rel=2e-3)


@pytest.mark.parametrize("name", ["waves-2d", "wave-makers"])
def test_the_wave_cases_run_through_the_registry(name):
    """Through run_case as `ditch validate` calls it: a run too short for the steady window is
    a clear error after the run (the analysis itself: the synthetic-train test)."""
    from services.validation.registry import run_case
    from services.validation.waves import DPS
    with pytest.raises(SceneError, match="under two periods"):
        run_case(name, [DPS[0]], quiet=True, overrides={"time.end": 0.01})


def test_zero_crossing_height_of_a_two_period_window_starting_at_a_crossing():
    """Two periods that begin on an upcrossing hold one complete upcrossing wave at most (the
    last crossing falls on the window's end): the downcrossing waves count too."""
    from services.validation.wave_analysis import zero_crossing_heights
    t = np.linspace(0.001, 2.999, 137)  # just after an upcrossing to just before the third
    eta = 0.07 * np.sin(2 * np.pi * t / 1.5)
    assert zero_crossing_heights(t, eta) == pytest.approx(0.14, rel=2e-3)
