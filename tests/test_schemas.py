"""Message codecs: a round trip for each message, the embedded schema, clear decode errors."""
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
    xyz = np.frombuffer(back.data, np.float32).reshape(-1, 3)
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


def test_proto_parser_refuses_what_it_does_not_support():
    with pytest.raises(ValueError, match="cannot parse field"):
        schemas.parse_proto("syntax = \"proto3\";\npackage p;\nmessage M { map<string, int32> m = 1; }", "x.proto")
