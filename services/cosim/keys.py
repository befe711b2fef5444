"""Key expressions and QoS of the co-simulation, in one place.

Keys: ditch/<run_id>/<component>/<topic>. Step messages are RELIABLE + BLOCK at high priority,
express (no batching); bulk particle frames go on their own key at background priority, BLOCK
too (lossless), from a thread of their own (services/cosim/bulk.py), so they never stall a step. The body's shape (a foxglove.SceneUpdate) goes once, reliably, on
ditch/<run>/body/scene.

Foxglove messages carry no step, so their publishers attach it (`step_attachment`): the recorder
writes it as the MCAP sequence, like the step of our own messages.
"""
import struct

import zenoh

import schemas

PREFIX = "ditch"

# topic -> message class: what travels on ditch/<run>/<component>/<topic>
TOPICS = {
    ("body", "state"): schemas.BodyState,
    ("sph", "loads"): schemas.Loads,
    ("rotor", "loads"): schemas.Loads,
    ("rotor", "state"): schemas.RotorState,
    ("sph", "progress"): schemas.Progress,
    ("sph", "surface"): schemas.Surface,
    ("sph", "skin_pressure"): schemas.SkinPressure,
    ("sph", "monitors"): schemas.Monitors,
    ("sph", "pressure_probes"): schemas.PressureProbes,
    ("sph", "wave_gauges"): schemas.WaveGauges,
    ("sph", "section_loads"): schemas.SectionLoads,
    ("body", "accelerometers"): schemas.Accelerometers,
    ("launcher", "control"): schemas.RunControl,
    ("recorder", "flushed"): schemas.Progress,   # the newest step on disk (not recorded)
}


# The step messages: fixed-size, on every step's critical path. On the launcher's own router
# they travel on the services' low-latency sessions (services/cosim/transport.py), publisher and
# subscriber alike; every other topic on their ordinary one. The accelerometers' size follows
# the scene: they go low-latency only when the longest message they can make fits
# (lowlatency_topics). The launcher's router then runs without QoS lanes (Zenoh's low-latency
# transport requires it), so on its links the priorities below order nothing: the step messages
# are kept clear of the bulk ones by travelling on links of their own.
LOWLATENCY_TOPICS = frozenset({("body", "state"), ("sph", "loads"), ("rotor", "loads"),
                               ("rotor", "state"), ("sph", "surface"), ("body", "accelerometers")})


def largest_accelerometers(names) -> int:
    """A bound on the Accelerometers messages these accelerometers make [bytes] (the values
    are fixed-width doubles; the step, a varint, taken at 2^63 - 1: 9 bytes)."""
    return len(schemas.encode(schemas.Accelerometers(
        step=2 ** 63 - 1, sim_time=-1e300, names=list(names),
        acceleration=[schemas.vec3((-1e300, -1e300, -1e300)) for _ in names])))


def lowlatency_topics(scene) -> frozenset:
    """The (component, topic) pairs of this scene that travel low-latency: LOWLATENCY_TOPICS,
    less the accelerometers when their longest message would not fit one low-latency batch.
    The publisher and the recorder both decide by it, from the same scene."""
    from .transport import LOWLATENCY_MAX_BYTES
    names = [n for n, _ in scene.bodies[0].accelerometers] if scene.bodies else []
    if largest_accelerometers(names) > LOWLATENCY_MAX_BYTES:
        return LOWLATENCY_TOPICS - {("body", "accelerometers")}
    return LOWLATENCY_TOPICS


# A service's last message on each of its sessions, when it closes (not recorded): "bye" on the
# ordinary session, "bye_low" beside it on the low-latency one. Each link of the launcher's
# router carries its messages in order (one lane: its QoS is off), so once the recorder has a
# service's bye from each session it has everything that service sent, and need not wait out
# its grace for messages in flight (services/cosim/recorder.py).
BYE, BYE_LOW = "bye", "bye_low"


def recorded_topics():
    """Every (component, topic) the recorder writes."""
    return (set(TOPICS) | set(FOXGLOVE_TOPICS)) - {("recorder", "flushed")}


def key(run_id: str, component: str, topic: str) -> str:
    return f"{PREFIX}/{run_id}/{component}/{topic}"


def run_keys(run_id: str) -> str:
    return f"{PREFIX}/{run_id}/**"


def liveliness_key(run_id: str, component: str) -> str:
    return f"{PREFIX}/{run_id}/alive/{component}"


# topic -> (module, class) of the Foxglove schemas (imported on first use: only the services
# that publish or record them pay for the import)
FOXGLOVE_TOPICS = {
    ("sph", "particles"): ("PointCloud_pb2", "PointCloud"),
    ("body", "frame"): ("FrameTransform_pb2", "FrameTransform"),
    ("body", "scene"): ("SceneUpdate_pb2", "SceneUpdate"),
}


def message_class(key_expr: str):
    """The message class of a key of a run (None for keys we do not know)."""
    parts = str(key_expr).split("/")
    if len(parts) != 4 or parts[0] != PREFIX:
        return None
    fox = FOXGLOVE_TOPICS.get((parts[2], parts[3]))
    if fox is not None:
        import importlib
        return getattr(importlib.import_module(f"foxglove_schemas_protobuf.{fox[0]}"), fox[1])
    return TOPICS.get((parts[2], parts[3]))


# The step attachment: the coupling step as 8 bytes, unsigned little-endian. A fixed binary
# form, so any Zenoh client can read it without our code.
_STEP = struct.Struct("<Q")


def step_attachment(step: int) -> bytes:
    return _STEP.pack(int(step))


def attachment_step(attachment) -> "int | None":
    """The step of a sample's attachment (ZBytes, bytes or None); None when it carries none."""
    if attachment is None:
        return None
    data = attachment.to_bytes() if hasattr(attachment, "to_bytes") else bytes(attachment)
    if len(data) != _STEP.size:
        return None
    return _STEP.unpack(data)[0]


def step_publisher(session: "zenoh.Session", k: str):
    """A publisher for step messages: lossless (BLOCK), high priority, express."""
    return session.declare_publisher(
        k, congestion_control=zenoh.CongestionControl.BLOCK, priority=zenoh.Priority.REAL_TIME,
        express=True, reliability=zenoh.Reliability.RELIABLE)


def once_publisher(session: "zenoh.Session", k: str):
    """A publisher for a message sent once that every subscriber must get (the body's shape):
    lossless, normal priority (it is not on a step's critical path)."""
    return session.declare_publisher(
        k, congestion_control=zenoh.CongestionControl.BLOCK, priority=zenoh.Priority.DATA,
        reliability=zenoh.Reliability.RELIABLE)


def bulk_publisher(session: "zenoh.Session", k: str):
    """A publisher for particle frames: background priority, reliable and lossless (BLOCK);
    put it behind a bulk.FrameQueue so that its waits fall on the queue's thread."""
    return session.declare_publisher(
        k, congestion_control=zenoh.CongestionControl.BLOCK, priority=zenoh.Priority.BACKGROUND,
        reliability=zenoh.Reliability.RELIABLE)
