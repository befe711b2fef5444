"""Input at the command line and in scene files that used to get through or end in a traceback
(issue 15, item 6, the parts done): each is refused with exit 2 and a message naming it."""
import pytest

from services.cli import main
from services.scene import SceneError, load_scene, parse_scene


def _scene(**over):
    data = {"tank": {"size": [1.0, 1.0]}, "fluid": [{"min": [0.0, 0.0], "max": [0.5, 0.5]}],
            "sph": {"dp": 0.05}, "time": {"end": 0.01}}
    data.update(over)
    return data


@pytest.mark.parametrize("args,text", [
    (["run", "cube-drop-2d", "--dp", "0"], "sph.dp: must be positive"),
    (["run", "cube-drop-2d", "--end", "0"], "time.end: must be positive"),
    (["run", "cube-drop-2d", "--deadline", "0"], "--deadline must be a positive"),
    (["run", "cube-drop-2d", "--deadline", "-5"], "--deadline must be a positive"),
    (["run", "cube-drop-2d", "--deadline", "nan"], "--deadline must be a positive"),
    (["run", "cube-drop-2d", "--set", "tank.size.x=3"], "'size' is not a table"),
])
def test_bad_command_lines_are_refused_naming_the_argument(args, text, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert text in err and "Traceback" not in err


def test_out_that_is_a_file_or_unwritable_is_refused(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    assert main(["run", "cube-drop-2d", "--end", "0.01", "--out", str(f)]) == 2
    assert "is not a folder" in capsys.readouterr().err
    assert main(["run", "cube-drop-2d", "--end", "0.01", "--out", "/proc/ditch-out"]) == 2
    assert "cannot write the run folder" in capsys.readouterr().err


def test_a_binary_scene_file_is_refused(tmp_path):
    f = tmp_path / "scene.toml"
    f.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe\x00")
    with pytest.raises(SceneError, match="cannot be read as a TOML text file"):
        load_scene(str(f))


@pytest.mark.parametrize("name", ["../../escaped", "/abs/path", "a/b", "..", "-rf"])
def test_a_scene_name_cannot_leave_the_output_folder(name):
    with pytest.raises(SceneError, match="name: .*names the run folder"):
        parse_scene(_scene(name=name))


def test_overlapping_fluid_blocks_are_refused_and_touching_ones_accepted():
    with pytest.raises(SceneError, match=r"fluid\[1\]: overlaps fluid\[0\]"):
        parse_scene(_scene(fluid=[{"min": [0.0, 0.0], "max": [0.5, 0.5]},
                                  {"min": [0.25, 0.0], "max": [0.75, 0.5]}]))
    with pytest.raises(SceneError, match=r"fluid\[1\]: overlaps fluid\[0\]"):
        parse_scene(_scene(fluid=[{"min": [0.0, 0.0], "max": [0.5, 0.5]}] * 2))
    ok = parse_scene(_scene(fluid=[{"min": [0.0, 0.0], "max": [0.5, 0.5]},
                                   {"min": [0.5, 0.0], "max": [1.0, 0.25]}]))
    assert len(ok.fluid) == 2


def test_a_body_above_the_domain_top_is_bad_input_not_an_unstable_run():
    with pytest.raises(SceneError, match=r"body\[0\]\.center: .*above the domain top"):
        parse_scene(_scene(body=[{"shape": "box", "size": [0.1, 0.1], "center": [0.5, 1.98],
                                  "density": 500.0}]))


@pytest.mark.parametrize("params,text", [
    ({"fraction": float("nan")}, "fraction must be finite"),
    ({"fraction": "0.5"}, "fraction must be a number"),
    ({"fraction": True}, "fraction must be a number"),
    ({"fraction": 0.9, "allow_above_cap": "false"}, "allow_above_cap must be true or false"),
])
def test_rotor_parameters_are_type_checked(params, text):
    from rotor import RotorModelError, make_model
    with pytest.raises(RotorModelError, match=text):
        make_model("constant-fraction", params)
    with pytest.raises(SceneError, match=text):
        parse_scene(_scene(body=[{"shape": "box", "size": [0.1, 0.1], "center": [0.5, 0.8],
                                  "density": 500.0}], rotor={"model": "constant-fraction", **params}))


PLUGIN = '''
import math

class _Base:
    def initialise(self, params):
        pass

class Raises(_Base):
    def step(self, t, dt, state, env):
        raise ValueError("boom from the plugin")

class WrongShape(_Base):
    def step(self, t, dt, state, env):
        return (1.0, 2.0)

class NotFinite(_Base):
    def step(self, t, dt, state, env):
        return [0.0, 0.0, math.nan], [0.0, 0.0, 0.0]
'''


def _rotor_scene(tmp_path, model):
    (tmp_path / "badplug.py").write_text(PLUGIN)
    f = tmp_path / "scene.toml"
    f.write_text(f"""
[tank]
size = [1.0, 1.0]
[[fluid]]
min = [0.0, 0.0]
max = [1.0, 0.5]
[[body]]
shape = "box"
size = [0.2, 0.1]
center = [0.5, 0.7]
density = 500.0
[rotor]
model = "badplug:{model}"
[sph]
dp = 0.05
[time]
end = 0.02
output_every = 0.01
""")
    return str(f)


@pytest.mark.parametrize("model,text", [
    ("Raises", "failed at t = 0 s: ValueError: boom from the plugin"),
    ("WrongShape", "returned (1.0, 2.0); expected (force, moment)"),
    ("NotFinite", "non-finite wrench"),
])
def test_a_failing_rotor_plugin_is_named_with_its_own_message(tmp_path, monkeypatch, capsys,
                                                              model, text):
    monkeypatch.syspath_prepend(str(tmp_path))
    assert main(["run", _rotor_scene(tmp_path, model), "--in-process"]) == 4
    err = capsys.readouterr().err
    assert f"rotor model 'badplug:{model}'" in err and text in err and "Traceback" not in err


def test_a_failing_rotor_plugin_over_the_stack_is_reported_with_its_message(tmp_path):
    import os
    import subprocess
    import sys
    env = dict(os.environ, PYTHONPATH=str(tmp_path) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-m", "services.cli", "run", _rotor_scene(tmp_path, "Raises"),
                        "--out", str(tmp_path / "out")], capture_output=True, text=True,
                       timeout=300, env=env)
    assert r.returncode == 4, r.stderr
    assert "'rotor'" in r.stderr and "boom from the plugin" in r.stderr


def test_a_mesh_repair_is_said_and_a_guessing_one_needs_repair_true(tmp_path, capsys):
    import numpy as np
    import trimesh
    box = trimesh.creation.box(extents=(0.3, 0.2, 0.2))
    corner = trimesh.Trimesh(box.vertices, box.faces[~np.any(box.faces == 0, axis=1)], process=False)
    corner.export(tmp_path / "corner.stl")
    flat = trimesh.Trimesh(box.vertices, box.faces[:-1], process=False)
    flat.export(tmp_path / "flat.stl")
    data = {"tank": {"size": [1.0, 1.0, 1.0]}, "fluid": [{"min": [0, 0, 0], "max": [1, 1, 0.4]}],
            "sph": {"dp": 0.05}, "time": {"end": 0.01}}
    body = {"shape": "stl", "center": [0.5, 0.5, 0.7], "density": 500.0}
    with pytest.raises(SceneError, match=r"body\[0\]\.file: .*not all flat.*repair = true"):
        parse_scene({**data, "body": [{**body, "file": str(tmp_path / "corner.stl")}]})
    s = parse_scene({**data, "body": [{**body, "file": str(tmp_path / "corner.stl"), "repair": True}]})
    assert s.bodies[0].shape.values["repair"] is True
    assert "note:" in capsys.readouterr().err
    parse_scene({**data, "body": [{**body, "file": str(tmp_path / "flat.stl")}]})
    assert "filled 1 flat hole(s)" in capsys.readouterr().err
    with pytest.raises(SceneError, match=r"body\[0\]\.repair: expected true or false"):
        parse_scene({**data, "body": [{**body, "file": str(tmp_path / "corner.stl"), "repair": "yes"}]})
