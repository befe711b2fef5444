"""Lossless particle frames (issue 17, item 2): every frame the scene asks for reaches the log,
sent from a queue of its own so that a step never waits; a shortfall is counted and said."""
import threading
import time

from services.cosim.bulk import FrameQueue
from services.cosim.launcher import launch
from services.logs.info import info
from services.logs.read import records


class SlowPublisher:
    def __init__(self, delay):
        self.delay, self.got, self.gate = delay, [], threading.Event()

    def put(self, data, attachment=None):
        self.gate.wait(5.0)
        time.sleep(self.delay)
        self.got.append((data, attachment))


def test_a_slow_link_holds_up_the_queue_not_the_caller_and_loses_nothing():
    pub = SlowPublisher(0.01)
    q = FrameQueue(pub, capacity=8)
    t0 = time.perf_counter()
    for i in range(8):
        assert q.put(bytes([i]), b"a")
    assert time.perf_counter() - t0 < 0.05  # the link is stuck, the caller is not
    pub.gate.set()
    assert q.close() == (8, 8, 0)
    assert [d for d, _ in pub.got] == [bytes([i]) for i in range(8)]


def test_a_full_queue_drops_and_counts_instead_of_stalling():
    pub = SlowPublisher(0.0)
    q = FrameQueue(pub, capacity=2)
    sent = [q.put(b"x") for _ in range(6)]  # the gate is shut: nothing leaves
    assert sent.count(False) >= 3 and q.dropped == sent.count(False)
    pub.gate.set()
    asked, done, dropped = q.close()
    assert asked == 6 and done + dropped == 6 and done == len(pub.got)


def test_every_frame_asked_for_is_in_the_log(tmp_path):
    """A frame every step or two, over the stack: frames asked for = frames in the log."""
    res = launch("floating-cube-2d", {"sph.dp": 1.0, "time.end": 0.5, "time.output_every": 0.002},
                 out_dir=str(tmp_path), quiet=True)
    assert res.ok, res.message
    asked, logged = res.frames
    assert asked == logged and asked >= 250
    recs, _ = records(res.log)
    frames = [r.sequence for r in recs if r.topic.endswith("/sph/particles")]
    assert len(frames) == asked and frames == sorted(frames)
    assert f"{asked} particle frames in the log of {asked} asked for" in info(res.log)
