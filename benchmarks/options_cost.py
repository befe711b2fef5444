"""What each formulation option costs: ns per particle-step of the scene with one option changed,
against the defaults, interleaved (A B C ... A B C ...) so the machine's drift hits all alike.

    python benchmarks/options_cost.py                       # dam-break-2d at dp 0.01 (~30k)
    python benchmarks/options_cost.py --scene dam-break-3d --dp 0.03 --steps 40 --repeat 3
    python benchmarks/options_cost.py --json

Each run: build, one warm-up step (JIT compile or cache load, not counted), then --steps
steps from the same start. The figure per option is its fastest round: on a shared machine
other work only ever adds time, and this one drifts by 1.5x within a minute; the medians and
every round are printed too. Per time step and per force evaluation: the one-evaluation
integrators do half the pair work of the symplectic default. An option that is off costs
nothing: its code is not in the compiled loop.
"""
import argparse
import json
import statistics
import sys

OPTIONS = {
    "defaults": {},
    "verlet": {"sph.integrator": "verlet"},
    "leapfrog": {"sph.integrator": "leapfrog"},
    "semi-implicit-euler": {"sph.integrator": "semi-implicit-euler"},
    "laminar": {"sph.viscosity": "laminar"},
    "laminar-sps": {"sph.viscosity": "laminar-sps"},
    "xsph 0.5": {"sph.xsph": 0.5},
    "shepard filter /30": {"sph.density_filter": "shepard"},
    "mls filter /30": {"sph.density_filter": "mls"},
    "shepard kernel corr.": {"sph.kernel_correction": "shepard"},
    "gradient kernel corr.": {"sph.kernel_correction": "gradient"},
    "mdbc": {"boundary.method": "mdbc"},
    "shifting (lind)": {"sph.shifting": "lind"},
    "verlet list": {"sph.neighbours": "verlet-list"},
    "verlet + verlet list": {"sph.integrator": "verlet", "sph.neighbours": "verlet-list"},
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", default="dam-break-2d")
    ap.add_argument("--dp", type=float, default=0.01)
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--only", nargs="+", choices=list(OPTIONS), help="a subset (defaults always)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    import numba
    from services.assemble.run import build_run
    from services.scene import load_scene
    from sph_engine.solver import advance, restart_wall_clock

    names = ["defaults"] + [n for n in (args.only or OPTIONS) if n != "defaults"]
    ns = {n: [] for n in names}
    info = {}
    for _ in range(args.repeat):
        for name in names:
            scene = load_scene(args.scene, {"sph.dp": args.dp, **OPTIONS[name]})
            run = build_run(scene)
            advance(run, 1e9, max_steps=1)
            restart_wall_clock(run)
            advance(run, 1e9, max_steps=args.steps)
            ns[name].append(1e9 * run.wall_s / (run.wall_steps * run.p.n))
            info[name] = (run.p.n, scene.sph.force_evaluations)
    base, base_med = min(ns["defaults"]), statistics.median(ns["defaults"])
    rows = [{"option": n, "particles": info[n][0], "force_evaluations": info[n][1],
             "ns_per_particle_step": round(min(ns[n]), 1),
             "median_ns": round(statistics.median(ns[n]), 1),
             "all_ns": [round(v, 1) for v in ns[n]],
             "cost_vs_defaults": round(min(ns[n]) / base - 1.0, 3),
             "median_cost_vs_defaults": round(statistics.median(ns[n]) / base_med - 1.0, 3)}
            for n in names]
    out = {"scene": args.scene, "dp": args.dp, "steps": args.steps, "repeat": args.repeat,
           "threads": numba.get_num_threads(), "rows": rows}
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"{args.scene} dp {args.dp}, {rows[0]['particles']:,} particles, {args.steps} steps x "
          f"{args.repeat} interleaved rounds, {out['threads']} threads (fastest round per option)")
    print(f"{'option':>22} {'evals/step':>10} {'ns/p-step':>10} {'vs defaults':>12} "
          f"{'(medians)':>10}  rounds")
    for r in rows:
        print(f"{r['option']:>22} {r['force_evaluations']:>10} {r['ns_per_particle_step']:>10} "
              f"{100 * r['cost_vs_defaults']:>+11.1f}% {100 * r['median_cost_vs_defaults']:>+9.1f}%"
              f"  {r['all_ns']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
