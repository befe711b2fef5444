"""Time per step of a scene in one process, for side-by-side comparisons of two checkouts (a
feature that a scene does not use must cost it nothing) or of one scene with and without an
option. Prints one JSON line per run: scene, particles, steps, seconds per step (best of
--repeat, compile excluded) and particle-steps per second.

    python benchmarks/step_cost.py --scene cube-drop-2d --dp 0.01 --steps 300
    python benchmarks/step_cost.py --scene wedge-entry-2d --set probes.every=1000000

Run it alternately in the two checkouts (A B A B) on the same machine: this machine's speed
drifts between hours, so only side-by-side ratios mean anything.
"""
import argparse
import json
import time


def _value(text):
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", default="cube-drop-2d")
    ap.add_argument("--dp", type=float, default=None)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--set", action="append", default=[], metavar="TABLE.KEY=VALUE")
    args = ap.parse_args(argv)
    from services.assemble.run import build_run
    from services.scene import load_scene
    from sph_engine.solver import advance
    over = {k: _value(v) for k, v in (s.split("=", 1) for s in args.set)}
    if args.dp:
        over["sph.dp"] = args.dp
    scene = load_scene(args.scene, over)
    on_step = None
    best = float("inf")
    for _ in range(args.repeat):
        run = build_run(scene)
        if getattr(scene, "probes", None):  # this checkout records probes: sample them as a run does
            from services.assemble.probes import ProbeLog, ProbeSampler
            on_step = ProbeLog(ProbeSampler(scene, run))
        kw = {"on_step": on_step} if on_step is not None else {}
        advance(run, 1e9, max_steps=1, **kw)  # compile / load the cache outside the timing
        t0 = time.perf_counter()
        advance(run, 1e9, max_steps=args.steps, **kw)
        best = min(best, (time.perf_counter() - t0) / args.steps)
    print(json.dumps({"scene": scene.name, "particles": run.p.n, "steps": args.steps,
                      "s_per_step": best, "particle_steps_per_s": round(run.p.n / best)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
