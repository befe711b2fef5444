"""The run log opens in Foxglove as a ditching, with no plugin: the body's shape once as a
foxglove.SceneUpdate in frame "body" (moved by the recorded world -> body FrameTransform), water
particles with per-point pressure and speed to colour by, every channel protobuf with its schema,
and the MCAP sequence the step on every channel (the Foxglove messages carry no step: their
publishers attach it). Checked with the Python mcap reader here, and with the TypeScript
@mcap/core reader plus protobufjs (what Foxglove decodes with) in the slow test."""
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

import schemas
from services.cosim import keys
from services.cosim.body import DEPTH_2D, scene_message
from services.cosim.recorder import McapLog, _times
from services.cosim.sph import POINT_FIELDS, point_cloud
from services.logs.read import metadata, point_fields, records

JS = Path(__file__).parent / "js"
OVERRIDES = {"sph.dp": 0.08, "time.end": 0.05}  # 6 particle frames, ~150 steps


# --- the checks, with the Python reader ------------------------------------------------------

def read_channels(path) -> dict:
    """topic -> {schema, schema_encoding, message_encoding, seq, log_time, msgs} with only mcap and
    mcap-protobuf-support (every channel of the summary, also one without messages)."""
    out = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for ch in summary.channels.values():
            s = summary.schemas.get(ch.schema_id)
            out[ch.topic] = dict(schema=s.name if s else None, schema_encoding=s.encoding if s else None,
                                 message_encoding=ch.message_encoding, seq=[], log_time=[], msgs=[])
        for _, channel, message, msg in reader.iter_decoded_messages(log_time_order=False):
            c = out[channel.topic]
            c["seq"].append(message.sequence)
            c["log_time"].append(message.log_time)
            c["msgs"].append(msg)
    return out


def _stamp(msg):
    """Sim time [ns] of a decoded message: sim_time, or a Foxglove timestamp."""
    if hasattr(msg, "sim_time"):
        return int(round(msg.sim_time * 1e9))
    if hasattr(msg, "timestamp"):
        return msg.timestamp.ToNanoseconds()
    return None


def log_problems(chans) -> list:
    """What would trip a Foxglove user in a log (the properties tests/js/check_log.js checks)."""
    problems = []

    def end(suffix):
        return next((t for t in chans if t.endswith(suffix)), None)

    for topic, c in chans.items():
        if c["schema"] is None or c["schema_encoding"] != "protobuf" or c["message_encoding"] != "protobuf":
            problems.append(f"{topic}: schema {c['schema']} ({c['schema_encoding']}), messages {c['message_encoding']}")
        steps = [m.step for m in c["msgs"] if hasattr(m, "step")]
        if len(steps) == len(c["msgs"]) and steps != c["seq"]:
            problems.append(f"{topic}: sequences are not the steps")
    state = end("/body/state")
    if state is None:
        return problems + ["no /body/state channel"]
    st = chans[state]
    step_time = {m.step: _stamp(m) for m in st["msgs"]}
    epoch = st["log_time"][0] - _stamp(st["msgs"][0])
    for topic, c in chans.items():
        stamps = [_stamp(m) for m in c["msgs"]]
        if None not in stamps and any(abs(lt - epoch - t) > 1 for lt, t in zip(c["log_time"], stamps)):
            problems.append(f"{topic}: log_time is not the run epoch + sim time")
    for suffix in ("/sph/particles", "/body/frame"):
        topic = end(suffix)
        if topic is None:
            problems.append(f"no {suffix} channel")
            continue
        c = chans[topic]
        for i, (k, m) in enumerate(zip(c["seq"], c["msgs"])):
            if i > 0 and (k < c["seq"][i - 1] or k <= 0):
                problems.append(f"{topic}: sequence {k} at message {i} after {c['seq'][i - 1]}")
            elif k not in step_time or abs(step_time[k] - _stamp(m)) > 1:
                problems.append(f"{topic}: message {i} has sequence {k}, not the step of its time")
    scene = end("/body/scene")
    if scene is None:
        problems.append("no /body/scene channel")
    else:
        c = chans[scene]
        if c["schema"] != "foxglove.SceneUpdate" or len(c["msgs"]) != 1:
            problems.append(f"{scene}: {len(c['msgs'])} {c['schema']} messages, not one SceneUpdate")
        for m in c["msgs"]:
            for e in m.entities:
                if e.frame_id != "body" or not e.frame_locked:
                    problems.append(f"{scene}: entity {e.id} in {e.frame_id!r}, frame_locked {e.frame_locked}")
    return problems


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    from services.cosim.launcher import launch
    res = launch("cube-drop-2d", OVERRIDES, out_dir=str(tmp_path_factory.mktemp("foxglove")), quiet=True)
    assert res.ok, res.message
    return res.log


@pytest.fixture(scope="module")
def doctored(log, tmp_path_factory):
    """The log rewritten as the recorder wrote it before the step attachment (particle frames at
    sequence 0), with the shape published twice: both checkers must object."""
    recs, complete = records(log)
    assert complete
    out = tmp_path_factory.mktemp("doctored") / "run.mcap"
    w = McapLog(out, metadata(log))
    for r in recs:
        cls = keys.message_class(r.topic)
        seq = 0 if r.topic.endswith("/sph/particles") else r.sequence
        for _ in range(2 if r.topic.endswith("/body/scene") else 1):
            w.write(r.topic, r.data, r.log_time, seq, cls)
    w.close()
    return out


def test_log_reads_as_foxglove_expects(log):
    chans = read_channels(log)
    assert log_problems(chans) == []
    topics = {t.split("/", 2)[2]: c for t, c in chans.items()}
    assert {"sph/particles", "body/frame", "body/scene", "body/state"} <= set(topics)
    (scene,) = topics["body/scene"]["msgs"]
    (entity,) = scene.entities
    (cube,) = entity.cubes
    assert (cube.size.x, cube.size.y, cube.size.z) == (0.5, DEPTH_2D, 0.5)  # the 2D box, x-z
    frames = topics["sph/particles"]
    assert len(frames["msgs"]) == 6 and frames["seq"][0] == 0
    assert frames["seq"] == topics["body/frame"]["seq"]  # the same output steps
    first = point_fields(frames["msgs"][0], POINT_FIELDS)
    # still water at t = 0: the Tait pressure is hydrostatic below the surface at z = 1.5 m
    assert np.allclose(first[:, 3], 1000.0 * 9.81 * (1.5 - first[:, 2]), rtol=1e-3, atol=5.0)
    assert np.all(first[:, 4] == 0.0) and np.all(first[:, 1] == 0.0)
    last = point_fields(frames["msgs"][-1], POINT_FIELDS)
    assert np.all(np.isfinite(last)) and last[:, 4].max() > 0.0


def test_the_checks_catch_a_step_less_log(doctored):
    problems = log_problems(read_channels(doctored))
    assert any("particles: sequence 0 at message 1" in p for p in problems), problems
    assert any("body/scene: 2 foxglove.SceneUpdate messages" in p for p in problems), problems
    assert not any("body/frame" in p for p in problems)  # only what was spoilt


# --- the pieces -------------------------------------------------------------------------------

def test_step_attachment_is_the_sequence_of_a_step_less_message():
    import zenoh
    from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
    att = keys.step_attachment(1234)
    assert len(att) == 8 and keys.attachment_step(zenoh.ZBytes(att)) == 1234
    assert keys.attachment_step(None) is None and keys.attachment_step(b"\x01\x02") is None
    pc = PointCloud()
    pc.timestamp.FromNanoseconds(250_000_000)
    assert _times(pc, 10**18, 77) == (10**18 + 250_000_000, 77)
    assert _times(pc, 10**18) == (10**18 + 250_000_000, 0)
    # a message's own step wins over an attachment
    assert _times(schemas.BodyState(step=5, sim_time=0.25), 10**18, 9) == (10**18 + 250_000_000, 5)
    assert keys.message_class("ditch/r/body/scene").DESCRIPTOR.full_name == "foxglove.SceneUpdate"


def test_point_fields_reads_by_offset_not_by_shape():
    from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField as F
    from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
    # speed first, a pad byte, then x y z as float64: 29 bytes a point
    dt = np.dtype({"names": ["speed", "x", "y", "z"], "formats": ["<f4", "<f8", "<f8", "<f8"],
                   "offsets": [0, 5, 13, 21], "itemsize": 29})
    a = np.zeros(3, dt)
    a["speed"], a["x"], a["y"], a["z"] = [1, 2, 3], [0.1, 0.2, 0.3], [4, 5, 6], [7, 8, 9]
    pc = PointCloud(point_stride=29, data=a.tobytes())
    for name, off, typ in (("speed", 0, F.FLOAT32), ("x", 5, F.FLOAT64), ("y", 13, F.FLOAT64), ("z", 21, F.FLOAT64)):
        pc.fields.add(name=name, offset=off, type=typ)
    xyz = point_fields(pc)
    assert xyz.shape == (3, 3) and np.array_equal(xyz[:, 0], [0.1, 0.2, 0.3]) and np.array_equal(xyz[:, 2], [7, 8, 9])
    assert np.array_equal(point_fields(pc, ("speed",))[:, 0], [1, 2, 3])
    with pytest.raises(ValueError, match="no field"):
        point_fields(pc, ("pressure",))


def test_point_cloud_carries_the_tait_pressure_and_speed():
    from services.assemble.run import build_run
    from services.scene import load_scene
    from sph_engine.kinds import FLUID
    run = build_run(load_scene("cube-drop-2d", {"sph.dp": 0.1}))
    fluid = run.p.kind == FLUID
    run.p.vel[:, fluid] = np.array([[3.0], [4.0]])  # |v| = 5
    run.p.rho[fluid] *= 1.01
    pc = point_cloud(run)
    assert pc.point_stride == 4 * len(POINT_FIELDS) == len(pc.data) // int(fluid.sum())
    assert [f.name for f in pc.fields][:3] == ["x", "y", "z"]
    pts = point_fields(pc, POINT_FIELDS)
    o = run.opts
    expect = run.b * ((run.p.rho[fluid] / o.rho0) ** o.gamma - 1.0)
    assert np.allclose(pts[:, 3], expect, rtol=1e-6) and np.allclose(pts[:, 4], 5.0)
    assert np.array_equal(pts[:, [0, 2]], run.p.pos[:, fluid].T.astype(np.float32))


def _rotate(q, v):
    w, x, y, z = q
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    return r @ np.asarray(v, float)


def test_scene_message_draws_every_registered_shape():
    from services.scene import load_scene
    from sph_engine.shapes import SHAPES
    heli = load_scene("heli-drop-calm").bodies[0].shape
    made = {"box": SHAPES["box"](2, size=(0.5, 0.3)), "circle": SHAPES["circle"](2, radius=0.2),
            "sphere": SHAPES["sphere"](3, radius=0.3), "stl": heli,
            "polygon": SHAPES["polygon"](2, [[0, 0], [1, 0], [1, 1], [0.5, 0.4], [0, 1], [0, 0]]),
            "wedge": SHAPES["wedge"](2, 30.0, 0.4),
            "cylinder": SHAPES["cylinder"](3, 0.1, 0.5, "x"),
            "wedge_prism": SHAPES["wedge_prism"](3, 20.0, 0.4, 0.8)}
    assert set(made) == set(SHAPES)  # a new shape: say here how it is drawn
    for name, shape in made.items():
        sent = scene_message(shape, shape.dim)
        msg = type(sent).FromString(sent.SerializeToString())  # what a subscriber decodes
        (e,) = msg.entities
        assert e.frame_id == "body" and e.frame_locked and not e.HasField("lifetime")
        prims = [p for kind in ("cubes", "spheres", "cylinders", "triangles") for p in getattr(e, kind)]
        assert len(prims) == 1 and prims[0].color.a > 0
        q = prims[0].pose.orientation
        assert np.isclose(q.w ** 2 + q.x ** 2 + q.y ** 2 + q.z ** 2, 1.0)
        assert dict((kv.key, kv.value) for kv in e.metadata)["shape"] == name
    e = scene_message(made["box"], 2).entities[0]
    assert (e.cubes[0].size.x, e.cubes[0].size.y, e.cubes[0].size.z) == (0.5, DEPTH_2D, 0.3)
    c = scene_message(made["circle"], 2).entities[0].cylinders[0]
    o = c.pose.orientation
    # Foxglove's cylinder axis (z) turned onto the 2D disc's axis (y); a radius, not a cone
    assert np.allclose(_rotate((o.w, o.x, o.y, o.z), [0, 0, 1]), [0, 1, 0])
    assert (c.size.x, c.size.z, c.bottom_scale, c.top_scale) == (0.4, DEPTH_2D, 1.0, 1.0)
    assert scene_message(made["sphere"], 3).entities[0].spheres[0].size.y == 0.6
    # the section shapes as closed, outward-wound meshes of the right volume
    import trimesh
    for name in ("polygon", "wedge", "cylinder", "wedge_prism"):
        t = scene_message(made[name], made[name].dim).entities[0].triangles[0]
        mesh = trimesh.Trimesh(np.array([[p.x, p.y, p.z] for p in t.points]),
                               np.asarray(t.indices).reshape(-1, 3), process=False)
        assert mesh.is_watertight and mesh.volume > 0, name
        depth = DEPTH_2D if made[name].dim == 2 else 1.0
        exact = made[name].volume * depth if made[name].dim == 2 else made[name].volume
        assert mesh.volume == pytest.approx(exact, rel=0.01 if name == "cylinder" else 1e-9), name
    t = scene_message(heli, 3).entities[0].triangles[0]
    pts = np.array([[p.x, p.y, p.z] for p in t.points])
    assert np.array_equal(pts, heli.mesh.vertices)  # body axes, CG at the origin, as the physics
    assert list(t.indices) == heli.mesh.faces.ravel().tolist()


# --- the same log through the TypeScript reader ----------------------------------------------

@pytest.fixture(scope="module")
def node():
    """node, with tests/js installed from its lockfile (node_modules is not committed); skips
    when node or npm is missing or the packages cannot be installed (no registry)."""
    node, npm = shutil.which("node"), shutil.which("npm")
    if node is None or npm is None:
        pytest.skip("node and npm are needed for the @mcap/core check (not on PATH)")
    if not all((JS / "node_modules" / "@mcap" / p / "package.json").is_file() for p in ("core", "support")):
        try:
            r = subprocess.run([npm, "ci", "--ignore-scripts", "--no-audit", "--no-fund"], cwd=JS,
                               capture_output=True, text=True, timeout=300)
        except subprocess.TimeoutExpired:
            pytest.skip("npm ci in tests/js took over 300 s (no registry?)")
        if r.returncode != 0:
            pytest.skip(f"npm ci in tests/js failed, @mcap/core not installed: {r.stderr.strip()[-400:]}")
    return node


def _check_with_node(node, path):
    r = subprocess.run([node, str(JS / "check_log.js"), str(path)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode in (0, 1), r.stderr
    return r.returncode, json.loads(r.stdout)


@pytest.mark.slow
def test_typescript_mcap_reader_sees_a_foxglove_log(node, log, doctored):
    rc, out = _check_with_node(node, log)
    assert rc == 0 and out["problems"] == [], out["problems"]
    ch = {t.split("/", 2)[2]: c for t, c in out["channels"].items()}
    assert all(c["schemaEncoding"] == "protobuf" and c["messageEncoding"] == "protobuf" for c in ch.values())
    assert ch["body/scene"]["count"] == 1 and ch["body/scene"]["schema"] == "foxglove.SceneUpdate"
    assert ch["body/scene"]["entities"][0]["cubes"] == 1
    py = {t.split("/", 2)[2]: c for t, c in read_channels(log).items()}
    for k in ("sph/particles", "body/frame", "body/state"):
        assert ch[k]["sequences"] == py[k]["seq"]  # the two readers agree
    seq = ch["sph/particles"]["sequences"]
    assert seq[0] == 0 and all(b > a for a, b in zip(seq, seq[1:]))
    assert [f["name"] for f in ch["sph/particles"]["fields"]] == list(POINT_FIELDS)
    assert ch["sph/particles"]["pointStride"] == 20 and ch["body/frame"]["frames"] == ["world", "body"]
    lo, hi = ch["sph/particles"]["pressureRange"]
    assert 0.0 < hi < 2e4 and lo < hi  # Pa: 1.5 m of water, near hydrostatic this early
    # and the reader is not blind: the doctored log fails it
    rc, bad = _check_with_node(node, doctored)
    assert rc == 1
    assert any("particles: sequence 0 at message 1" in p for p in bad["problems"]), bad["problems"]
    assert any("body/scene: 2 messages" in p for p in bad["problems"]), bad["problems"]
