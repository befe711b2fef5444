"""Motion modes of a body (rigid_body/motion.py, scene keys motion/prescribed): signals against
their exact integrals, a fixed body held in place while the fluid force on it is logged
(Archimedes), a prescribed body following its table, and clear errors for bad input."""
import math
import textwrap

import numpy as np
import pytest

from rigid_body import motion
from services.assemble.inprocess import timed_run
from services.scene import SceneError, load_scene


def test_constant_and_table_signals_integrate_exactly():
    c = motion.constant([1.0, -2.0])
    np.testing.assert_allclose(c.integral(0.5, 1.5), [1.0, -2.0])
    tab = motion.table([0.0, 1.0, 3.0], [[0.0], [2.0], [2.0]])
    # ramp to 2 over 1 s, then hold: integral 1 + 2 (t - 1)
    for t in (0.25, 1.0, 2.5, 4.0):
        exact = t * t if t <= 1 else 1 + 2 * (t - 1)
        assert tab.integral(0.0, t)[0] == pytest.approx(exact)
    assert tab.slope(0.5)[0] == pytest.approx(2.0) and tab.slope(2.0)[0] == 0.0
    with pytest.raises(ValueError, match="increasing"):
        motion.table([0.0, 1.0, 1.0], [[0], [1], [2]])


def test_callable_signal_integrates_by_simpson_and_checks_what_it_returns():
    s = motion.from_callable(lambda t: [math.sin(t)], 1)
    assert s.integral(0.0, 0.1)[0] == pytest.approx(1 - math.cos(0.1), rel=1e-7)
    assert s.slope(0.3)[0] == pytest.approx(math.cos(0.3), rel=1e-6)
    bad = motion.from_callable(lambda t: [1.0, 2.0], 1)
    with pytest.raises(ValueError, match="expected 1 finite"):
        bad.value(0.0)


def test_prescribed_state_follows_velocity_and_pitch():
    m = motion.Prescribed(2, velocity=motion.constant([0.5, -1.0]), pitch=motion.table([0, 1], [[0], [10]]))
    s = motion.state_at(m, np.array([1.0, 0.0, 2.0]), 5.0, 0.5)
    np.testing.assert_allclose(s.x, [1.25, 0.0, 1.5])
    np.testing.assert_allclose(s.v, [0.5, 0.0, -1.0])
    # 2D: the (x, z) angle is minus the pitch about +y; 10 deg/s of pitch
    assert s.omega[1] == pytest.approx(-math.radians(10.0))
    angle = 2 * math.degrees(math.atan2(s.q[2], s.q[0]))
    assert angle == pytest.approx(-(5.0 + 5.0))


def _tank_with(body: str, tmp_path, name="s.toml", extra=""):
    text = textwrap.dedent("""
        [tank]
        size = [1.0, 0.8]
        [[fluid]]
        min = [0.0, 0.0]
        max = [1.0, 0.5]
        [sph]
        dp = 0.02
        [time]
        end = 0.1
        output_every = 0.05
        [[body]]
        """) + textwrap.dedent(body) + textwrap.dedent(extra)
    path = tmp_path / name
    path.write_text(text)
    return path


def test_fixed_submerged_box_stays_put_and_feels_its_buoyancy(tmp_path):
    path = _tank_with("""
        shape = "box"
        size = [0.2, 0.1]
        center = [0.5, 0.25]
        density = 500.0
        motion = "fixed"
        """, tmp_path)
    scene = load_scene(str(path), {"time.end": 0.2})
    run, _ = timed_run(scene, quiet=True)
    hist = run.bodies[0].history
    x = np.array([h[1] for h in hist])
    np.testing.assert_allclose(x[:, [0, 2]], [[0.5, 0.25]] * len(x), atol=0)
    fz = np.array([h[4][2] for h in hist])
    buoyancy = 1000.0 * 9.81 * 0.2 * 0.1  # N per m
    late = fz[len(fz) // 2:].mean()
    assert late == pytest.approx(buoyancy, rel=0.05)


def test_prescribed_table_moves_the_body_exactly(tmp_path):
    path = _tank_with("""
        shape = "circle"
        radius = 0.05
        center = [0.5, 0.65]
        mass = 1.0
        motion = "prescribed"
        prescribed = { displacement = { table = [[0.0, 0.0, 0.0], [0.1, 0.02, -0.05]] } }
        """, tmp_path)
    scene = load_scene(str(path), {"time.end": 0.1})
    run, _ = timed_run(scene, quiet=True)
    t, x = run.bodies[0].history[-1][0], run.bodies[0].history[-1][1]
    frac = min(t, 0.1) / 0.1
    np.testing.assert_allclose(x[[0, 2]], [0.5 + 0.02 * frac, 0.65 - 0.05 * frac], atol=1e-12)
    body_pos = run.p.pos[:, run.p.kind == 2]
    centre = body_pos.mean(axis=1)
    np.testing.assert_allclose(centre, x[[0, 2]], atol=1e-3)


def test_a_callable_from_the_scenes_folder_drives_the_body(tmp_path):
    (tmp_path / "my_motions.py").write_text(
        "import math\n\ndef heave(t):\n    return [0.0, -0.2 * math.cos(10 * t)]\n")
    path = _tank_with("""
        shape = "box"
        size = [0.1, 0.1]
        center = [0.5, 0.7]
        mass = 1.0
        motion = "prescribed"
        prescribed = { velocity = "my_motions:heave" }
        """, tmp_path)
    scene = load_scene(str(path), {"time.end": 0.05})
    run, _ = timed_run(scene, quiet=True)
    t, x = run.bodies[0].history[-1][0], run.bodies[0].history[-1][1]
    assert x[2] == pytest.approx(0.7 - 0.02 * math.sin(10 * t), abs=1e-9)


@pytest.mark.parametrize("body,key,text", [
    ('motion = "prescribed"\nprescribed = { velocity = { table = [[0.0, 0, -1], [0.0, 0, -1]] } }',
     r"prescribed\.velocity\.table", "not increasing"),
    ('motion = "prescribed"\nprescribed = { velocity = { table = [[0.0, 0, -1], [1.0, 0]] } }',
     r"prescribed\.velocity\.table\[1\]", "expected 3 entries"),
    ('motion = "prescribed"\nprescribed = { velocity = "no_such_module_xyz:f" }',
     r"prescribed\.velocity", "cannot import module 'no_such_module_xyz'"),
    ('motion = "prescribed"\nprescribed = { velocity = "math:no_such_function" }',
     r"prescribed\.velocity", "has no 'no_such_function'"),
    ('motion = "prescribed"\nprescribed = { velocity = "math:pi" }', r"prescribed\.velocity",
     "not callable"),
    ('motion = "prescribed"\nprescribed = { velocity = "math:sin" }', r"prescribed\.velocity",
     "expected 2 finite numbers"),
    ('motion = "prescribed"\nprescribed = { velocity = "nocolon" }', r"prescribed\.velocity",
     "module:function"),
    ('motion = "prescribed"\nprescribed = { velocity = [0, -1], displacement = [0, 0] }',
     r"prescribed", "not both"),
    ('motion = "prescribed"', r"prescribed", "missing"),
    ('motion = "glide"', r"motion", "not one of"),
    ('prescribed = { velocity = [0, -1] }', r"prescribed", "only with motion"),
    ('motion = "fixed"\nvelocity = [0.0, 1.0]', r"velocity", "fixed body"),
    ('motion = "prescribed"\nprescribed = { velocity = { file = "missing.csv" } }',
     r"prescribed\.velocity\.file", "cannot read"),
    ('motion = "prescribed"\nprescribed = { displacement = [0.0, -0.1] }',
     r"prescribed\.displacement", "must be 0 at t = 0"),
    ('motion = "prescribed"\nprescribed = { velocity = [0.0, -1.0], pitch = 5.0 }',
     r"prescribed\.pitch", "must be 0 at t = 0"),
    ('motion = "prescribed"\nprescribed = { pitch = { table = [[0.0, 2.0], [1.0, 3.0]] } }',
     r"prescribed\.pitch", "must be 0 at t = 0"),
    ('motion = "fixed"\nfixed = ["x"]', r"fixed", "free body"),
    ('motion = "prescribed"\nprescribed = { velocity = "nofile.py:f" }', r"prescribed\.velocity",
     "no such file"),
])
def test_bad_motion_input_is_named(body, key, text, tmp_path):
    path = _tank_with('shape = "box"\nsize = [0.1, 0.1]\ncenter = [0.5, 0.7]\nmass = 1.0\n' + body,
                      tmp_path)
    with pytest.raises(SceneError, match=rf"body\[0\]\.{key}.*{text}"):
        load_scene(str(path))


def test_a_motion_table_from_a_csv_file(tmp_path):
    (tmp_path / "rows.csv").write_text("# t, vx, vz\n0.0, 0.0, -1.0\n1.0, 0.0, -2.0\n")
    path = _tank_with('shape = "box"\nsize = [0.1, 0.1]\ncenter = [0.5, 0.7]\nmass = 1.0\n'
                      'motion = "prescribed"\nprescribed = { velocity = { file = "rows.csv" } }',
                      tmp_path)
    scene = load_scene(str(path))
    assert scene.bodies[0].prescribed == (("velocity", "table", ((0.0, 0.0, -1.0), (1.0, 0.0, -2.0))),)


def test_a_prescribed_body_through_the_stack_follows_its_motion_and_logs_its_loads(tmp_path):
    """The body service drives a prescribed body (it does not integrate the loads) and the log
    has the fluid force on it, the same as in one process."""
    from services.cosim.launcher import launch
    from services.logs.read import by_topic, records
    path = _tank_with("""
        shape = "wedge"
        deadrise = 30.0
        breadth = 0.2
        center = [0.5, 0.54]
        mass = 1.0
        motion = "prescribed"
        prescribed = { velocity = [0.0, -1.0] }
        """, tmp_path)
    over = {"sph.dp": 0.02, "time.end": 0.05}
    res = launch(str(path), over, out_dir=str(tmp_path), quiet=True)
    assert res.ok, res.message
    recs, _ = records(res.log)
    states = by_topic(recs, "/body/state")
    z = np.array([r.msg.position.z for r in states])
    t = np.array([r.msg.sim_time for r in states])
    np.testing.assert_allclose(z, 0.54 - t, atol=1e-12)
    fz = np.array([r.msg.force.z for r in by_topic(recs, "/sph/loads")])
    assert fz.max() > 10.0  # the wedge is in the water by the end: the log has its load
    run, _ = timed_run(load_scene(str(path), over), quiet=True)
    inproc = np.array([h[4][2] for h in run.bodies[0].history])
    np.testing.assert_allclose(fz, inproc[:len(fz)], rtol=1e-9, atol=1e-9)


def test_a_scene_module_is_found_by_file_and_survives_write_back(tmp_path):
    """A module in the scene's folder wins over one of the same name on sys.path (here the
    standard library's `signal`), and the resolved scene names it by absolute file, so the
    scene written elsewhere (as in every log) loads again."""
    from services.scene import scene_to_dict, to_toml
    (tmp_path / "signal.py").write_text("def sink(t):\n    return [0.0, -0.5]\n")
    path = _tank_with('shape = "box"\nsize = [0.1, 0.1]\ncenter = [0.5, 0.7]\nmass = 1.0\n'
                      'motion = "prescribed"\nprescribed = { velocity = "signal:sink" }', tmp_path)
    scene = load_scene(str(path))
    (_, form, spec), = scene.bodies[0].prescribed
    assert form == "callable" and spec == f"{(tmp_path / 'signal.py').resolve()}:sink"
    elsewhere = tmp_path / "other"
    elsewhere.mkdir()
    (elsewhere / "copy.toml").write_text(to_toml(scene_to_dict(scene)))
    again = load_scene(str(elsewhere / "copy.toml"))
    assert again.bodies == scene.bodies
    from services.assemble.bodies import motion_of
    m = motion_of(again.bodies[0], 2)
    np.testing.assert_allclose(m.velocity.value(0.3), [0.0, -0.5])


def test_a_callable_that_needs_t_ge_0_is_not_called_before_the_start(tmp_path):
    (tmp_path / "roots.py").write_text("import math\ndef v(t):\n    return [0.0, -math.sqrt(t)]\n")
    path = _tank_with('shape = "box"\nsize = [0.1, 0.1]\ncenter = [0.5, 0.7]\nmass = 1.0\n'
                      'motion = "prescribed"\nprescribed = { velocity = "roots:v" }', tmp_path)
    run, _ = timed_run(load_scene(str(path), {"time.end": 0.005}), quiet=True)
    assert np.isfinite(run.bodies[0].history[-1][1]).all()
