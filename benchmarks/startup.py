"""The fixed cost of a run over the stack: where the seconds go in `launcher.launch` when there
is almost nothing to step (the part every run, every test of the stack and every point of a
parameter study pays once). In this process, with its imports warm: a fresh `ditch run` also
pays its interpreter's start and imports (~1 s), which this does not show.

    python benchmarks/startup.py                                  # cube-drop-2d, 3 steps, 5 runs
    python benchmarks/startup.py --scene heli-drop-calm --end 0.0005 --runs 3

Each run is `launcher.launch` with the launcher's phases timed (scene read, services up and
announced, stepping, stop and log closed; the rest: the router opened, the run's folder and
credentials, the processes spawned, the log checked); numba's cache is warmed by one run first,
not counted. Prints the median of each phase over the runs.
"""
import argparse
import functools
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

# the launcher's steps, in the order a run takes them (services/cosim/launcher.py): the
# function's name, and "Stack." for a method of the launcher's Stack
PHASES = (("load_scene", "scene read"), ("wait_for_services", "services up"),
          ("supervise", "stepping"), ("Stack.stop_all", "stop, log closed"))


def timed_launch(launcher, scene: str, overrides: dict, out: str) -> dict:
    """One run; seconds per phase, and "total"."""
    spent = {}
    owners = {name: (launcher.Stack if name.startswith("Stack.") else launcher,
                     name.split(".")[-1]) for name, _ in PHASES}
    saved = {name: getattr(*owners[name]) for name, _ in PHASES}

    def clock(name, f):
        @functools.wraps(f)
        def g(*a, **k):
            t = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                spent[name] = spent.get(name, 0.0) + time.perf_counter() - t
        return g

    for name, f in saved.items():
        setattr(*owners[name], clock(name, f))
    try:
        t0 = time.perf_counter()
        result = launcher.launch(scene, overrides, out_dir=out, quiet=True)
        spent["total"] = time.perf_counter() - t0
        # the rest: the router opened, the run's folder, credentials, the processes spawned
        spent["rest"] = spent["total"] - sum(spent.get(name, 0.0) for name, _ in PHASES)
    finally:
        for name, f in saved.items():
            setattr(*owners[name], f)
    if not result.ok:
        raise SystemExit(f"the run failed: {result.failed}: {result.message}")
    return spent


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", default="cube-drop-2d")
    ap.add_argument("--dp", type=float, default=0.05)
    ap.add_argument("--end", type=float, default=0.0005, help="time.end [s]")
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args(argv)
    if args.runs < 1:
        raise SystemExit("--runs: at least 1")
    from services.cosim import launcher
    overrides = {"sph.dp": args.dp, "time.end": args.end}
    with tempfile.TemporaryDirectory() as out:
        timed_launch(launcher, args.scene, overrides, out)  # numba's cache warm
        runs = [timed_launch(launcher, args.scene, overrides, out) for _ in range(args.runs)]
    print(f"{args.scene}, dp {args.dp:g}, to t = {args.end:g} s: median of {args.runs} runs [s]")
    for name, label in PHASES + (("rest", "router, spawn, rest"), ("total", "total")):
        vals = [r.get(name, 0.0) for r in runs]
        print(f"  {label:<18} {statistics.median(vals):6.2f}   "
              f"({' '.join(f'{v:.2f}' for v in vals)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
