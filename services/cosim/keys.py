"""Key expressions and QoS of the co-simulation, in one place.

Keys: ditch/<run_id>/<component>/<topic>. Step messages are RELIABLE + BLOCK at high priority,
express (no batching); bulk particle frames go on their own key at low priority with DROP, so
they can never stall a step.
"""
import zenoh

import schemas

PREFIX = "ditch"

# topic -> message class: what travels on ditch/<run>/<component>/<topic>
TOPICS = {
    ("body", "state"): schemas.BodyState,
    ("sph", "loads"): schemas.Loads,
    ("rotor", "loads"): schemas.Loads,
    ("sph", "progress"): schemas.Progress,
    ("sph", "surface"): schemas.Surface,
    ("sph", "skin_pressure"): schemas.SkinPressure,
    ("sph", "monitors"): schemas.Monitors,
    ("body", "accelerometers"): schemas.Accelerometers,
    ("launcher", "control"): schemas.RunControl,
}


def key(run_id: str, component: str, topic: str) -> str:
    return f"{PREFIX}/{run_id}/{component}/{topic}"


def run_keys(run_id: str) -> str:
    return f"{PREFIX}/{run_id}/**"


def liveliness_key(run_id: str, component: str) -> str:
    return f"{PREFIX}/{run_id}/alive/{component}"


def message_class(key_expr: str):
    """The message class of a key of a run (None for keys we do not know)."""
    parts = str(key_expr).split("/")
    if len(parts) != 4 or parts[0] != PREFIX:
        return None
    if (parts[2], parts[3]) == ("sph", "particles"):
        from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
        return PointCloud
    if (parts[2], parts[3]) == ("body", "frame"):
        from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
        return FrameTransform
    return TOPICS.get((parts[2], parts[3]))


def step_publisher(session: "zenoh.Session", k: str):
    """A publisher for step messages: lossless (BLOCK), high priority, express."""
    return session.declare_publisher(
        k, congestion_control=zenoh.CongestionControl.BLOCK, priority=zenoh.Priority.REAL_TIME,
        express=True, reliability=zenoh.Reliability.RELIABLE)


def bulk_publisher(session: "zenoh.Session", k: str):
    """A publisher for particle frames: low priority, dropped under congestion."""
    return session.declare_publisher(
        k, congestion_control=zenoh.CongestionControl.DROP, priority=zenoh.Priority.BACKGROUND)
