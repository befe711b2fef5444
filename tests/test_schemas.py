"""Message codecs: a round trip for each message, the embedded schema, clear decode errors; the
committed protoc output is what scripts/gen_schemas.py makes of the .proto now."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest
from google.protobuf import descriptor_pb2

import schemas
from services.cosim.body import frame_message, state_message
from services.cosim.keys import message_class
from services.cosim.recorder import _times
import rigid_body


def roundtrip(msg):
    back = schemas.decode(type(msg), schemas.encode(msg))
    assert back == msg
    return back


def test_body_state_roundtrip_is_exact():
    s = rigid_body.initial_state([1.0 / 3, 0.0, 2.5], v=[0.1, 0.0, -1.524], q=[0.9, 0.1, 0.3, 0.0],
                                 omega=[0.01, -0.2, 0.0])
    back = roundtrip(state_message(7, 0.123456789, s))
    assert back.position.x == 1.0 / 3 and back.step == 7  # float64 on the wire
    assert np.allclose(schemas.as_array(back.orientation), s.q, rtol=0, atol=0)


def test_loads_and_control_and_progress_roundtrip():
    roundtrip(schemas.Loads(step=3, sim_time=0.01, force=schemas.vec3([1e5, 0, -3.2e4]),
                            moment=schemas.vec3([0, 12.5, 0]), source="sph", dt=1.1e-4))
    for cmd in ("start", "stop", "abort"):
        roundtrip(schemas.RunControl(command=cmd, reason="why", step=9, sim_time=1.5, run_id="r1"))
    roundtrip(schemas.Progress(step=10, sim_time=0.5, end_time=1.0, particles=6668, wall_s=3.2,
                               done=True, message="ok"))


def test_foxglove_frames_roundtrip():
    from services.scene import load_scene
    from services.assemble.run import build_run
    from services.cosim.sph import point_cloud
    run = build_run(load_scene("cube-drop-2d", {"sph.dp": 0.1}))
    pc = point_cloud(run)
    back = roundtrip(pc)
    from services.logs.read import point_fields
    xyz = point_fields(back)
    assert xyz.shape[0] == int((run.p.kind == 0).sum()) and np.all(xyz[:, 1] == 0.0)
    ft = roundtrip(frame_message(0.25, run.bodies[0].state))
    assert ft.child_frame_id == "body" and ft.translation.z == pytest.approx(2.25)


def test_every_topic_has_one_schema_with_its_descriptor():
    for key in ("ditch/r/body/state", "ditch/r/sph/loads", "ditch/r/rotor/loads",
                "ditch/r/launcher/control", "ditch/r/sph/progress", "ditch/r/sph/particles",
                "ditch/r/body/frame"):
        cls = message_class(key)
        fds = descriptor_pb2.FileDescriptorSet.FromString(schemas.file_descriptor_set(cls))
        names = {f"{f.package}.{m.name}" for f in fds.file for m in f.message_type}
        assert cls.DESCRIPTOR.full_name in names
    assert message_class("ditch/r/unknown/topic") is None


def test_log_time_is_epoch_plus_sim_time():
    lt, seq = _times(schemas.BodyState(step=5, sim_time=0.25), 10**18)
    assert lt == 10**18 + 250_000_000 and seq == 5


def test_bad_payload_names_the_key():
    with pytest.raises(schemas.DecodeError, match="ditch/r/body/state: payload is not a valid ditch.v1.BodyState"):
        schemas.decode(schemas.BodyState, b"\xff\xff\xff", "ditch/r/body/state")


ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def gen():
    """scripts/gen_schemas.py as a module (scripts/ is not a package)."""
    spec = importlib.util.spec_from_file_location("gen_schemas", ROOT / "scripts" / "gen_schemas.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def load_module(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_committed_module_is_what_protoc_makes_of_the_proto(gen):
    """An edit of ditch_v1.proto without `python scripts/gen_schemas.py` fails here."""
    assert (ROOT / "schemas" / "ditch_v1_pb2.py").read_text() == gen.generate(), \
        "schemas/ditch_v1_pb2.py is stale: run python scripts/gen_schemas.py and commit it"


def test_a_stale_module_is_caught(gen, tmp_path, monkeypatch, capsys):
    """The comparison above can fail: a field added to the .proto changes protoc's output, and
    --check reports the committed module as stale."""
    proto = tmp_path / "ditch_v1.proto"
    proto.write_text(gen.PROTO.read_text().replace("double dt = 6;", "double dt = 6;\n  uint32 probe = 99;"))
    committed = gen.generate()
    monkeypatch.setattr(gen, "PROTO", proto)
    assert gen.generate() != committed
    monkeypatch.setattr(gen, "OUTPUT", tmp_path / "ditch_v1_pb2.py")
    gen.OUTPUT.write_text(committed)
    assert gen.main(["--check"]) == 1 and "is stale" in capsys.readouterr().err
    assert gen.main([]) == 0 and gen.main(["--check"]) == 0  # regenerating makes it current


def test_descriptor_keeps_the_names_the_logs_embed(gen, tmp_path):
    """Readers of the MCAP logs (Foxglove, mcap_protobuf) resolve types by file name, package and
    full name: these are the ones the logs have carried since version 1. The FileDescriptorProto
    is the one protoc itself writes for the file, and every message in it is exported."""
    fd = schemas.FILE_DESCRIPTOR
    assert (fd.name, fd.package, fd.syntax) == ("ditch/ditch_v1.proto", "ditch.v1", "proto3")
    assert schemas.Loads.DESCRIPTOR.full_name == "ditch.v1.Loads"
    assert schemas.BodyState.DESCRIPTOR.file.name == "ditch/ditch_v1.proto"
    out = tmp_path / "fds.bin"
    gen.run_protoc(gen.PROTO, gen.IMPORT_NAME, tmp_path, f"--descriptor_set_out={out}")
    written = descriptor_pb2.FileDescriptorSet.FromString(out.read_bytes()).file[0]
    for m in written.message_type:  # protoc leaves the derivable json_name out of the gencode
        for f in m.field:
            f.ClearField("json_name")
    assert written == fd
    assert len(fd.message_type) == 14
    for m in fd.message_type:
        assert getattr(schemas, m.name).DESCRIPTOR.full_name == f"ditch.v1.{m.name}"
        assert m.name in schemas.__all__
    # the classes live where pickle and tracebacks look for them (gen_schemas rewrites protoc's
    # "ditch.ditch_v1_pb2", a module that does not exist)
    assert schemas.Loads.__module__ == "schemas.ditch_v1_pb2"
    import pickle
    msg = schemas.Loads(step=4, force=schemas.vec3([1, 2, 3]), source="rotor")
    assert pickle.loads(pickle.dumps(msg)) == msg


NESTED = """syntax = "proto3";
package probe.v1;
enum Top { TOP_UNSPECIFIED = 0; TOP_ONE = 1; }
message Outer {
  enum Kind { KIND_UNSPECIFIED = 0; KIND_B = 1; }
  message Inner { double v = 1; }   // braces inside braces: what the regex parser split wrongly
  Inner inner = 1;
  Kind kind = 2;
  oneof payload { string text = 3; Inner other = 4; }
  map<string, int32> counts = 5;
  repeated Inner many = 6;
}
"""


def test_protoc_compiles_nested_messages_enums_oneofs_and_maps(gen, tmp_path):
    """What the former regex parser refused or mis-read compiles, round-trips and is exported
    by the same code that exports ditch_v1's messages."""
    proto = tmp_path / "nested.proto"
    proto.write_text(NESTED)
    out = tmp_path / "out"
    out.mkdir()
    mod = load_module(gen.run_protoc(proto, "probe/nested.proto", out), "probe_nested_pb2")
    outer = mod.Outer.DESCRIPTOR
    assert [m.name for m in outer.nested_types] == ["Inner", "CountsEntry"]  # the map's entry type
    assert [e.name for e in outer.enum_types] == ["Kind"]
    assert [f.name for f in outer.oneofs_by_name["payload"].fields] == ["text", "other"]
    msg = mod.Outer(inner=mod.Outer.Inner(v=1.5), kind=mod.Outer.KIND_B, text="hi",
                    counts={"a": 1, "b": 2}, many=[mod.Outer.Inner(v=2.0)])
    msg.other.v = 3.0  # setting the other member of the oneof clears text
    back = schemas.decode(mod.Outer, schemas.encode(msg))
    assert back == msg and back.WhichOneof("payload") == "other" and back.text == ""
    assert dict(back.counts) == {"a": 1, "b": 2} and back.kind == mod.Outer.KIND_B
    assert mod.Top.Value("TOP_ONE") == 1
    # top-level messages and enums are exported, nested ones stay under their parent
    assert schemas.exports(mod) == {"Outer": mod.Outer, "Top": mod.Top}
    ns = {"__all__": ["encode"], "encode": schemas.encode}
    schemas._export(mod, ns)
    assert ns["Outer"] is mod.Outer and ns["__all__"] == ["encode", "Outer", "Top"]
    with pytest.raises(ImportError, match="Outer collides with schemas.Outer"):
        schemas._export(mod, {"__all__": [], "Outer": schemas.encode})


def test_protoc_refusal_is_reported_with_its_message(gen, tmp_path):
    proto = tmp_path / "bad.proto"
    proto.write_text('syntax = "proto3";\npackage p;\nmessage M { Missing m = 1; }\n')
    with pytest.raises(RuntimeError, match="protoc failed.*Missing"):
        gen.run_protoc(proto, "probe/bad.proto", tmp_path)
