"""Co-simulation overhead: the same scene with its bodies in the SPH process (`ditch run
--in-process`) and over Zenoh (sph, body, rotor and recorder processes, `ditch run`), each a
fresh process, interleaved round by round (the order turns each round, so a drift of the
machine's speed falls on both alike). Reports per configuration the overhead of its best run
against the best in-process run (this machine switches between two speeds ~1.5x apart, so the
best of several runs is the one measure that holds), the median of the per-round overheads with
each round's, the same for the fastest fifth of each run's 16-step windows ("fast5": the
speed also drifts within a run, up to 2x over seconds, and the fastest windows of both runs are
at the same machine speed; a cost of every step stays in it, an occasional one, such as the
recorder's flush or a burst of another thread, may fall in the slower windows and out of it),
the exchange wait per step the SPH service measured, and each process's CPU per
step (`cpu/step` of the run's summary).

    python benchmarks/cosim_overhead.py                       # cube-drop-2d, dp 0.018 and 0.01
    python benchmarks/cosim_overhead.py --scene heli-drop-calm --dp 0.04 --end 0.05
    python benchmarks/cosim_overhead.py --dp 0.018 --rounds 6 \\
        --config stack "spin20k:GOMP_SPINCOUNT=20000"     # A B against an environment change
    python benchmarks/cosim_overhead.py --json
    python benchmarks/cosim_overhead.py --paired --config lowlat "ordinary:DITCH_ZENOH_LOWLATENCY=0"
    python benchmarks/cosim_overhead.py --paired --both --config dynamic "static:DITCH_PAIR_SCHEDULE=static"

--paired runs each stack run at the same time as an in-process run of the same scene, the two
taking turns every 16 steps (services/assemble/baton.py), and compares window i of the one with
window i of the other: seconds apart, the other run waiting (its background work aside), so the ratio holds
where this machine's speed drifts between runs and within them.

A configuration is `NAME` (the stack as it is) or `NAME:VAR=VALUE,VAR=VALUE` (the stack with
those environment variables for the launcher and every service). The first step (numba's cache,
the other services' first) is timed apart by both paths and not counted.
"""
import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
WALL = re.compile(r"wall time\s+([0-9.]+) s stepping")
STEPS = re.compile(r"sim time\s+\S+ s in (\d+) steps")
PARTICLES = re.compile(r"particles\s+(\d+)")
EXCHANGE = re.compile(r"exchange\s+([0-9.]+) ms per step")
CPU = re.compile(r"cpu/step\s+(.*)")
FAST = re.compile(r"([0-9.]+) ms in the fastest fifth")


def parse_config(text: str):
    name, _, env = text.partition(":")
    pairs = {}
    for item in filter(None, env.split(",")):
        var, eq, value = item.partition("=")
        if not eq or not var:
            raise SystemExit(f"--config {text}: expected NAME or NAME:VAR=VALUE,...")
        pairs[var] = value
    return name, pairs


def per_step(r: dict) -> float:
    return r["wall_s"] / r["steps"]


def command(scene, dp, end, in_process, out_dir) -> list:
    cmd = [sys.executable, "-m", "services.cli", "run", scene, "--dp", str(dp), "--end", str(end)]
    # (a paired run waits for the other's windows: the step deadline must allow them)
    return cmd + (["--in-process"] if in_process else ["--out", out_dir, "--deadline", "120"])


def run_once(scene, dp, end, in_process, env_extra, out_dir) -> dict:
    cmd = command(scene, dp, end, in_process, out_dir)
    env = dict(os.environ, **env_extra)
    try:
        r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=3600)
    except subprocess.TimeoutExpired:
        raise SystemExit(f"{' '.join(cmd)}: no result within an hour") from None
    return parse(cmd, r.returncode, r.stdout + r.stderr)


def run_paired(scene, dp, end, env_extra, out_dir, both=False) -> tuple:
    """The stack and the in-process run at once, taking turns window by window
    (services/assemble/baton.py): (stack result, in-process result, per-window ratios).
    both: the configuration's environment for the in-process run too (an engine setting, whose
    overhead over the stack is then measured against the same engine)."""
    folder = tempfile.mkdtemp(dir=out_dir)
    for f in ("a2b", "b2a"):
        os.mkfifo(os.path.join(folder, f))
    procs = []
    for role, in_process, extra in (("a", False, env_extra), ("b", True, env_extra if both else {})):
        cmd = command(scene, dp, end, in_process, out_dir)
        env = dict(os.environ, **extra)
        env["DITCH_BENCH_BATON"] = f"{folder},{role}"
        procs.append((cmd, subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                                            stderr=subprocess.STDOUT, text=True)))
    # one that fails would leave the other waiting for its turn (or for the FIFO to open):
    # the first failure ends both
    texts = [None, None]
    readers = [threading.Thread(target=lambda i=i, p=p: texts.__setitem__(i, p.communicate()[0]))
               for i, (_, p) in enumerate(procs)]
    for t in readers:
        t.start()
    until = time.monotonic() + 3600
    while any(t.is_alive() for t in readers):
        failed = any(p.poll() not in (None, 0) for _, p in procs)
        if failed or time.monotonic() > until:
            for _, p in procs:
                if p.poll() is None:
                    p.kill()
        time.sleep(0.2)
    for t in readers:
        t.join()
    # the one that failed on its own is reported, not the one killed for it
    own = [i for i, (_, p) in enumerate(procs) if p.returncode not in (0, -9)]
    for i in own + [i for i in range(2) if i not in own]:
        parse(procs[i][0], procs[i][1].returncode, texts[i])
    res = [parse(cmd, p.returncode, text) for (cmd, p), text in zip(procs, texts)]
    a, b = ([float(x) for x in open(os.path.join(folder, f"{r}.windows"))] for r in "ab")
    # the first two windows overlap the other run's start (imports, numba's cache): left out
    ratios = [x / y for x, y in zip(a[2:], b[2:])]
    return res[0], res[1], ratios


def parse(cmd, returncode, text) -> dict:
    wall, steps = WALL.search(text), STEPS.search(text)
    if returncode != 0 or wall is None or steps is None:
        raise SystemExit(f"{' '.join(cmd)} failed (exit {returncode}):\n{text[-2000:]}")
    ex, cpu, fast = EXCHANGE.search(text), CPU.search(text), FAST.search(text)
    return {"wall_s": float(wall.group(1)), "steps": int(steps.group(1)),
            "particles": int(PARTICLES.search(text).group(1)),
            "exchange_ms": float(ex.group(1)) if ex else None,
            "cpu": cpu.group(1).strip() if cpu else "",
            "fast_ms": float(fast.group(1)) if fast else None}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", default="cube-drop-2d", help="a scene with a body")
    ap.add_argument("--dp", type=float, nargs="+", default=[0.018, 0.01])
    ap.add_argument("--end", type=float, default=0.03, help="simulated seconds per run")
    ap.add_argument("--rounds", type=int, default=4, help="rounds of (in-process, each config)")
    ap.add_argument("--config", nargs="+", default=["stack"],
                    help="NAME or NAME:VAR=VALUE,... (environment of a stack run)")
    ap.add_argument("--paired", action="store_true",
                    help="run each stack run beside an in-process run, the two taking turns "
                         "window by window, and compare window with window")
    ap.add_argument("--both", action="store_true",
                    help="with --paired: each configuration's environment for its in-process "
                         "partner too (an engine setting against itself over the stack)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.both and not args.paired:
        raise SystemExit("--both: only with --paired (unpaired rounds share one in-process run)")
    configs = [parse_config(c) for c in args.config]
    names = [n for n, _ in configs]
    if "in-process" in names or len(set(names)) != len(names):
        raise SystemExit("--config: names must be distinct and not 'in-process' (the baseline)")
    if args.paired:
        return paired(args, configs)
    rows = []
    with tempfile.TemporaryDirectory() as out:
        for dp in args.dp:
            names = ["in-process"] + [n for n, _ in configs]
            runs = {n: [] for n in names}
            for k in range(args.rounds):
                order = names[k % len(names):] + names[:k % len(names)]
                for n in order:
                    env = dict(configs)[n] if n != "in-process" else {}
                    runs[n].append(run_once(args.scene, dp, args.end, n == "in-process", env, out))
                    if not args.json:
                        r = runs[n][-1]
                        print(f"  dp {dp:g} round {k + 1} {n:>12}: {r['wall_s']:.2f} s, "
                              f"{r['steps']} steps", file=sys.stderr)
            base = runs["in-process"]
            for n, _ in configs:
                over = [100.0 * (per_step(c) / per_step(b) - 1.0) for b, c in zip(base, runs[n])]
                base_best = min(map(per_step, base))
                best = 100.0 * (min(map(per_step, runs[n])) / base_best - 1.0)
                ex = [c["exchange_ms"] for c in runs[n] if c["exchange_ms"] is not None]
                # the fastest fifth of each run's 16-step windows: both sides at the machine's
                # fast speed within one run (its speed also drifts within a run, over seconds)
                fast = [100.0 * (c["fast_ms"] / b["fast_ms"] - 1.0)
                        if c["fast_ms"] and b["fast_ms"] else None  # a run of < 80 steps
                        for b, c in zip(base, runs[n])]
                got = [o for o in fast if o is not None]
                rows.append({"dp": dp, "config": n, "particles": runs[n][0]["particles"],
                             "steps": runs[n][0]["steps"],
                             "in_process_ms_per_step": round(1e3 * base_best, 3),
                             "overhead_pct_best": round(best, 1),
                             "overhead_pct_median": round(statistics.median(over), 1),
                             "overhead_pct_rounds": [round(o, 1) for o in over],
                             "overhead_pct_fast_median": round(statistics.median(got), 1) if got else None,
                             "overhead_pct_fast_rounds": [None if o is None else round(o, 1) for o in fast],
                             "exchange_ms_median": round(statistics.median(ex), 3) if ex else None,
                             "cpu_per_step_last": runs[n][-1]["cpu"]})
    if args.json:
        print(json.dumps({"benchmark": "cosim-overhead", "scene": args.scene, "end": args.end,
                          "rounds": args.rounds, "runs": rows}))
        return 0
    print(f"{args.scene} to t = {args.end:g} s: stepping time per step over the stack against the "
          f"bodies in-process, {args.rounds} interleaved rounds: best of each against best of the "
          f"other (this machine's speed is bimodal, ~1.5x), the median of the rounds' ratios, "
          f"the median of the rounds' ratios of their fastest fifth of 16-step windows (fast5), "
          f"then each round (total; fast5)")
    print(f"{'dp':>6} {'particles':>10} {'config':>12} {'in-proc ms':>10} {'best':>7} {'median':>7} "
          f"{'fast5':>7} {'exchange ms':>11}  rounds")
    for r in rows:
        ex = f"{r['exchange_ms_median']:.3f}" if r["exchange_ms_median"] is not None else "-"
        fast5 = "-" if r["overhead_pct_fast_median"] is None else f"{r['overhead_pct_fast_median']:.1f}%"
        print(f"{r['dp']:>6g} {r['particles']:>10,} {r['config']:>12} "
              f"{r['in_process_ms_per_step']:>10.2f} {r['overhead_pct_best']:>6.1f}% "
              f"{r['overhead_pct_median']:>6.1f}% {fast5:>7} {ex:>11}  "
              + " ".join(f"{o:+.1f}" for o in r["overhead_pct_rounds"]) + "; "
              + " ".join("-" if o is None else f"{o:+.1f}" for o in r["overhead_pct_fast_rounds"]))
        if r["cpu_per_step_last"]:
            print(f"{'':>30}cpu/step (last round): {r['cpu_per_step_last']}")
    return 0


def paired(args, configs) -> int:
    """--paired: per configuration and round, a stack run and an in-process run taking turns;
    the overhead of each window pair, their median over a round, and the median of the rounds."""
    rows = []
    with tempfile.TemporaryDirectory() as out:
        for dp in args.dp:
            got = {n: [] for n, _ in configs}
            for k in range(args.rounds):
                for n, env in (configs[k % len(configs):] + configs[:k % len(configs)]):
                    stack, alone, ratios = run_paired(args.scene, dp, args.end, env, out,
                                                      args.both)
                    if len(ratios) < 3:
                        raise SystemExit(f"dp {dp:g}: {len(ratios) + 2} windows of 16 steps; "
                                         f"give a later --end for at least 5")
                    got[n].append((stack, alone, ratios))
                    if not args.json:
                        print(f"  dp {dp:g} round {k + 1} {n:>12}: {len(ratios)} window pairs, "
                              f"median {100 * (statistics.median(ratios) - 1):+.1f} %",
                              file=sys.stderr)
            for n, _ in configs:
                rounds = [100.0 * (statistics.median(r) - 1.0) for _, _, r in got[n]]
                every = sorted(100.0 * (x - 1.0) for _, _, r in got[n] for x in r)
                q = statistics.quantiles(every, n=4)
                ex = [s["exchange_ms"] for s, _, _ in got[n] if s["exchange_ms"] is not None]
                rows.append({"dp": dp, "config": n, "particles": got[n][0][0]["particles"],
                             "steps": got[n][0][0]["steps"], "window_pairs": len(every),
                             "in_process_ms_per_step": round(
                                 1e3 * min(per_step(a) for _, a, _ in got[n]), 3),
                             "overhead_pct_median": round(statistics.median(rounds), 1),
                             "overhead_pct_rounds": [round(o, 1) for o in rounds],
                             "overhead_pct_windows_quartiles": [round(v, 1) for v in q],
                             "exchange_ms_median": round(statistics.median(ex), 3) if ex else None,
                             "cpu_per_step_last": got[n][-1][0]["cpu"]})
    if args.json:
        print(json.dumps({"benchmark": "cosim-overhead-paired", "scene": args.scene,
                          "end": args.end, "rounds": args.rounds, "runs": rows}))
        return 0
    print(f"{args.scene} to t = {args.end:g} s, paired: each stack run beside an in-process run, "
          f"the two taking turns every 16 steps; the overhead of window i over the stack against "
          f"window i in-process (seconds apart), the median per round, the median of "
          f"{args.rounds} rounds, and the quartiles of every window pair")
    print(f"{'dp':>6} {'particles':>10} {'config':>12} {'in-proc ms':>10} {'median':>7} "
          f"{'quartiles':>17} {'exchange ms':>11}  rounds")
    for r in rows:
        ex = f"{r['exchange_ms_median']:.3f}" if r["exchange_ms_median"] is not None else "-"
        qs = " / ".join(f"{v:+.1f}" for v in r["overhead_pct_windows_quartiles"])
        print(f"{r['dp']:>6g} {r['particles']:>10,} {r['config']:>12} "
              f"{r['in_process_ms_per_step']:>10.2f} {r['overhead_pct_median']:>6.1f}% "
              f"{qs:>17} {ex:>11}  " + " ".join(f"{o:+.1f}" for o in r["overhead_pct_rounds"]))
        if r["cpu_per_step_last"]:
            print(f"{'':>30}cpu/step (last round): {r['cpu_per_step_last']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
