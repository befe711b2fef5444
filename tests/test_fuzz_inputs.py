"""Property-based tests (hypothesis) of every door that takes input (issue 15): malformed
scenes, meshes and messages get a clear error naming the problem (`ditch` exit 2, "ditch:
error: ..." naming the key or the file), never a traceback.

Scenes: a built-in scene with one value anywhere in it replaced by one of a type the key cannot
take (a string or a table for a number, NaN or infinity, a number for a string, a vector of the
wrong length or holding a string, ...), written as TOML and given to `ditch scene show`.
Meshes: an STL file of random bytes, a binary STL whose triangle count lies, or triangles with
NaN, infinite or degenerate vertices, as the fuselage of heli-drop-calm. Messages: random bytes
on every step key, decoded as the services decode them.

Run with -s to see how many cases each tried."""
import math
import struct
import tomllib
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings, strategies as st

import schemas
from services.cli import main
from services.cosim import keys

SCENES = Path(__file__).parents[1] / "services" / "scene" / "scenes"
BASES = ("cube-drop-2d", "floating-cube-2d", "wedge-entry-2d", "heli-drop-calm")
TRIED = {}

FUZZ = settings(max_examples=150, deadline=None, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


@pytest.fixture(scope="module", autouse=True)
def report():
    yield
    print("\nhypothesis cases tried:", ", ".join(f"{k} {v}" for k, v in TRIED.items()))


def _count(name):
    TRIED[name] = TRIED.get(name, 0) + 1


def _leaves(data, path=()):
    """(path, value) of every scalar or vector in a scene dict (tables and arrays of tables
    descended into)."""
    if isinstance(data, dict):
        for k, v in data.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(data, list) and data and all(isinstance(v, dict) for v in data):
        for i, v in enumerate(data):
            yield from _leaves(v, path + (i,))
    else:
        yield path, data


def _bad_values(value):
    """Values of a type the key holding `value` cannot take."""
    text = st.text(min_size=1, max_size=8).filter(lambda s: s.strip() and "\0" not in s)
    table = st.just({"x": 1})
    if isinstance(value, bool):
        return st.one_of(text, st.integers(-5, 5), st.just([True]), table)
    if isinstance(value, (int, float)):
        return st.one_of(text, st.just(math.nan), st.just(math.inf), st.just(-math.inf),
                         st.booleans(), st.just([1.0, 2.0]), table)
    if isinstance(value, str):
        return st.one_of(st.integers(-5, 5), st.floats(allow_nan=False), st.booleans(),
                         st.just(["a"]), table)
    if isinstance(value, list) and value and all(isinstance(v, (int, float)) and
                                                 not isinstance(v, bool) for v in value):
        n = len(value)
        return st.one_of(st.just(value + [0.0]), st.just(value[:-1]) if n > 1 else st.just([]),
                         st.just([math.nan] * n), st.just(["a"] * n), st.just(1.0), table)
    return st.one_of(text, st.just(math.nan), table)


FREE_TEXT = {"name", "description"}   # any string is a valid value there


@st.composite
def broken_scene(draw):
    base = draw(st.sampled_from(BASES))
    data = tomllib.loads((SCENES / f"{base}.toml").read_text())
    data.setdefault("checkpoint", {"every_steps": 100, "every_minutes": 10.0})
    leaves = [(p, v) for p, v in _leaves(data) if p[-1] not in FREE_TEXT
              and not (isinstance(v, list) and v and isinstance(v[0], dict))]
    path, value = draw(st.sampled_from(leaves))
    bad = draw(_bad_values(value))
    node = data
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = bad
    return base, path, value, bad, data


def _key_words(path):
    """Words of the path an error must name: the key, or (for a vector) the key[index]."""
    return [str(k) for k in path if isinstance(k, str)][-1:]


@FUZZ
@given(case=broken_scene())
def test_a_scene_with_a_value_of_the_wrong_type_is_exit_2_naming_the_key(case, tmp_path, capsys):
    base, path, value, bad, data = case
    _count("scenes")
    f = tmp_path / "scene.toml"
    text = tomli_w.dumps(data)
    if base == "heli-drop-calm":  # keep the mesh reachable from the temporary folder
        text = text.replace("../meshes/", str(SCENES.parent / "meshes") + "/")
    f.write_text(text)
    rc = main(["scene", "show", str(f)])
    err = capsys.readouterr().err
    where = ".".join(map(str, path))
    assert rc == 2, f"{where}: {value!r} -> {bad!r} was accepted"
    assert err.startswith("ditch: error:") and "Traceback" not in err, err
    assert any(w in err for w in _key_words(path)), f"{where} = {bad!r}: {err}"


def _binary_stl(triangles, count=None):
    head = b"fuzz".ljust(80, b"\0")
    body = b"".join(struct.pack("<12fH", 0, 0, 0, *tri, 0) for tri in triangles)
    return head + struct.pack("<I", len(triangles) if count is None else count) + body


coords = st.floats(-1.0, 1.0, allow_nan=False, width=32)
weird = st.sampled_from([math.nan, math.inf, -math.inf, 1e30])
triangle = st.lists(coords, min_size=9, max_size=9)


@st.composite
def broken_mesh(draw):
    kind = draw(st.sampled_from(["bytes", "count", "nonfinite", "degenerate", "ascii"]))
    if kind == "bytes":
        return kind, draw(st.binary(min_size=0, max_size=400))
    tris = draw(st.lists(triangle, min_size=1, max_size=12))
    if kind == "count":
        return kind, _binary_stl(tris, count=len(tris) + draw(st.integers(1, 1000)))
    if kind == "nonfinite":
        i, j = draw(st.integers(0, len(tris) - 1)), draw(st.integers(0, 8))
        tris[i][j] = draw(weird)
        return kind, _binary_stl(tris)
    if kind == "degenerate":  # every triangle with a repeated vertex: no area, no volume
        return kind, _binary_stl([t[:3] * 3 for t in tris])
    words = draw(st.lists(st.sampled_from(["solid", "facet", "normal", "vertex", "endloop",
                                           "outer", "loop", "1.0", "nan", "x"]), max_size=40))
    return kind, ("solid fuzz\n" + " ".join(words) + "\n").encode()


@FUZZ
@given(case=broken_mesh())
def test_a_broken_mesh_is_exit_2_naming_the_file(case, tmp_path, capsys):
    kind, blob = case
    _count("meshes")
    mesh = tmp_path / "fuzz.stl"
    mesh.write_bytes(blob)
    text = (SCENES / "heli-drop-calm.toml").read_text().replace(
        '"../meshes/generic_fuselage.stl"', f'"{mesh}"')
    f = tmp_path / "scene.toml"
    f.write_text(text)
    rc = main(["scene", "show", str(f)])
    err = capsys.readouterr().err
    assert rc == 2, f"{kind} mesh accepted"
    assert err.startswith("ditch: error:") and "Traceback" not in err, err
    assert "fuzz.stl" in err, err


@settings(max_examples=300, deadline=None, database=None, derandomize=True)
@given(topic=st.sampled_from(sorted(keys.TOPICS)), data=st.binary(max_size=200))
def test_random_bytes_on_a_step_key_decode_or_are_refused_naming_the_key(topic, data):
    _count("messages")
    cls = keys.TOPICS[topic]
    key = keys.key("rfuzz", *topic)
    try:
        msg = schemas.decode(cls, data, key)
    except schemas.DecodeError as e:
        assert key in str(e) and cls.DESCRIPTOR.full_name in str(e)
    else:
        assert isinstance(msg, cls)  # bytes that happen to be a valid message
