"""The pair loops' schedule (sph_engine/schedule.py): work taken from a shared counter against
numba's static split, in one process.

    python benchmarks/schedule_ab.py --scene cube-drop-2d --dp 0.018 --steps 48 --rounds 8
    python benchmarks/schedule_ab.py --scene heli-drop-calm --dp 0.04 --load 1
    python benchmarks/schedule_ab.py --scene dam-break-3d --dp 0.03 --steps 10 --set sph.pair_loop=gather
    python benchmarks/schedule_ab.py --scene dam-break-3d --dp 0.03 --steps 10 --scaling

Default: the pair loop's two schedules in turns of --steps steps of one run (the order
turns each round), the median of the rounds' time ratios. --load MS: beside a process that is
busy MS ms in every 10 ms (the other processes of a co-simulation on a machine with no core to
spare). --scaling: the step's time on one thread and on all, for the schedule this process has
(DITCH_PAIR_SCHEDULE=static: numba's static split). Compile time is spent before the timing
(20 steps). Either pair loop: the scene's (`--set sph.pair_loop=gather` for the other).
"""
import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

HOG = """
import time
while True:
    t = time.perf_counter()
    while time.perf_counter() - t < {busy}:
        pass
    time.sleep({idle})
"""


def _timed(run, steps, step) -> float:
    t0 = time.perf_counter()
    for _ in range(steps):
        step(run)
    return (time.perf_counter() - t0) / steps * 1e3


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", default="cube-drop-2d")
    ap.add_argument("--dp", type=float, default=None)
    ap.add_argument("--steps", type=int, default=48, help="steps per turn")
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--load", type=float, default=0.0, help="ms busy in every 10 ms beside")
    ap.add_argument("--scaling", action="store_true", help="one thread against all instead")
    ap.add_argument("--set", action="append", default=[], metavar="TABLE.KEY=VALUE")
    args = ap.parse_args(argv)
    if not 0.0 <= args.load < 10.0:
        raise SystemExit("--load: ms busy in every 10 ms, 0 <= MS < 10")
    if args.steps < 1 or args.rounds < 1:
        raise SystemExit("--steps and --rounds: at least 1")
    import numba
    from services.assemble.run import build_run
    from services.scene import load_scene
    from sph_engine import schedule
    from sph_engine.solver import step
    from services.cli import parse_assignments
    over = parse_assignments(args.set, "--set", dotted=True)  # as `ditch run --set`
    over.setdefault("time.end", 1e6)
    if args.dp:
        over["sph.dp"] = args.dp
    run = build_run(load_scene(args.scene, over))
    for _ in range(20):  # compiling, the first sorts
        step(run)
    threads = numba.get_num_threads()
    if args.scaling and threads < 2:
        raise SystemExit("--scaling: this process has one thread (NUMBA_NUM_THREADS)")
    variants = ((1, threads) if args.scaling else (True, False))
    times = {v: [] for v in variants}
    hog, dynamic = None, schedule.DYNAMIC
    try:
        if args.load:
            code = HOG.format(busy=args.load * 1e-3, idle=(10.0 - args.load) * 1e-3)
            hog = subprocess.Popen([sys.executable, "-c", code])
            time.sleep(0.5)  # its start-up not in the first turn
        for r in range(args.rounds):
            for v in (variants if r % 2 == 0 else variants[::-1]):
                if args.scaling:
                    numba.set_num_threads(v)
                else:
                    schedule.DYNAMIC = v
                times[v].append(_timed(run, args.steps, step))
    finally:
        numba.set_num_threads(threads)
        schedule.DYNAMIC = dynamic
        if hog is not None:
            hog.kill()
    a, b = variants
    ratios = [x / y for x, y in zip(times[a], times[b])]
    what = (f"one thread / {threads} ({'dynamic' if schedule.DYNAMIC else 'static'} schedule)"
            if args.scaling else
            f"dynamic / static ({'pair-once' if run.opts.pair_once else 'gather'} loop)")
    print(f"{args.scene}, {run.p.rho.size:,} particles, load {args.load:g} ms in 10: {what} "
          f"median {statistics.median(ratios):.3f}, rounds {' '.join(f'{x:.3f}' for x in ratios)}; "
          f"ms per step {statistics.median(times[a]):.2f} / {statistics.median(times[b]):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
