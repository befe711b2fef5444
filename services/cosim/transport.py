"""Zenoh sessions for the stack: peer mode on loopback, multicast scouting off, explicit
tcp/127.0.0.1 endpoints, a finite BLOCK wait_before_close. Or a router given by the user.

Low latency: Zenoh's low-latency unicast transport (no transmission pipeline: a message is
written to the link by the thread that sends it, QoS lanes off) on the links of the launcher's
own router. A link is low-latency only when both of its ends ask for it, so one router serves
both kinds. Such a link neither fragments nor batches: a message must fit one batch
(LOWLATENCY_MAX_BYTES; a longer one ends the link), so only the fixed-size step messages travel
on it (keys.LOWLATENCY_TOPICS) and every service opens a second, ordinary session for the rest
(particle frames, meshes, probes; services/cosim/participant.py)."""
import json
import socket

import zenoh

WAIT_BEFORE_CLOSE_US = 60_000_000  # 60 s: BLOCK stays lossless through long stalls (NOTES)
# What a message on a low-latency link may hold: well under the 48 KiB a link negotiated here
# (a longer one ends the link: "Batch len is invalid ... negotiated max len is 49152")
LOWLATENCY_MAX_BYTES = 32 * 1024


def free_port() -> int:
    """A free TCP port on 127.0.0.1 (so two runs on one machine never meet)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def config(listen=(), connect=(), router: str = "", mode: str = "peer",
           auth: dict = None, tls: dict = None, lowlatency: bool = False) -> zenoh.Config:
    """listen/connect: endpoints like "tcp/127.0.0.1:7447". router: connect in client mode to a
    Zenoh router at that endpoint instead (services on several hosts). mode: "peer", "client"
    or "router". auth: {"user", "password"} to present to a router that authenticates (the
    launcher's, services/cosim/auth.py). tls: a `transport/link/tls` table (auth.tls_client).
    lowlatency: ask for the low-latency transport (QoS lanes off, which it requires)."""
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps("client" if router else mode))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/gossip/enabled", "false")
    if mode == "router" and not router:
        # no scouting to wait for (multicast and gossip are off): without this a router's open
        # sleeps Zenoh's default scouting delay, 0.5 s of every run's start. (A peer's open
        # waits up to that delay for its connect endpoints: kept; a client ignores it.)
        c.insert_json5("scouting/delay", "0")
    c.insert_json5("listen/endpoints", json.dumps(list(listen)))
    c.insert_json5("connect/endpoints", json.dumps([router] if router else list(connect)))
    c.insert_json5("transport/link/tx/queue/congestion_control/block/wait_before_close",
                   str(WAIT_BEFORE_CLOSE_US))
    if lowlatency:
        c.insert_json5("transport/unicast/lowlatency", "true")
        c.insert_json5("transport/unicast/qos/enabled", "false")
    if auth:
        c.insert_json5("transport/auth/usrpwd",
                       json.dumps({"user": auth["user"], "password": auth["password"]}))
    if tls:
        c.insert_json5("transport/link/tls", json.dumps(tls))
    return c


def endpoint(port: int, tls: bool = False) -> str:
    return f"{'tls' if tls else 'tcp'}/127.0.0.1:{port}"
