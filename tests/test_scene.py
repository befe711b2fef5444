"""Scene files: defaults, and bad input refused with the key path and reason."""
import copy
import tomllib

import pytest

from sph_engine.solver import scheme_of
from services.scene import SceneError, builtin_scenes, load_scene, parse_scene, scene_to_dict, to_toml

GOOD = {
    "tank": {"size": [1.0, 1.0]},
    "fluid": [{"min": [0.0, 0.0], "max": [0.5, 0.5]}],
    "sph": {"dp": 0.05},
}


def bad(change, path):
    data = copy.deepcopy(GOOD)
    change(data)
    with pytest.raises(SceneError) as e:
        parse_scene(data, "t.toml")
    assert f"t.toml: {path}" in str(e.value)
    return str(e.value)


def test_defaults_resolved():
    s = parse_scene(copy.deepcopy(GOOD), "t.toml")
    assert s.dim == 2 and s.sph.kernel == "wendland" and s.sph.gravity == (0.0, -9.81)
    assert s.sph.c0 == pytest.approx(10 * (2 * 9.81 * 0.5) ** 0.5)
    assert s.wall_layers == 3  # ceil(2 * 1.3)


def test_unknown_key():
    msg = bad(lambda d: d["sph"].update(kernal="cubic"), "sph.kernal")
    assert "unknown key" in msg and "kernel" in msg


def test_wrong_type_and_choice():
    bad(lambda d: d["sph"].update(dp="small"), "sph.dp")
    assert "not one of" in bad(lambda d: d["sph"].update(kernel="spline"), "sph.kernel")
    assert "mdbc" in bad(lambda d: d.update(boundary={"method": "ghost"}), "boundary.method")


def test_boundary_method_reaches_the_solver_and_round_trips():
    data = copy.deepcopy(GOOD)
    data["boundary"] = {"method": "mdbc"}
    s = parse_scene(data, "t.toml")
    assert s.boundary.method == "mdbc" and s.sph.boundary_method == "mdbc" and scheme_of(s.sph).mdbc
    again = parse_scene(tomllib.loads(to_toml(scene_to_dict(s))), "t.toml")
    assert again == s
    assert scheme_of(parse_scene(copy.deepcopy(GOOD), "t.toml").sph).mdbc is False


def test_non_positive_spacing():
    assert "positive" in bad(lambda d: d["sph"].update(dp=0.0), "sph.dp")
    bad(lambda d: d["sph"].update(dp=-0.1), "sph.dp")


def test_fluid_outside_tank():
    assert "outside the tank" in bad(lambda d: d["fluid"][0].update(max=[1.5, 0.5]), "fluid[0]")
    bad(lambda d: d["fluid"][0].update(min=[0.0]), "fluid[0].min")


def test_too_much_memory():
    msg = bad(lambda d: d["sph"].update(dp=1e-5), "sph.dp")
    assert "GiB" in msg and "particles" in msg


def test_builtin_scenes_load_and_show_roundtrip():
    names = builtin_scenes()
    assert {"hydrostatic-2d", "dam-break-2d", "dam-break-3d"} <= set(names)
    for name in names:
        s = load_scene(name)
        text = to_toml(scene_to_dict(s))
        again = parse_scene(tomllib.loads(text), "shown.toml")
        assert again.sph == s.sph and again.fluid == s.fluid and again.boundary == s.boundary


def test_missing_file_and_bad_toml(tmp_path):
    with pytest.raises(SceneError, match="no such scene"):
        load_scene(str(tmp_path / "nope.toml"))
    f = tmp_path / "broken.toml"
    f.write_text("[tank\nsize = 1")
    with pytest.raises(SceneError, match="not valid TOML"):
        load_scene(str(f))
