"""The floor of the stack's per-step exchange: the step protocol's round trip (loads out, state
back) between two processes with no SPH in them, through a router as the stack runs (services
are clients of the launcher's router), the same with a direct link between the two stepping
processes for their step inputs, and directly between peers (no router); with and without a third
process subscribed to both keys (the recorder's place). Reports the round trip and the CPU
each process spends per step, which on a 2-core machine the SPH's threads lose.

    python benchmarks/exchange_floor.py                # 3000 round trips per topology
    python benchmarks/exchange_floor.py --steps 5000 --json
    python benchmarks/exchange_floor.py --handler channel
    python benchmarks/exchange_floor.py --handler channel --topology router hybrid

The messages are the stack's own (schemas.Loads and schemas.BodyState, step publishers: RELIABLE,
BLOCK, real-time priority, express) and every session is configured by services/cosim/transport.py.
"""
import argparse
import json
import multiprocessing as mp
import os
import resource
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _session(listen=(), connect=(), router=""):
    import zenoh
    from services.cosim import transport
    return zenoh.open(transport.config(listen=list(listen), connect=list(connect), router=router,
                                       mode="peer"))


def _sessions(conf):
    """(session the step input comes in on, [every session of the process, each of which the
    step output goes out on]): the one session, or with conf["direct"] = ("listen" or "connect",
    endpoint) the router's and a direct link between the two stepping processes (the input on
    the link, the output on both)."""
    import zenoh
    from services.cosim import transport
    conf = dict(conf)
    direct = conf.pop("direct", None)
    s = _session(**conf)
    if direct is None:
        return s, [s]
    how, where = direct  # (the stack has no such link: see the README, 2026-12-21 (2))
    d = zenoh.open(transport.config(listen=[where] if how == "listen" else [],
                                    connect=[where] if how == "connect" else [],
                                    mode="peer" if how == "listen" else "client"))
    return d, [d, s]


def _inbox(s, key, handler):
    """(subscriber, get(timeout) -> payload bytes): a Python callback filling a queue.Queue (as
    the services' Inbox did) or a queue.SimpleQueue (C, no Python-level condition), or Zenoh's
    own FIFO channel, read by the waiting thread."""
    if handler in ("callback", "simplequeue"):
        import queue
        q = queue.Queue() if handler == "callback" else queue.SimpleQueue()
        sub = s.declare_subscriber(key, lambda x: q.put(bytes(x.payload.to_bytes())))
        return sub, lambda timeout: q.get(timeout=timeout)
    sub = s.declare_subscriber(key)
    return sub, lambda timeout: bytes(sub.recv().payload.to_bytes())


def _fluid(conf, steps, ready, go, out, handler):
    """The SPH's side: loads k out, wait for state k + 1 (the body's answer)."""
    import numpy as np
    import schemas
    from services.cosim import keys
    s, outs = _sessions(conf)
    sub, get = _inbox(s, "floor/body/state", handler)
    pubs = [keys.step_publisher(o, "floor/sph/loads") for o in outs]
    ready.set()
    go.wait()
    time.sleep(0.5)  # the others' subscriptions have propagated
    f = np.array([1.0, 2.0, 3.0])
    rt = []
    c0, w0 = _cpu(), time.perf_counter()
    for k in range(steps):
        t = time.perf_counter()
        data = schemas.encode(schemas.Loads(step=k, sim_time=1e-4 * k, dt=1e-4,
                                            force=schemas.vec3(f), moment=schemas.vec3(f)))
        for pub in pubs:
            pub.put(data)
        msg = schemas.decode(schemas.BodyState, get(10.0))
        assert msg.step == k + 1
        rt.append(time.perf_counter() - t)
    out.put({"side": "fluid", "cpu_s": _cpu() - c0, "wall_s": time.perf_counter() - w0,
             "round_trip_us": [1e6 * statistics.median(rt), 1e6 * sorted(rt)[int(0.9 * len(rt))]]})
    sub.undeclare()
    for o in outs:  # every session of this process (the input's among them)
        o.close()


def _body(conf, steps, ready, go, out, handler):
    """The body's side: wait for loads k, answer with state k + 1."""
    import numpy as np
    import schemas
    from services.cosim import keys
    s, outs = _sessions(conf)
    sub, get = _inbox(s, "floor/sph/loads", handler)
    pubs = [keys.step_publisher(o, "floor/body/state") for o in outs]
    ready.set()
    go.wait()
    x = np.array([1.0, 2.0, 3.0])
    c0 = None
    for k in range(steps):
        loads = schemas.decode(schemas.Loads, get(30.0))
        if c0 is None:
            c0 = _cpu()
        data = schemas.encode(schemas.BodyState(
            step=loads.step + 1, sim_time=loads.sim_time + loads.dt, position=schemas.vec3(x),
            orientation=schemas.quat([1.0, 0, 0, 0]), velocity=schemas.vec3(x),
            angular_velocity=schemas.vec3(x), acceleration=schemas.vec3(x),
            angular_acceleration=schemas.vec3(x)))
        for pub in pubs:
            pub.put(data)
    out.put({"side": "body", "cpu_s": _cpu() - c0})
    time.sleep(0.3)
    sub.undeclare()
    for o in outs:  # every session of this process (the input's among them)
        o.close()


def _listener(conf, steps, ready, go, out, handler):
    """The recorder's place: subscribed to both keys, keeps the payloads."""
    s = _session(**conf)
    sub, get = _inbox(s, "floor/**", handler)
    ready.set()
    go.wait()
    got, c0 = 0, None
    while got < 2 * steps:
        get(30.0)
        if c0 is None:
            c0 = _cpu()
        got += 1
    out.put({"side": "recorder", "cpu_s": _cpu() - c0})
    sub.undeclare()
    s.close()


def _router(port, ready, stop, out):
    import zenoh
    from services.cosim import transport
    s = zenoh.open(transport.config(listen=[transport.endpoint(port)], mode="router"))
    ready.set()
    c0 = _cpu()
    stop.wait()
    out.put({"side": "router", "cpu_s": _cpu() - c0})
    s.close()


def measure(topology: str, steps: int, recorder: bool, handler: str = "callback") -> dict:
    from services.cosim import transport
    ctx = mp.get_context("spawn")
    out, go, stop = ctx.Queue(), ctx.Event(), ctx.Event()
    procs, readies = [], []
    ports = [transport.free_port() for _ in range(3)]
    if topology in ("router", "hybrid"):
        r = ctx.Event()
        router = ctx.Process(target=_router, args=(ports[0], r, stop, out))
        router.start()
        r.wait(30)
        where = transport.endpoint(ports[0])
        confs = [{"router": where}] * 3
        if topology == "hybrid":  # a direct link between the two stepping processes
            link = transport.endpoint(ports[1])
            confs = [{"router": where, "direct": ("listen", link)},
                     {"router": where, "direct": ("connect", link)}, {"router": where}]
    else:  # peers: the fluid listens, the others connect to it and to each other
        e = [transport.endpoint(p) for p in ports]
        confs = [{"listen": [e[0]]}, {"listen": [e[1]], "connect": [e[0]]},
                 {"listen": [e[2]], "connect": [e[0], e[1]]}]
        router = None
    roles = [_fluid, _body] + ([_listener] if recorder else [])
    for role, conf in zip(roles, confs):
        ready = ctx.Event()
        p = ctx.Process(target=role, args=(conf, steps, ready, go, out, handler))
        p.start()
        readies.append(ready)
        procs.append(p)
        if topology == "hybrid":  # the link's listener first: a client's open needs it up
            ready.wait(60)
    for r in readies:
        r.wait(60)
    time.sleep(0.5)
    go.set()
    res = {}
    for _ in procs:
        d = out.get(timeout=600)
        res[d.pop("side")] = d
    stop.set()
    if router is not None:
        d = out.get(timeout=30)
        res[d.pop("side")] = d
        router.join(10)
    for p in procs:
        p.join(10)
    per = {k: round(1e6 * v["cpu_s"] / steps, 1) for k, v in res.items()}
    return {"topology": topology, "recorder": recorder, "handler": handler, "steps": steps,
            "round_trip_us_p50": round(res["fluid"]["round_trip_us"][0], 1),
            "round_trip_us_p90": round(res["fluid"]["round_trip_us"][1], 1),
            "cpu_us_per_step": per, "cpu_us_per_step_total": round(sum(per.values()), 1)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--handler", nargs="+", default=["callback", "simplequeue", "channel"],
                    choices=("callback", "simplequeue", "channel"),
                    help="how a waiting process gets its message: a Python callback filling a "
                         "queue (the services' Inbox) or Zenoh's FIFO channel")
    ap.add_argument("--topology", nargs="+", default=["router", "hybrid", "peers"],
                    choices=("router", "hybrid", "peers"),
                    help="router: every process a client of a router (the stack); hybrid: the "
                         "same plus a direct link between the two stepping processes, which "
                         "carries their step inputs (outputs go out on both); peers: no router")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    rows = [measure(t, args.steps, rec, h) for t in args.topology for rec in (False, True)
            for h in args.handler]
    if args.json:
        print(json.dumps({"benchmark": "exchange-floor", "cpus": os.cpu_count(), "runs": rows}))
        return 0
    print(f"step protocol round trip (loads out, state back), {args.steps} steps, no SPH")
    print(f"{'topology':>9} {'recorder':>9} {'handler':>9} {'p50 us':>8} {'p90 us':>8} {'CPU us/step':>12}  by process")
    for r in rows:
        by = ", ".join(f"{k} {v}" for k, v in r["cpu_us_per_step"].items())
        print(f"{r['topology']:>9} {('yes' if r['recorder'] else 'no'):>9} {r['handler']:>9} "
              f"{r['round_trip_us_p50']:>8} {r['round_trip_us_p90']:>8} "
              f"{r['cpu_us_per_step_total']:>12}  {by}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
