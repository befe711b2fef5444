"""What every service process shares: its Zenoh session, liveliness token, run control, and
inboxes of step messages.

An inbox is Zenoh's own FIFO channel, read by the thread that waits for the step: no Python
callback and no thread hand-off per message (benchmarks/exchange_floor.py: a third less CPU per
step than a callback filling a queue). Its blocking read has no timeout, so the participant's
watchdog thread wakes a waiting inbox with a message of its own, local to the session (never
sent out, never recorded), when the run is stopped or the wait's deadline has passed."""
import sys
import threading
import time

import zenoh

import schemas

from . import keys, transport

WAKE = b"wake"       # the attachment of the watchdog's own message to a waiting inbox
WATCH_EVERY_S = 0.2  # how often the watchdog looks at the waiting inboxes
BYE_MATCH_S = 0.5    # how long a closing service waits for its byes' subscriber (the recorder)
FRAMES_CLOSE_S = 3.0  # how long a closing service sends what its frame queues still hold
                      # (under the launcher's 5 s for a stop)
MATCH_WAIT_S = 5.0   # how long a first put on the ordinary session waits for a subscriber


CPU_MARK = "cpu/step:"  # the line a service's log ends with: its CPU per step while stepping


class StepClock:
    """This process's CPU time (every thread: Python, numba, Zenoh's runtime) from its second step
    to its last: what it costs per step, its start-up and first step left out (numba's cache,
    a model's lazy imports). On a machine with as many cores as SPH threads, the other
    processes' CPU is the SPH's lost time."""

    def __init__(self):
        self.seen = None               # the first step seen
        self.first = self.last = None  # (process CPU s, step)

    def stepped(self, step: int) -> None:
        step = int(step)
        if self.seen is None:
            self.seen = step
        elif self.first is None:
            if step > self.seen:
                self.first = (time.process_time(), step)
        elif step > (self.last or self.first)[1]:
            self.last = (time.process_time(), step)

    def per_step(self):
        """(ms of CPU per step, steps counted), or None before two steps."""
        if self.last is None:
            return None
        n = self.last[1] - self.first[1]
        return 1e3 * (self.last[0] - self.first[0]) / n, n

    def line(self, component: str) -> str:
        got = self.per_step()
        return "" if got is None else f"{CPU_MARK} {component} {got[0]:.4f} ms over {got[1]} steps"


def read_cpu_line(text: str):
    """(component, ms per step) from a service log's last CPU line, or None."""
    for line in reversed(text.splitlines()):
        if line.startswith(CPU_MARK):
            parts = line.split()
            try:
                return parts[1], float(parts[2])
            except (IndexError, ValueError):
                return None
    return None


class Aborted(RuntimeError):
    """The launcher stopped or aborted the run."""


class Inbox:
    """Messages of one key, decoded, in arrival order; `take(step)` checks the step sequence
    (a gap or a duplicate is an error naming the key)."""

    def __init__(self, session, key: str, cls, control: "Participant"):
        self.key, self.cls, self.control = key, cls, control
        self.session = session
        self.sub = session.declare_subscriber(key)  # Zenoh's FIFO channel (DefaultHandler)
        self.deadline = None  # while take() waits: when it gives up (time.monotonic())
        control.watch(self)

    def wake(self) -> None:
        """Unblock a waiting take() (it then checks the stop and its deadline)."""
        self.session.put(self.key, b"", attachment=WAKE,
                         allowed_destination=zenoh.Locality.SESSION_LOCAL)

    def take(self, expect_step: int, timeout: float):
        self.deadline = time.monotonic() + timeout
        try:
            return self._take(expect_step)
        finally:
            self.deadline = None

    def _take(self, expect_step: int):
        while True:
            self.control.raise_if_stopped()
            sample = self.sub.recv()
            if sample.attachment is not None and bytes(sample.attachment.to_bytes()) == WAKE:
                if time.monotonic() >= self.deadline:
                    raise TimeoutError(f"no message on {self.key} for step {expect_step}")
                continue  # stopped (checked above), or an early wake: wait on
            msg = schemas.decode(self.cls, bytes(sample.payload.to_bytes()), self.key)
            if msg.step != expect_step:
                kind = "duplicate" if msg.step < expect_step else "gap"
                raise RuntimeError(f"{kind} on {self.key}: got step {msg.step}, expected {expect_step}")
            self.control.clock.stepped(msg.step)
            return msg


class Participant:
    """A service's session. config: run_id, connect (endpoint), router, component."""

    def __init__(self, config: dict):
        self.config = config
        self.run_id = config["run_id"]
        self.component = config["component"]
        # a client of the launcher's router (or of the user's router): the router forwards every
        # key, and a service's subscriptions on the session of its token reach it before the
        # token does (the recorder's on the other session: recorder.subscribe)
        where = dict(connect=[config["connect"]] if config.get("connect") else [],
                     router=config.get("router", ""), mode="client", auth=config.get("auth"),
                     tls=config.get("tls"))
        low = bool(config.get("lowlatency"))
        self.session = zenoh.open(transport.config(**where, lowlatency=low))
        # with a low-latency session, an ordinary one beside it for all but the step messages
        # (a low-latency link carries no message over transport.LOWLATENCY_MAX_BYTES)
        try:
            self.bulk = zenoh.open(transport.config(**where)) if low else self.session
        except BaseException:
            self.session.close()
            raise
        self.started = threading.Event()
        self.stopped = threading.Event()
        self.stop_reason = ""
        self._inboxes = []
        self._closing = threading.Event()
        self._watchdog = None
        self._control = self.session.declare_subscriber(
            keys.key(self.run_id, "launcher", "control"), self._on_control)
        self._token = None
        self._scene = None
        self.clock = StepClock()
        self._frame_queues = []
        self._byes = self._bye_publishers()

    def _bye_publishers(self) -> list:
        """The publishers of this service's last message on each session (keys.BYE), declared
        now so that the sessions know the recorder's subscriptions long before the end. None
        over a user's router (one session; its QoS lanes may reorder what it carries) and for
        the recorder itself."""
        if self.bulk is self.session or self.component == "recorder":
            return []
        # BLOCK: behind frames still going out it waits its turn, never dropped (a stuck link
        # holds the close back until the launcher's stop deadline, which then kills it)
        return [s.declare_publisher(keys.key(self.run_id, self.component, t),
                                    congestion_control=zenoh.CongestionControl.BLOCK,
                                    reliability=zenoh.Reliability.RELIABLE)
                for s, t in ((self.session, keys.BYE_LOW), (self.bulk, keys.BYE))]

    def say_bye(self) -> None:
        """The last put on each session (services/cosim/recorder.py waits for them)."""
        byes, self._byes = self._byes, []
        # (a client sends only what it knows a subscriber for: after the start it knows; a
        # service that fails before the start has nobody waiting for its bye)
        until = time.monotonic() + (BYE_MATCH_S if self.started.is_set() else 0.0)
        for pub in byes:
            try:
                wait_matched(pub, until)
                pub.put(b"")
            except Exception:  # a session already gone: the recorder waits out its grace
                pass

    def announce(self):
        """Declare the liveliness token: the launcher starts the run when all are up. Call it
        after declaring every subscriber, so they are known before anyone publishes."""
        self._token = self.session.liveliness().declare_token(
            keys.liveliness_key(self.run_id, self.component))

    def _on_control(self, sample):
        msg = schemas.decode(schemas.RunControl, bytes(sample.payload.to_bytes()))
        if msg.command == "start":
            self.started.set()
        elif msg.command in ("stop", "abort"):
            self.stop_reason = f"{msg.command}: {msg.reason}"
            self.stopped.set()
            self._wake_waiting(all_waiting=True)

    def watch(self, inbox: Inbox) -> None:
        """Wake this inbox's waits when the run stops or their deadline passes."""
        self._inboxes.append(inbox)
        if self._watchdog is None:
            self._watchdog = threading.Thread(target=self._watch_loop, daemon=True,
                                              name=f"{self.component}-inbox-watchdog")
            self._watchdog.start()

    def _wake_waiting(self, all_waiting: bool = False) -> None:
        now = time.monotonic()
        for inbox in list(self._inboxes):
            d = inbox.deadline
            if d is not None and (all_waiting or self.stopped.is_set() or now >= d):
                try:
                    inbox.wake()
                except Exception:  # the session is closing
                    pass

    def _watch_loop(self) -> None:
        while not self._closing.wait(WATCH_EVERY_S):
            self._wake_waiting()

    def scene(self):
        """The run's scene, with the launcher's overrides (read once)."""
        if self._scene is None:
            from ..scene import load_scene
            self._scene = load_scene(self.config["scene"], self.config.get("overrides") or {})
        return self._scene

    def begin(self):
        """Announce (after every subscriber is declared), wait for the start; returns the
        timeouts (first step, later steps) a stepping service waits for a message."""
        self.announce()
        self.wait_start(self.config.get("start_timeout_s", 120.0))
        return self.config.get("first_step_timeout_s", 300.0), service_deadline(self.config)

    def wait_start(self, timeout: float = 60.0):
        if not self.started.wait(timeout):
            raise TimeoutError(f"{self.component}: no start from the launcher in {timeout:g} s")

    def raise_if_stopped(self):
        if self.stopped.is_set():
            raise Aborted(self.stop_reason)

    def inbox(self, component: str, topic: str) -> Inbox:
        # on the session its publisher uses: a long message must never reach the low-latency one
        return Inbox(self._session_of(component, topic), keys.key(self.run_id, component, topic),
                     keys.TOPICS[(component, topic)], self)

    def publisher(self, topic: str):
        """A step publisher (lossless, real-time, express) of this component's `topic`: on the
        low-latency session for the scene's step messages (keys.lowlatency_topics), else on
        the ordinary session."""
        session = self._session_of(self.component, topic)
        pub = keys.step_publisher(session, keys.key(self.run_id, self.component, topic))
        return pub if session is self.session else Matched(pub)

    def _session_of(self, component: str, topic: str):
        """The session a topic travels on: the low-latency one for the scene's step messages."""
        if self.bulk is self.session or (component, topic) in keys.lowlatency_topics(self.scene()):
            return self.session
        return self.bulk

    def bulk_publisher(self, topic: str):
        """Particle frames and the like (keys.bulk_publisher), on the ordinary session."""
        pub = keys.bulk_publisher(self.bulk, keys.key(self.run_id, self.component, topic))
        return pub if self.bulk is self.session else Matched(pub)

    def once_publisher(self, topic: str):
        """A message sent once (keys.once_publisher), on the ordinary session."""
        pub = keys.once_publisher(self.bulk, keys.key(self.run_id, self.component, topic))
        return pub if self.bulk is self.session else Matched(pub)

    def frame_queue(self, topic: str):
        """A bulk.FrameQueue on this component's `topic` (bulk_publisher): close() sends what it
        still holds before the byes, however the work ended."""
        from .bulk import FrameQueue
        q = FrameQueue(self.bulk_publisher(topic))
        self._frame_queues.append(q)
        return q

    def close(self):
        self._closing.set()
        for q in self._frame_queues:  # a stop or abort mid-run leaves frames queued
            q.close(FRAMES_CLOSE_S)
        self.say_bye()  # after every other put of this process
        for close in ((self._token.undeclare if self._token is not None else None),
                      (self.bulk.close if self.bulk is not self.session else None),
                      self.session.close):
            try:  # each on its own: one that fails must not keep the others open
                if close is not None:
                    close()
            except Exception:
                pass


def wait_matched(pub, until: float) -> None:
    """Until the publisher's session knows of a subscriber, or time.monotonic() passes `until`."""
    while not pub.matching_status.matching and time.monotonic() < until:
        time.sleep(0.001)


class Matched:
    """A publisher on the ordinary session beside a low-latency one; its first put waits (up to
    MATCH_WAIT_S) until the session knows of a subscriber. A Zenoh client sends only what some
    subscriber wants, and learns of the subscribers from the router on each of its links: the
    start comes on the low-latency link, so a frame put just after it could leave before the
    recorder's subscription has reached this session, and be dropped unsent."""

    def __init__(self, pub):
        self.pub, self.matched = pub, False

    def put(self, *args, **kwargs):
        if not self.matched:
            wait_matched(self.pub, time.monotonic() + MATCH_WAIT_S)
            self.matched = True
        self.pub.put(*args, **kwargs)

    def undeclare(self):
        self.pub.undeclare()


def serve(config: dict, work, on_error=None) -> int:
    """The life of a service process: open the session, run work(participant), close.
    Exit codes: 0 finished or stopped by the launcher, 4 aborted by the launcher, 1 failed
    (on_error(participant, exception) may report the failure first)."""
    part = Participant(config)
    try:
        work(part)
        return 0
    except Aborted:
        return 0 if part.stop_reason.startswith("stop") else 4
    except Exception as e:
        if on_error is not None:
            on_error(part, e)
        print(f"{part.component}: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    finally:
        report_cpu(part)
        part.close()


def report_cpu(part: Participant) -> None:
    """The service's CPU per step, last line of its log (the launcher sums them up)."""
    line = part.clock.line(part.component)
    if line:
        print(line, file=sys.stderr, flush=True)


def service_deadline(config: dict) -> float:
    """How long a service waits for a message. The launcher judges step deadlines; a service
    waits longer, so the launcher names the service that is late, not the one left waiting."""
    return 2.0 * config.get("deadline_s", 10.0) + 5.0
