"""A service's inbox (Zenoh's FIFO channel read by the waiting thread): messages in order, a
gap named, a deadline kept, the launcher's stop obeyed at once, and the participant's wakes
never leave its process."""
import threading
import time

import pytest
import zenoh

import schemas
from services.cosim import keys, transport
from services.cosim.participant import WATCH_EVERY_S, Aborted, Participant


@pytest.fixture
def stack():
    """A router (the launcher's place), a participant 'body' of run 'r', and another client."""
    where = transport.endpoint(transport.free_port())
    router = zenoh.open(transport.config(listen=[where], mode="router"))
    part = Participant({"run_id": "r", "component": "body", "connect": where})
    other = zenoh.open(transport.config(router=where))
    yield router, part, other
    other.close()
    part.close()
    router.close()


def _loads(k):
    return schemas.encode(schemas.Loads(step=k, sim_time=1e-3 * k, dt=1e-3))


def test_messages_arrive_in_order_and_a_gap_is_named(stack):
    _, part, other = stack
    box = part.inbox("sph", "loads")
    pub = keys.step_publisher(other, keys.key("r", "sph", "loads"))
    time.sleep(0.3)
    for k in (0, 1, 3):
        pub.put(_loads(k))
    assert box.take(0, 5.0).step == 0 and box.take(1, 5.0).step == 1
    with pytest.raises(RuntimeError, match="gap on ditch/r/sph/loads: got step 3, expected 2"):
        box.take(2, 5.0)
    assert box.deadline is None  # not waiting


def test_a_wait_ends_at_its_deadline(stack):
    _, part, _ = stack
    box = part.inbox("sph", "loads")
    t0 = time.monotonic()
    with pytest.raises(TimeoutError, match="no message on ditch/r/sph/loads for step 4"):
        box.take(4, 0.5)
    assert 0.5 <= time.monotonic() - t0 < 0.5 + 3 * WATCH_EVERY_S


def test_the_launchers_stop_ends_a_wait_at_once(stack):
    _, part, other = stack
    box = part.inbox("sph", "loads")
    control = keys.step_publisher(other, keys.key("r", "launcher", "control"))
    time.sleep(0.3)
    threading.Timer(0.3, lambda: control.put(schemas.encode(
        schemas.RunControl(command="stop", reason="test", run_id="r")))).start()
    t0 = time.monotonic()
    with pytest.raises(Aborted, match="stop: test"):
        box.take(4, 60.0)
    assert time.monotonic() - t0 < 0.3 + 0.5


def test_a_wake_stays_in_its_process(stack):
    """A recorder on the router never sees the participant's own wakes."""
    _, part, other = stack
    heard = []
    sub = other.declare_subscriber("ditch/r/**", lambda s: heard.append(bytes(s.payload.to_bytes())))
    box = part.inbox("sph", "loads")
    time.sleep(0.3)
    box.wake()
    assert bytes(box.sub.recv().attachment.to_bytes()) == b"wake"
    time.sleep(0.3)
    assert heard == []
    sub.undeclare()


def test_step_clock_counts_from_the_second_step_and_its_line_reads_back(monkeypatch):
    from services.cosim import participant
    cpu = iter([10.0, 10.5, 11.0])  # process CPU seconds at steps 1, 2 and 4 (step 0: none)
    monkeypatch.setattr(participant.time, "process_time", lambda: next(cpu))
    clock = participant.StepClock()
    assert clock.per_step() is None and clock.line("body") == ""
    clock.stepped(0)   # the first step: start-up work, not counted
    clock.stepped(1)
    assert clock.per_step() is None
    clock.stepped(2)
    clock.stepped(2)   # the same step again is no progress: not read
    clock.stepped(4)
    ms, n = clock.per_step()
    assert n == 3 and ms == pytest.approx(1e3 * (11.0 - 10.0) / 3)
    text = "noise\n" + clock.line("body") + "\n"
    assert participant.read_cpu_line(text) == ("body", pytest.approx(ms, abs=1e-4))
    assert participant.read_cpu_line("cpu/step: garbage") is None
    assert participant.read_cpu_line("nothing here") is None
