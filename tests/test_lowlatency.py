"""The low-latency links of the launcher's router (services/cosim/transport.py): step messages on
a service's low-latency session, everything else (particle frames, oversized accelerometer
sets) on its ordinary one, so a long message never reaches a link that cannot carry it."""
import json
import time
from types import SimpleNamespace

import pytest
import zenoh

import schemas
from services.cosim import keys, participant, transport
from services.cosim.launcher import lowlatency
from services.cosim.participant import Matched, Participant

BIG = 400_000  # a particle frame of ~20k particles: far over a low-latency link's batch


def test_the_config_asks_for_it_and_for_qos_off():
    on = transport.config(mode="router", lowlatency=True)
    off = transport.config(mode="router")
    assert json.loads(on.get_json("transport/unicast/lowlatency")) is True
    assert json.loads(on.get_json("transport/unicast/qos/enabled")) is False
    assert json.loads(off.get_json("transport/unicast/lowlatency")) is False


def test_the_launcher_uses_it_unless_told_not_to(monkeypatch):
    monkeypatch.delenv("DITCH_ZENOH_LOWLATENCY", raising=False)
    assert lowlatency()
    for off in ("0", "false", "no"):
        monkeypatch.setenv("DITCH_ZENOH_LOWLATENCY", off)
        assert not lowlatency()


@pytest.fixture
def stack():
    """A low-latency router, two low-latency participants ('body' and 'sph' of run 'r') and an
    ordinary client subscribed to the whole run (the recorder's place)."""
    where = transport.endpoint(transport.free_port())
    router = zenoh.open(transport.config(listen=[where], mode="router", lowlatency=True))
    body = Participant({"run_id": "r", "component": "body", "connect": where, "lowlatency": True})
    sph = Participant({"run_id": "r", "component": "sph", "connect": where, "lowlatency": True})
    # a body with far too many accelerometers for one low-latency batch
    body._scene = SimpleNamespace(bodies=[SimpleNamespace(
        accelerometers=[(f"a{i}", (0.0, 0.0, 0.0)) for i in range(2000)])])
    sph._scene = body._scene
    rec = zenoh.open(transport.config(router=where))
    heard = rec.declare_subscriber(keys.run_keys("r"), zenoh.handlers.FifoChannel(1000))
    # the body's low-latency link, watched: a message too long for it would end it (and the
    # client would reconnect at once, so only the token's going tells)
    body.announce()
    gone = []
    watch = rec.liveliness().declare_subscriber(
        keys.liveliness_key("r", "**"),
        lambda s: gone.append(str(s.key_expr)) if s.kind == zenoh.SampleKind.DELETE else None)
    time.sleep(0.3)
    yield body, sph, heard, gone
    watch.undeclare()
    for p in (body, sph):
        p.close()
    rec.close()
    router.close()


def _recorded(heard, key, timeout=5.0):
    until = time.monotonic() + timeout
    while time.monotonic() < until:
        s = heard.try_recv()
        if s is None:
            time.sleep(0.005)
        elif str(s.key_expr) == key:
            return bytes(s.payload.to_bytes())
    return None


def _state(k):
    return schemas.encode(schemas.BodyState(step=k, sim_time=1e-3 * k))


def test_step_messages_and_long_messages_each_take_a_link_that_carries_them(stack):
    body, sph, heard, gone = stack
    assert body.bulk is not body.session  # two sessions: low-latency and ordinary
    box = sph.inbox("body", "state")
    state = body.publisher("state")
    frames = body.bulk_publisher("frame")
    big_acc = body.publisher("accelerometers")  # too long for low latency: the ordinary session
    time.sleep(0.3)
    state.put(_state(0))
    assert box.take(0, 5.0).step == 0
    frames.put(b"f" * BIG)
    assert len(_recorded(heard, "ditch/r/body/frame")) == BIG
    big_acc.put(b"a" * BIG)
    assert len(_recorded(heard, "ditch/r/body/accelerometers")) == BIG
    # the body's low-latency link lives on: a long message on it would have ended it
    state.put(_state(1))
    assert box.take(1, 5.0).step == 1
    assert _recorded(heard, "ditch/r/body/state") == _state(1)  # (state 0 went by above)
    time.sleep(0.3)
    assert gone == []


def test_an_ordinary_run_keeps_one_session():
    where = transport.endpoint(transport.free_port())
    router = zenoh.open(transport.config(listen=[where], mode="router"))
    part = Participant({"run_id": "r", "component": "body", "connect": where})
    try:
        assert part.bulk is part.session
        assert not isinstance(part.bulk_publisher("frame"), Matched)
        assert not isinstance(part.publisher("monitors"), Matched)
    finally:
        part.close()
        router.close()


def test_a_first_put_on_the_ordinary_session_waits_for_a_subscriber(monkeypatch):
    class Pub:
        def __init__(self):
            self.calls, self.matching_status = [], type("S", (), {"matching": False})()

        def put(self, data):
            self.calls.append((time.monotonic(), data))

    monkeypatch.setattr(participant, "MATCH_WAIT_S", 0.2)
    pub = Pub()
    m = Matched(pub)
    t0 = time.monotonic()
    m.put(b"1")  # nobody listens: it gives up after MATCH_WAIT_S and sends anyway
    assert pub.calls[0][0] - t0 >= 0.19 and pub.calls[0][1] == b"1"
    t1 = time.monotonic()
    m.put(b"2")  # only the first put waits
    assert pub.calls[1][0] - t1 < 0.1


def test_the_largest_accelerometer_message_bounds_every_one():
    import numpy as np
    rng = np.random.default_rng(3)
    for n in (1, 3, 40):
        names = [f"accelerometer-{i}" for i in range(n)]
        bound = keys.largest_accelerometers(names)
        for _ in range(20):
            msg = schemas.Accelerometers(step=int(rng.integers(0, 2 ** 62)),
                                         sim_time=float(rng.uniform(-1e9, 1e9)), names=names,
                                         acceleration=[schemas.vec3(v) for v in
                                                       rng.normal(0, 1e6, (n, 3))])
            assert len(schemas.encode(msg)) <= bound
    # the helicopter's three fit a low-latency link; thousands do not, and then go the ordinary
    # way for publisher and recorder alike
    from services.scene import load_scene
    heli = load_scene("heli-drop-calm")
    assert ("body", "accelerometers") in keys.lowlatency_topics(heli)
    many = SimpleNamespace(bodies=[SimpleNamespace(
        accelerometers=[(f"a{i}", (0.0, 0.0, 0.0)) for i in range(2000)])])
    assert keys.lowlatency_topics(many) == keys.LOWLATENCY_TOPICS - {("body", "accelerometers")}
    assert keys.lowlatency_topics(SimpleNamespace(bodies=[])) == keys.LOWLATENCY_TOPICS
    assert keys.largest_accelerometers(["cg", "cockpit", "tail"]) <= transport.LOWLATENCY_MAX_BYTES
    assert keys.largest_accelerometers([f"a{i}" for i in range(2000)]) > transport.LOWLATENCY_MAX_BYTES


def test_a_services_bye_comes_after_everything_it_sent_on_that_session():
    """What the recorder's early end after the stop rests on (keys.BYE): each link of the
    launcher's router carries its messages in order, so a service's bye on its ordinary session
    reaches the recorder's ordinary session after the particle frames it sent before it, and its
    low-latency bye its low-latency one after its step messages (the arrival order, as the
    recorder's session hears them; its FIFO channels keep it), frames still in the service's
    queue when it closes included."""
    where = transport.endpoint(transport.free_port())
    router = zenoh.open(transport.config(listen=[where], mode="router", lowlatency=True))
    rec = Participant({"run_id": "r", "component": "recorder", "connect": where, "lowlatency": True})
    sph = Participant({"run_id": "r", "component": "sph", "connect": where, "lowlatency": True})
    rec._scene = sph._scene = SimpleNamespace(bodies=[])
    heard = {"low": [], "ordinary": []}

    def hear(link):  # in the session's network thread, in arrival order, as the recorder's FIFO
        # channels are filled (a Python callback by default runs in a thread of its own per
        # subscriber, which would lose the order between them)
        return zenoh.handlers.Callback(lambda s: heard[link].append(str(s.key_expr)),
                                       indirect=False)
    subs = [rec.session.declare_subscriber(k, hear("low"))
            for k in (keys.key("r", "sph", "loads"), keys.key("r", "*", keys.BYE_LOW))]
    subs += [rec.bulk.declare_subscriber(k, hear("ordinary"))
             for k in (keys.key("r", "sph", "particles"), keys.key("r", "*", keys.BYE))]
    try:
        frames, loads = sph.frame_queue("particles"), sph.publisher("loads")
        sph.started.set()  # (as the launcher's start would)
        time.sleep(0.3)
        n = 8  # what the queue holds (bulk.FrameQueue drops past its capacity, and counts it)
        for _ in range(n):
            frames.put(b"f" * BIG)  # queued (its thread sends them)
            loads.put(b"l" * 100)
        # the work ends with frames still queued (a stop mid-run): closing sends them first
        sph.close()
        until = time.monotonic() + 20.0
        while sum(len(v) for v in heard.values()) < 2 * n + 2 and time.monotonic() < until:
            time.sleep(0.01)
        assert frames.dropped == 0
        assert heard["ordinary"] == ["ditch/r/sph/particles"] * n + ["ditch/r/sph/bye"], heard["ordinary"]
        assert heard["low"] == ["ditch/r/sph/loads"] * n + ["ditch/r/sph/bye_low"], heard["low"]
    finally:
        for sub in subs:
            sub.undeclare()
        for p in (sph, rec):
            p.close()
        router.close()
