"""Zenoh sessions for the stack: peer mode on loopback, multicast scouting off, explicit
tcp/127.0.0.1 endpoints, a finite BLOCK wait_before_close. Or a router given by the user."""
import json
import socket

import zenoh

WAIT_BEFORE_CLOSE_US = 60_000_000  # 60 s: BLOCK stays lossless through long stalls (NOTES)


def free_port() -> int:
    """A free TCP port on 127.0.0.1 (so two runs on one machine never meet)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def config(listen=(), connect=(), router: str = "", mode: str = "peer",
           auth: dict = None, tls: dict = None) -> zenoh.Config:
    """listen/connect: endpoints like "tcp/127.0.0.1:7447". router: connect in client mode to a
    Zenoh router at that endpoint instead (services on several hosts). mode: "peer", "client"
    or "router". auth: {"user", "password"} to present to a router that authenticates (the
    launcher's, services/cosim/auth.py). tls: a `transport/link/tls` table (auth.tls_client)."""
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps("client" if router else mode))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/gossip/enabled", "false")
    c.insert_json5("listen/endpoints", json.dumps(list(listen)))
    c.insert_json5("connect/endpoints", json.dumps([router] if router else list(connect)))
    c.insert_json5("transport/link/tx/queue/congestion_control/block/wait_before_close",
                   str(WAIT_BEFORE_CLOSE_US))
    if auth:
        c.insert_json5("transport/auth/usrpwd",
                       json.dumps({"user": auth["user"], "password": auth["password"]}))
    if tls:
        c.insert_json5("transport/link/tls", json.dumps(tls))
    return c


def endpoint(port: int, tls: bool = False) -> str:
    return f"{'tls' if tls else 'tcp'}/127.0.0.1:{port}"
