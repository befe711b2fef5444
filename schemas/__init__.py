"""Message definitions and codecs.

The language-neutral definitions are `schemas/proto/*.proto` (proto3). The Python classes are
protoc's output, committed as `schemas/ditch_v1_pb2.py` so that installing needs only pip. After
an edit of the .proto, regenerate it and commit both files:

    .venv/bin/python scripts/gen_schemas.py          # protoc from grpcio-tools (a test extra)

tests/test_schemas.py fails while the committed module is not what the script makes. Every
top-level message and enum of the .proto is exported here under its own name, so a new message
needs no edit of this file. The file is compiled as "ditch/ditch_v1.proto" (package ditch.v1),
the name the MCAP logs have always embedded. Visual data uses Foxglove's published schemas
(foxglove-schemas-protobuf).

    from schemas import BodyState, encode, decode
    data = encode(BodyState(step=3, sim_time=0.01))
    msg = decode(BodyState, data)
"""
from google.protobuf import descriptor_pb2

from schemas import ditch_v1_pb2
# named here, not only exported below, because the rest of the project uses them: an edit of the
# .proto that drops or renames one fails at import instead of at first use
from schemas.ditch_v1_pb2 import (Accelerometers, BodyState, Loads, Monitors, Progress,
                                  Quaternion, RunControl, SkinPressure, Surface, Vector3)

# the public API; _export below appends the messages and enums of the .proto not named here
__all__ = ["SCHEMA_VERSION", "PROTO_FILE", "FILE_DESCRIPTOR", "Accelerometers", "BodyState",
           "Loads", "Monitors", "Progress", "Quaternion", "RunControl", "SkinPressure", "Surface",
           "Vector3", "DecodeError", "encode", "decode", "file_descriptor_set", "vec3", "quat",
           "as_array", "exports"]

SCHEMA_VERSION = 1
PROTO_FILE = "ditch_v1.proto"

# a plain FileDescriptorProto of the compiled file (its name, package and messages), for readers
# that want the definitions as data rather than as classes
FILE_DESCRIPTOR = descriptor_pb2.FileDescriptorProto()
ditch_v1_pb2.DESCRIPTOR.CopyToProto(FILE_DESCRIPTOR)


class DecodeError(ValueError):
    """A payload that is not the message its key promises; names the key and type."""


def encode(msg) -> bytes:
    return msg.SerializeToString()


def decode(cls, data: bytes, key: str = "?"):
    msg = cls()
    try:
        msg.ParseFromString(bytes(data))
    except Exception as e:  # protobuf raises its own DecodeError; name what failed
        raise DecodeError(f"{key}: payload is not a valid {cls.DESCRIPTOR.full_name}: {e}") from None
    return msg


def file_descriptor_set(cls) -> bytes:
    """Serialized FileDescriptorSet for cls, with its dependencies (what MCAP embeds)."""
    fds = descriptor_pb2.FileDescriptorSet()
    seen = set()

    def add(fd):
        if fd.name in seen:
            return
        for dep in fd.dependencies:
            add(dep)
        seen.add(fd.name)
        p = descriptor_pb2.FileDescriptorProto()
        fd.CopyToProto(p)
        fds.file.append(p)

    add(cls.DESCRIPTOR.file)
    return fds.SerializeToString()


def vec3(v) -> "Vector3":
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def quat(q) -> "Quaternion":
    return Quaternion(w=float(q[0]), x=float(q[1]), y=float(q[2]), z=float(q[3]))


def as_array(v):
    import numpy as np
    if hasattr(v, "w"):
        return np.array([v.w, v.x, v.y, v.z])
    return np.array([v.x, v.y, v.z])


def exports(pb2) -> dict:
    """Name -> class of every top-level message and enum type that the generated module pb2
    defines (nested ones are reached through their parent, as in protoc's own API)."""
    d = pb2.DESCRIPTOR
    return {name: getattr(pb2, name) for name in (*d.message_types_by_name, *d.enum_types_by_name)}


def _export(pb2, namespace: dict):
    for name, obj in exports(pb2).items():
        # a message named like a function here (encode, vec3, ...) would silently replace it
        if namespace.get(name, obj) is not obj:
            raise ImportError(f"{pb2.DESCRIPTOR.name}: {name} collides with schemas.{name}")
        namespace[name] = obj
        if name not in namespace["__all__"]:
            namespace["__all__"].append(name)


_export(ditch_v1_pb2, globals())
