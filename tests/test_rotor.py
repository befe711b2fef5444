"""Rotor models against momentum theory and Cheeseman & Bennett (1955), the 2/3 cap of 14 CFR
29.563, and plugins."""
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from rotor import Environment, RotorModelError, ground_effect_factor, make_model, spool_factor
from services.scene import SceneError, parse_scene

sys.path.insert(0, os.path.dirname(__file__))
from runlog import half_weight_fall_log  # noqa: E402

W = 9.81 * 5000.0
ENV = Environment(hub_height=10.0, weight=W)


def thrust(model, t=0.0, env=ENV):
    f, m = model.step(t, 1e-3, None, env)
    assert np.all(m == 0.0) and f[0] == 0.0 and f[1] == 0.0
    return f[2]


def test_14_cfr_29_563_constant_fraction_and_the_two_thirds_cap():
    assert thrust(make_model("constant-fraction", {})) == pytest.approx(2 / 3 * W, rel=1e-12)
    assert thrust(make_model("constant-fraction", {"fraction": 0.5})) == pytest.approx(0.5 * W, rel=1e-12)
    with pytest.raises(RotorModelError, match="exceeds the 2/3 of 14 CFR 29.563"):
        make_model("constant-fraction", {"fraction": 0.8})
    assert thrust(make_model("constant-fraction", {"fraction": 1.2, "allow_above_cap": True})) == \
        pytest.approx(1.2 * W, rel=1e-12)
    with pytest.raises(RotorModelError, match="unknown parameter"):
        make_model("constant-fraction", {"fracton": 0.5})


@pytest.mark.parametrize("z_over_r,factor", [(0.5, 1.3333), (0.75, 1.1250), (1.0, 1.0667), (2.0, 1.0159)])
def test_cheeseman_bennett_1955_ground_effect_reference_values(z_over_r, factor):
    assert ground_effect_factor(z_over_r, 0.3) == pytest.approx(factor, abs=5e-5)
    assert ground_effect_factor(z_over_r, 0.3) == pytest.approx(1 / (1 - (1 / (4 * z_over_r)) ** 2), rel=1e-12)


def test_cheeseman_bennett_1955_momentum_ground_effect_grows_near_the_water_and_is_clipped():
    m = make_model("momentum-ground-effect", {"radius": 8.0, "fraction": 0.5})
    far = [thrust(m, env=Environment(hub_height=z, weight=W)) for z in (8.0, 16.0, 80.0, 800.0)]
    assert all(a > b for a, b in zip(far, far[1:]))           # falls off with z/R
    assert far[-1] == pytest.approx(0.5 * W, rel=1e-5)        # -> T_inf far away
    near = [thrust(m, env=Environment(hub_height=z, weight=W)) for z in (4.0, 2.0, 0.5, -1.0)]
    assert near == pytest.approx([0.5 * W * 4 / 3] * 4, rel=1e-12)  # clipped at z/R = 0.5
    t = 0.5 * W
    assert m.induced_velocity(t, ENV) == pytest.approx(math.sqrt(t / (2 * 1.225 * math.pi * 64)), rel=1e-12)
    with pytest.raises(RotorModelError, match="above 0.25"):
        make_model("momentum-ground-effect", {"radius": 8.0, "z_min_over_R": 0.25})
    with pytest.raises(RotorModelError, match="radius is required"):
        make_model("momentum-ground-effect", {})


def test_spool_down_laws_and_combination():
    for t in (0.0, 0.5, 1.0, 3.0):
        assert spool_factor(t, 2.0, "quadratic") == pytest.approx(1 / (1 + t / 2) ** 2, rel=1e-12)
        assert spool_factor(t, 2.0, "constant") == pytest.approx(max(0, 1 - t / 2) ** 2, rel=1e-12)
    m = make_model("spool-down", {"tau": 2.0, "t_start": 1.0, "fraction": 0.6})
    assert thrust(m, 0.5) == pytest.approx(0.6 * W, rel=1e-12)
    assert thrust(m, 3.0) == pytest.approx(0.6 * W / 4, rel=1e-12)
    g = make_model("spool-down", {"tau": 1.0, "torque": "constant", "base": "momentum-ground-effect",
                                  "radius": 8.0, "fraction": 0.5})
    env = Environment(hub_height=8.0, weight=W)
    assert thrust(g, 0.5, env) == pytest.approx(0.5 * W * ground_effect_factor(1.0, 0.5) * 0.25, rel=1e-12)
    assert thrust(g, 2.0, env) == 0.0
    with pytest.raises(RotorModelError, match="torque must be"):
        make_model("spool-down", {"tau": 1.0, "torque": "linear"})


def test_scene_rotor_errors_name_the_table():
    base = {"tank": {"size": [2.0, 2.0]}, "fluid": [{"min": [0, 0], "max": [2, 1]}],
            "sph": {"dp": 0.05}, "body": [{"size": [0.2, 0.2], "center": [1, 1.5], "density": 500}]}
    with pytest.raises(SceneError, match="rotor: rotor model 'constant-fraction': .*exceeds"):
        parse_scene(base | {"rotor": {"fraction": 0.9}}, "t")
    with pytest.raises(SceneError, match="unknown rotor model 'nope'"):
        parse_scene(base | {"rotor": {"model": "nope"}}, "t")
    with pytest.raises(SceneError, match="needs a \\[\\[body\\]\\]"):
        parse_scene({k: v for k, v in base.items() if k != "body"} | {"rotor": {}}, "t")


PLUGIN = '''
import atexit
import os
import sys

import numpy as np


def _goodbye(path):
    with open(path, "a") as f:
        f.write(" ".join(os.path.basename(a) for a in sys.argv) + "\\n")


class HalfLift:
    """A third-party rotor model: half the weight, straight up. It tidies up at exit (to the
    file DITCH_TEST_ATEXIT names, when set)."""

    def initialise(self, params):
        self.gain = float(params.get("gain", 0.5))
        if os.environ.get("DITCH_TEST_ATEXIT"):
            atexit.register(_goodbye, os.environ["DITCH_TEST_ATEXIT"])

    def step(self, t, dt, state, env):
        return np.array([0.0, 0.0, self.gain * env.weight]), np.zeros(3)


class Broken:
    def initialise(self, params):
        raise RuntimeError("licence server unreachable")

    def step(self, t, dt, state, env):
        return None
'''


@pytest.fixture
def plugin_env(tmp_path):
    """A distribution installed on a path of its own: module + dist-info with entry points."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "ditch_test_rotor.py").write_text(PLUGIN)
    info = site / "ditch_test_rotor-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: ditch-test-rotor\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(
        "[ditchsim.rotor_models]\nhalf-lift = ditch_test_rotor:HalfLift\n"
        "broken = ditch_test_rotor:Broken\nmissing = ditch_test_rotor_gone:Model\n")
    env = dict(os.environ, PYTHONPATH=str(site) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return env


def ditch(env, *args):
    return subprocess.run([sys.executable, "-m", "services.cli", *args], capture_output=True,
                          text=True, env=env, timeout=300)


def test_plugin_is_listed_and_used_by_run(plugin_env, tmp_path):
    r = ditch(plugin_env, "rotor", "list")
    assert r.returncode == 0 and "half-lift" in r.stdout and "ditch-test-rotor" in r.stdout
    src = open(os.path.join(os.path.dirname(__file__), "..", "services", "scene", "scenes", "cube-drop-2d.toml")).read()
    scene = tmp_path / "plugin.toml"
    scene.write_text(src + '\n[rotor]\nmodel = "half-lift"\ngain = 0.5\n')
    marks = tmp_path / "atexit.txt"
    r = ditch(dict(plugin_env, DITCH_TEST_ATEXIT=str(marks)), "run", str(scene), "--dp", "0.1",
              "--end", "0.1", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert "recorder, sph, body, rotor" in r.stdout
    log = half_weight_fall_log(r.stdout)  # half the weight carried: a fall at g/2
    # the plugin's at-exit work ran in the rotor service too (which skips the interpreter's
    # teardown, services/cosim/worker.py, but not that)
    assert "worker.py rotor -" in marks.read_text().splitlines(), marks.read_text()
    # and the same plugin drives a replay of that log
    r = ditch(plugin_env, "replay", log, "--rotor", "half-lift", "--param", "gain=0.5", "--out",
              str(tmp_path / "replayed.mcap"))
    assert r.returncode == 0 and "new loads identical: True" in r.stdout, r.stdout + r.stderr


def test_broken_plugins_are_named(plugin_env, tmp_path):
    src = open(os.path.join(os.path.dirname(__file__), "..", "services", "scene", "scenes", "cube-drop-2d.toml")).read()
    for model, why in (("broken", "licence server unreachable"), ("missing", "failed to import")):
        scene = tmp_path / f"{model}.toml"
        scene.write_text(src + f'\n[rotor]\nmodel = "{model}"\n')
        r = ditch(plugin_env, "run", str(scene), "--out", str(tmp_path))
        assert r.returncode == 2 and f"'{model}'" in r.stderr and why in r.stderr, r.stderr
        assert "Traceback" not in r.stderr


def test_module_class_path_needs_no_entry_point(plugin_env, tmp_path):
    code = ("from rotor import make_model, Environment\n"
            "m = make_model('ditch_test_rotor:HalfLift', {'gain': 0.25})\n"
            "print(m.step(0.0, 0.0, None, Environment(hub_height=1.0, weight=100.0))[0][2])\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=plugin_env)
    assert r.returncode == 0 and float(r.stdout) == 25.0, r.stderr


def test_the_rotor_process_loads_no_compiled_code(tmp_path):
    """The rotor service's set-up and steps are numpy (rigid_body.rotation): its process never
    pays numba's first load (~0.4 s of CPU, on the first step's critical path). In a fresh
    interpreter, after the helicopter scene's rotor has run a step with its state: no numba
    function compiled or loaded from the cache."""
    code = ("import gc; from services.scene import load_scene; "
            "from services.assemble.bodies import rigid_body_of; "
            "from services.assemble.rotor import rotor_of; "
            "s = load_scene('heli-drop-calm'); body, st = rigid_body_of(s.bodies[0], s.dim); "
            "w = rotor_of(s, body); w(0.0, st, 0.1, None); w(1e-3, st, 0.1, None); "
            "from numba.core.dispatcher import Dispatcher; "
            "print(sorted(d.py_func.__qualname__ for d in gc.get_objects() "
            "if isinstance(d, Dispatcher) and d.overloads))")
    root = os.path.join(os.path.dirname(__file__), "..")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         cwd=root, env=dict(os.environ, DITCH_CACHE_DIR=str(tmp_path)))
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", out.stdout
