"""Message definitions and codecs.

The language-neutral definitions are `schemas/proto/*.proto` (proto3). This module builds the
Python message classes from them at import time (a small parser for the subset we use:
messages of scalar, string, bool and message fields), so there is no generated code to keep in
sync. Visual data uses Foxglove's published schemas (foxglove-schemas-protobuf).

    from schemas import BodyState, encode, decode
    data = encode(BodyState(step=3, sim_time=0.01))
    msg = decode(BodyState, data)
"""
import re
from importlib import resources

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

SCHEMA_VERSION = 1
PROTO_FILE = "ditch_v1.proto"

_SCALARS = {
    "double": descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
    "float": descriptor_pb2.FieldDescriptorProto.TYPE_FLOAT,
    "uint64": descriptor_pb2.FieldDescriptorProto.TYPE_UINT64,
    "int64": descriptor_pb2.FieldDescriptorProto.TYPE_INT64,
    "uint32": descriptor_pb2.FieldDescriptorProto.TYPE_UINT32,
    "int32": descriptor_pb2.FieldDescriptorProto.TYPE_INT32,
    "bool": descriptor_pb2.FieldDescriptorProto.TYPE_BOOL,
    "string": descriptor_pb2.FieldDescriptorProto.TYPE_STRING,
    "bytes": descriptor_pb2.FieldDescriptorProto.TYPE_BYTES,
}


def parse_proto(text: str, name: str) -> descriptor_pb2.FileDescriptorProto:
    """FileDescriptorProto of a proto3 file using only top-level messages with singular or
    repeated scalar/message fields. Anything else is an error naming the line."""
    text = re.sub(r"//[^\n]*", "", text)
    fdp = descriptor_pb2.FileDescriptorProto(name=name, syntax="proto3")
    pkg = re.search(r"^\s*package\s+([\w.]+)\s*;", text, re.M)
    fdp.package = pkg.group(1) if pkg else ""
    for m in re.finditer(r"message\s+(\w+)\s*\{([^}]*)\}", text):
        msg = fdp.message_type.add(name=m.group(1))
        for line in filter(None, (s.strip() for s in m.group(2).split(";"))):
            f = re.fullmatch(r"(repeated\s+)?([\w.]+)\s+(\w+)\s*=\s*(\d+)", line)
            if not f:
                raise ValueError(f"{name}: message {msg.name}: cannot parse field {line!r}")
            field = msg.field.add(name=f.group(3), number=int(f.group(4)))
            field.label = (descriptor_pb2.FieldDescriptorProto.LABEL_REPEATED if f.group(1)
                           else descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL)
            typ = f.group(2)
            if typ in _SCALARS:
                field.type = _SCALARS[typ]
            else:
                field.type = descriptor_pb2.FieldDescriptorProto.TYPE_MESSAGE
                field.type_name = f".{fdp.package}.{typ}"
    return fdp


def _load():
    text = (resources.files("schemas") / "proto" / PROTO_FILE).read_text()
    fdp = parse_proto(text, f"ditch/{PROTO_FILE}")
    pool = descriptor_pool.DescriptorPool()
    pool.Add(fdp)
    classes = {m.name: message_factory.GetMessageClass(pool.FindMessageTypeByName(
        f"{fdp.package}.{m.name}")) for m in fdp.message_type}
    return fdp, classes


FILE_DESCRIPTOR, _CLASSES = _load()
Vector3 = _CLASSES["Vector3"]
Quaternion = _CLASSES["Quaternion"]
BodyState = _CLASSES["BodyState"]
Loads = _CLASSES["Loads"]
RunControl = _CLASSES["RunControl"]
Progress = _CLASSES["Progress"]
Surface = _CLASSES["Surface"]
Accelerometers = _CLASSES["Accelerometers"]
SkinPressure = _CLASSES["SkinPressure"]
Monitors = _CLASSES["Monitors"]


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
