"""Co-simulation overhead: the same floating-body scene coupled in one process and over Zenoh
(separate sph, body and recorder processes), at three sizes; and the mean per-step exchange
latency (the body state's round trip as the SPH service waits for it).

    python benchmarks/cosim_overhead.py              # dp 0.08, 0.018, 0.01 of cube-drop-2d
    python benchmarks/cosim_overhead.py --scene floating-cube-3d --dp 2.0 1.0 0.6 --end 0.3
    python benchmarks/cosim_overhead.py --json
"""
import argparse
import json
import sys
import tempfile


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", default="cube-drop-2d", help="a scene with a body")
    ap.add_argument("--dp", type=float, nargs="+", default=[0.08, 0.018, 0.01])
    ap.add_argument("--end", type=float, default=0.06, help="simulated seconds per run")
    ap.add_argument("--repeat", type=int, default=3, help="best of N runs of each (noise)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    from services.cosim.launcher import launch
    from services.scene import load_scene
    from services.assemble.run import build_run
    from sph_engine.solver import advance

    rows = []
    for dp in args.dp:
        over = {"sph.dp": dp, "time.end": args.end}
        scene = load_scene(args.scene, over)
        t_in, t_co, res = float("inf"), float("inf"), None
        for _ in range(args.repeat):
            run = build_run(scene)
            advance(run, scene.time.end, max_steps=1)  # compile outside the timing
            run.wall_s, run.wall_steps = 0.0, 0
            advance(run, scene.time.end)
            t_in = min(t_in, run.wall_s)
            with tempfile.TemporaryDirectory() as out:
                res = launch(args.scene, over, out_dir=out, quiet=True)
            if not res.ok:
                print(f"co-simulation failed: {res.message}", file=sys.stderr)
                return 1
            # the SPH service's stepping time, its waits for the body state included
            t_co = min(t_co, res.progress["wall_s"])
        steps = res.progress["steps"]
        per_step_in = t_in / run.wall_steps
        per_step_co = t_co / steps
        rows.append({"dp": dp, "particles": run.p.n, "steps": steps,
                     "in_process_s": round(t_in, 3), "cosim_s": round(t_co, 3),
                     "overhead_pct": round(100 * (per_step_co / per_step_in - 1), 1),
                     "exchange_ms_per_step": round(1e3 * (per_step_co - per_step_in), 3),
                     "launch_total_s": round(res.wall_s, 2)})
    if args.json:
        print(json.dumps({"benchmark": "cosim-overhead", "scene": args.scene, "runs": rows}))
        return 0
    print(f"{args.scene}: stepping wall time in one process vs over Zenoh (sph + body + recorder)")
    print(f"{'dp':>6} {'particles':>10} {'steps':>6} {'in-proc s':>10} {'zenoh s':>9} {'overhead':>9} "
          f"{'ms/step exch':>12} {'launch s':>9}")
    for r in rows:
        print(f"{r['dp']:>6g} {r['particles']:>10,} {r['steps']:>6} {r['in_process_s']:>10.2f} "
              f"{r['cosim_s']:>9.2f} {r['overhead_pct']:>8.1f}% {r['exchange_ms_per_step']:>12.3f} "
              f"{r['launch_total_s']:>9.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
