"""The recorder: every message on the run's keys into one MCAP file.

One channel per key, each schema written once (protobuf FileDescriptorSet), chunked with zstd,
flushed every second so a crash loses at most the last second. log_time = run epoch + sim time
[ns], sequence = step (the message's own field, else the step its publisher attached: Foxglove
messages have no step field). Messages wait in Zenoh's FIFO channel; the main thread writes
them in batches. Beside a low-latency session it subscribes on two (`subscribe`).
"""
import json
import signal
import sys
import time

import zenoh

from mcap.writer import CompressionType, Writer

import schemas

from . import keys
from .participant import Participant, report_cpu

FLUSH_EVERY_S = 1.0
DRAIN_EVERY_S = 0.05    # how often the recorder writes what has come
POLL_S = 0.002          # the nap of the final drain's reads when nothing is waiting
QUEUE_MESSAGES = 8192   # messages Zenoh holds for the recorder before it holds the senders back
READY_WAIT_S = 30.0     # how long the recorder waits for the router to know its subscriptions
GRACE_S = 0.5           # after the stop: how long messages in flight may take, unless every
                        # service has said its last on each of its sessions (keys.BYE) before


def _times(msg, epoch_ns: int, step=None):
    """(log_time, sequence) of a decoded message; `step` is the one its sample carried as an
    attachment (None: none). A step field of the message itself wins."""
    seq = int(msg.step) if hasattr(msg, "step") else int(step or 0)
    if hasattr(msg, "sim_time"):
        return epoch_ns + int(round(msg.sim_time * 1e9)), seq
    if hasattr(msg, "timestamp"):
        return epoch_ns + msg.timestamp.ToNanoseconds(), seq
    return epoch_ns, seq


class McapLog:
    """An MCAP writer with one channel per key and one schema per message type."""

    def __init__(self, path, metadata: dict):
        self.f = open(path, "wb")
        self.w = Writer(self.f, compression=CompressionType.ZSTD, chunk_size=1 << 20)
        self.w.start(profile="", library="ditchsim")
        self.w.add_metadata("ditchsim", {k: str(v) for k, v in metadata.items()})
        self.f.flush()  # header and metadata on disk at once: a segment killed early still
        # says what it is (services/cosim/logfile.py joins segments by their resume.step)
        self.schemas, self.channels = {}, {}
        self.counts = {}

    def write(self, key: str, data: bytes, log_time: int, sequence: int, cls) -> None:
        if key not in self.channels:
            name = cls.DESCRIPTOR.full_name
            if name not in self.schemas:
                self.schemas[name] = self.w.register_schema(
                    name=name, encoding="protobuf", data=schemas.file_descriptor_set(cls))
            self.channels[key] = self.w.register_channel(
                topic=key, message_encoding="protobuf", schema_id=self.schemas[name])
        self.w.add_message(self.channels[key], log_time=log_time, data=data,
                           publish_time=time.time_ns(), sequence=sequence)
        self.counts[key] = self.counts.get(key, 0) + 1

    def flush(self):
        self.w.flush()
        self.f.flush()

    def close(self):
        # what was written, per channel: a reader compares it with what was asked for (the
        # particle frames: Progress.frames)
        self.w.add_metadata("recorded", {k: str(n) for k, n in self.counts.items()})
        self.w.finish()
        self.f.close()


def subscribe(part) -> list:
    """The recorder's subscriptions, each a FIFO channel. On one session: the whole run. Beside a
    low-latency session (services/cosim/transport.py): the scene's step messages on it, every
    other topic by name on the ordinary session, never one key on both (the router would send
    it twice) and never a long message to the low-latency link (it would end the link). The
    ordinary session's subscriptions reach the router on a link of their own, so before the
    recorder declares itself alive it sends itself a message across them: once that comes back
    on the low-latency link, the router knows of them (each link is in order), and the start
    barrier holds for both."""
    def sub(session, k):
        return session.declare_subscriber(k, zenoh.handlers.FifoChannel(QUEUE_MESSAGES),
                                          allowed_origin=zenoh.Locality.REMOTE)
    if part.bulk is part.session:
        return [sub(part.session, keys.run_keys(part.run_id))]
    low = keys.lowlatency_topics(part.scene())
    subs = [sub(part.session if t in low else part.bulk, keys.key(part.run_id, *t))
            for t in sorted(keys.recorded_topics())]
    # each service's last message, on the session it came by (never both: the router would
    # send one of them across the other link, out of order with that service's messages)
    subs += [sub(part.session, keys.key(part.run_id, "*", keys.BYE_LOW)),
             sub(part.bulk, keys.key(part.run_id, "*", keys.BYE))]
    ready = keys.key(part.run_id, "recorder", "ready")
    echo = part.session.declare_subscriber(ready, zenoh.handlers.FifoChannel(64))
    probe = part.bulk.declare_publisher(ready)
    until = time.monotonic() + READY_WAIT_S
    while echo.try_recv() is None:
        if time.monotonic() > until:
            raise TimeoutError(f"its subscriptions did not reach the router in "
                               f"{READY_WAIT_S:g} s")
        probe.put(b"")
        time.sleep(0.005)
    probe.undeclare()
    echo.undeclare()
    return subs


def main(config: dict) -> int:
    part = Participant(config)
    # the launcher's SIGTERM (when the stop takes too long) ends the loop, so the footer is
    # still written (the default action would kill the process before its `finally`)
    signal.signal(signal.SIGTERM, lambda signum, frame: part.stopped.set())
    # Zenoh's FIFO channel, drained here in batches every DRAIN_EVERY_S: no Python callback
    # per message and one wake-up of this process per batch, not per message (a 2 ms poll cost
    # a third of its CPU; a blocking read per message 0.1 ms per step more than batches, at
    # 20k particles). When the channel is full Zenoh holds the messages back (BLOCK: the stack
    # slows, nothing is lost).
    # Remote messages only: its own "flushed" put, delivered in the putting thread, would block
    # on a full channel that only this thread drains.
    try:
        subs = subscribe(part)
        log = McapLog(config["log"], config.get("metadata", {}))
    except (OSError, zenoh.ZError) as e:  # before the start: the launcher names the recorder
        print(f"recorder: {type(e).__name__}: {e}", file=sys.stderr)
        part.close()
        return 1
    epoch = int(config.get("epoch_ns", time.time_ns()))
    ended = ["before the stop"]  # how the drain after the stop ended (the log line at exit)
    bad = []
    # after each flush: the newest step the log holds every message before, so the launcher
    # commits only checkpoints the log covers (a resume must not leave a hole between the
    # segments); `covered`
    flushed = part.publisher("flushed")
    newest = [-1, 0]  # newest step written, particle frames written
    # beside a low-latency session the messages come on two links, each in order but not with
    # each other: the newest step of the step messages (low-latency) and of the SPH's others
    # (ordinary: probes, monitors, progress, which it sends at least once a second and after
    # each checkpoint) are kept apart, and the log covers the lesser
    two = part.bulk is not part.session
    low = ({keys.key(part.run_id, *t) for t in keys.lowlatency_topics(part.scene())}
           if two else set())
    sph_other = keys.key(part.run_id, "sph", "")
    frames_key = keys.key(part.run_id, "sph", "particles")
    streams = {"low": -1, "sph": -1}
    safe = [-1]  # the newest step covered, as of the last time every channel was empty
    own = keys.key(part.run_id, "recorder", "flushed")
    # the byes to wait for after the stop: each stepping service's, on both of its sessions
    # (one session, over a user's router: none; the grace is waited out)
    byes_due = ({keys.key(part.run_id, c, t) for c in config.get("services", ())
                 for t in (keys.BYE, keys.BYE_LOW)} if two else set())
    byes = set()
    # the launcher's stop, as the log records it: it comes on the ordinary link (the recorder
    # hears it first on its low-latency one), and no bye covers the launcher's own messages
    control = keys.key(part.run_id, "launcher", "control")
    stop_logged = [False]

    def covered() -> int:
        if not two:
            return newest[0]
        if streams["low"] < 0:  # no step messages (a scene with no body): the SPH's own
            return streams["sph"]
        return min(streams["low"], streams["sph"])

    def write(sample) -> None:
        k = str(sample.key_expr)
        if k == own:
            return
        if k.endswith((f"/{keys.BYE}", f"/{keys.BYE_LOW}")):
            byes.add(k)
            return
        cls = keys.message_class(k)
        if cls is None:
            return
        data = bytes(sample.payload.to_bytes())
        try:
            msg = schemas.decode(cls, data, k)
        except schemas.DecodeError as e:
            bad.append(str(e))
            return
        lt, seq = _times(msg, epoch, keys.attachment_step(sample.attachment))
        log.write(k, data, lt, seq, cls)
        if k == control and msg.command in ("stop", "abort"):
            stop_logged[0] = True
        newest[0] = max(newest[0], seq)
        if k in low:
            streams["low"] = max(streams["low"], seq)
        elif k.startswith(sph_other) and k != frames_key:  # (frames lag by design: counted)
            streams["sph"] = max(streams["sph"], seq)
        if k.endswith(("/sph/loads", "/sph/progress")):  # progress: a scene with no body
            part.clock.stepped(seq)
        elif k.endswith("/sph/particles"):
            newest[1] += 1

    def take():
        """The next message waiting on any of the subscriptions, else None."""
        for sub in subs:
            sample = sub.try_recv()
            if sample is not None:
                return sample
        return None

    def drain(timeout):
        """Write the next message; False when none came within `timeout` seconds."""
        until = time.monotonic() + timeout
        while (sample := take()) is None:
            if time.monotonic() >= until:
                return False
            time.sleep(POLL_S)
        write(sample)
        return True

    try:
        part.announce()
        last_flush = time.monotonic()
        began = [False]  # the first step's messages flushed
        emptied = True
        while not part.stopped.is_set():
            if emptied:  # (a sleep, not stopped.wait: the SIGTERM handler sets that event, and
                time.sleep(DRAIN_EVERY_S)  # set() inside wait's own lock would never return)
            emptied = False
            # a batch ends when the channel is empty or a flush is due: a backlog the recorder
            # cannot clear must not hold back the flushes (the launcher commits checkpoints by
            # them, and a crash would lose more than a second)
            while time.monotonic() - last_flush < FLUSH_EVERY_S:
                sample = take()
                if sample is None:
                    emptied = True
                    # every message that has come is written: what it covers is safe to say
                    # (with a backlog left at a flush, the last safe step is said again)
                    safe[0] = max(safe[0], covered())
                    break
                write(sample)
            # (and once as soon as the first step is in: the head of the run on disk at once,
            # whenever in the recorder's second the run began)
            if time.monotonic() - last_flush >= FLUSH_EVERY_S or (newest[0] >= 0 and not began[0]):
                began[0] = newest[0] >= 0
                log.flush()
                flushed.put(schemas.encode(schemas.Progress(step=max(safe[0], 0),
                                                            frames=newest[1])))
                last_flush = time.monotonic()
        # messages still in flight: until every service's bye has come (then all it sent has:
        # each link is in order), else for the grace; then everything queued
        def all_in():
            return bool(byes_due) and byes_due <= byes and stop_logged[0]
        end = time.monotonic() + GRACE_S
        while not all_in():
            if not drain(0.05) and time.monotonic() >= end:
                break
        while drain(0.0):
            pass
        ended[0] = "byes" if all_in() else "grace"
        return 0
    finally:
        try:
            log.close()
        except Exception as e:
            print(f"recorder: could not finish the log: {e}", file=sys.stderr)
        for sub in subs:
            sub.undeclare()
        if bad:
            print(f"recorder: {len(bad)} undecodable message(s), first: {bad[0]}", file=sys.stderr)
        print(json.dumps({"recorded": log.counts, "ended": ended[0]}), file=sys.stderr)
        report_cpu(part)
        part.close()
