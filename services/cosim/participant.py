"""What every service process shares: its Zenoh session, liveliness token, run control, and
inboxes that callbacks fill without blocking (a blocked callback stalls Zenoh's receive thread)."""
import queue
import sys
import threading

import zenoh

import schemas

from . import keys, transport


class Aborted(RuntimeError):
    """The launcher stopped or aborted the run."""


class Inbox:
    """Messages of one key, decoded, in arrival order; `take(step)` checks the step sequence
    (a gap or a duplicate is an error naming the key)."""

    def __init__(self, session, key: str, cls, control: "Participant"):
        self.key, self.cls, self.control = key, cls, control
        self.q = queue.Queue()
        self.sub = session.declare_subscriber(key, self._on_sample)

    def _on_sample(self, sample):
        self.q.put(bytes(sample.payload.to_bytes()))

    def take(self, expect_step: int, timeout: float):
        while True:
            self.control.raise_if_stopped()
            try:
                data = self.q.get(timeout=min(timeout, 0.2))
            except queue.Empty:
                timeout -= 0.2
                if timeout <= 0:
                    raise TimeoutError(f"no message on {self.key} for step {expect_step}")
                continue
            msg = schemas.decode(self.cls, data, self.key)
            if msg.step != expect_step:
                kind = "duplicate" if msg.step < expect_step else "gap"
                raise RuntimeError(f"{kind} on {self.key}: got step {msg.step}, expected {expect_step}")
            return msg


class Participant:
    """A service's session. config: run_id, connect (endpoint), router, component."""

    def __init__(self, config: dict):
        self.config = config
        self.run_id = config["run_id"]
        self.component = config["component"]
        # a client of the launcher's router (or of the user's router): the router forwards every
        # key, and a service's subscriptions reach it before its liveliness token does
        self.session = zenoh.open(transport.config(
            connect=[config["connect"]] if config.get("connect") else [],
            router=config.get("router", ""), mode="client", auth=config.get("auth"),
            tls=config.get("tls")))
        self.started = threading.Event()
        self.stopped = threading.Event()
        self.stop_reason = ""
        self._control = self.session.declare_subscriber(
            keys.key(self.run_id, "launcher", "control"), self._on_control)
        self._token = None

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

    def scene(self):
        """The run's scene, with the launcher's overrides."""
        from ..scene import load_scene
        return load_scene(self.config["scene"], self.config.get("overrides") or {})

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
        return Inbox(self.session, keys.key(self.run_id, component, topic),
                     keys.TOPICS[(component, topic)], self)

    def publisher(self, topic: str):
        return keys.step_publisher(self.session, keys.key(self.run_id, self.component, topic))

    def close(self):
        try:
            if self._token is not None:
                self._token.undeclare()
            self.session.close()
        except Exception:
            pass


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
        part.close()


def service_deadline(config: dict) -> float:
    """How long a service waits for a message. The launcher judges step deadlines; a service
    waits longer, so the launcher names the service that is late, not the one left waiting."""
    return 2.0 * config.get("deadline_s", 10.0) + 5.0
