"""Throughput of the fluid solver on the 3D dam break (the scene `dam-break-3d`).

Runs a fixed number of steps after a warm-up step (JIT compile or cache load, reported
separately) at three resolutions, and prints particles, steps, wall seconds, particle-steps per
second, ns per particle-step and per fluid particle-step, the interacting pairs per particle
(each pair counted for both of its particles) and ns per pair and force evaluation (the pair
loop's unit of work: a particle's cost follows its pairs, which the tank's wall share and the
resolution set), and peak array memory per particle (tracemalloc: numpy buffers of the run,
from the build on; the modules are imported before it).

    python benchmarks/dam_break_3d.py                 # dp = 0.02 (~146k), 0.03, 0.04
    python benchmarks/dam_break_3d.py --steps 50 --dp 0.02
    python benchmarks/dam_break_3d.py --cold          # empty numba cache: true compile time
    python benchmarks/dam_break_3d.py --json
    python benchmarks/dam_break_3d.py --dp 0.02 --integrator symplectic verlet --repeat 2
                                                      # interleaved A B A B
    python benchmarks/dam_break_3d.py --dp 0.02 --neighbours cell-list verlet-list --repeat 2
    python benchmarks/dam_break_3d.py --dp 0.02 --pair-loop gather pair-once --repeat 2
    python benchmarks/dam_break_3d.py --dp 0.04 0.03 0.02 0.015 0.0125 0.01 --steps 20 --repeat 3
                                      # the size sweep, 27k to 915k, each size once a round;
                                      # the best round of each size and their spread
    python benchmarks/dam_break_3d.py --dp 0.03 --start 0.3   # mid-run: the splashing flow
                                      # from t = 0.3 s (the state is made once and cached)

Against PySPH: benchmarks/pysph_peer.py runs PySPH's dam_break_3d and this side by side
(A B A B); a ratio to a stored figure would mean nothing on a machine whose speed drifts.
"""
import argparse
import json
import os
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path


def midrun_state(scene, start: float, variant: tuple):
    """(arrays, info) of the dam break at flow time `start` (services/assemble/checkpoint.py's
    fluid state), run once per dp and variant and kept in benchmarks/.cache/midrun."""
    import numpy as np
    from services.assemble.checkpoint import fluid_state
    from services.assemble.run import build_run
    from sph_engine.solver import advance
    folder = Path(__file__).resolve().parent / ".cache" / "midrun"
    path = folder / (f"dam-break-3d-dp{scene.sph.dp:g}-t{start:g}-" + "-".join(variant) + ".npz")
    if not path.is_file():
        print(f"making the state at t = {start:g} s: {path.name} (once) ...", file=sys.stderr)
        run = build_run(scene)
        t0 = time.perf_counter()
        advance(run, start)
        arrays, info = fluid_state(run)
        folder.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        np.savez(tmp, info=json.dumps(info), **arrays)
        os.replace(tmp, path)
        print(f"  {run.step} steps in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    with np.load(path) as d:
        info = json.loads(str(d["info"]))
        return {k: d[k] for k in d.files if k != "info"}, info


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dp", type=float, nargs="+", default=[0.04, 0.03, 0.02])
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--cold", action="store_true", help="compile into an empty numba cache")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--integrator", nargs="+", default=["symplectic"],
                    help="sph.integrator values, run interleaved at each dp (A B A B)")
    ap.add_argument("--neighbours", nargs="+", default=["cell-list"],
                    help="sph.neighbours values, interleaved like the integrators")
    ap.add_argument("--pair-loop", nargs="+", default=["auto"],
                    help="sph.pair_loop values (gather, pair-once, auto), interleaved likewise")
    ap.add_argument("--start", type=float, default=0.0,
                    help="time the steps from this flow time [s] on (the state at it is made "
                         "once per variant, untimed, and cached in benchmarks/.cache/midrun)")
    ap.add_argument("--repeat", type=int, default=1, help="rounds of the interleaved runs")
    args = ap.parse_args(argv)
    if args.cold:
        os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="ditch-numba-")
    import numba
    from services.scene import load_scene
    from services.assemble.run import build_run
    from sph_engine.solver import advance, restart_wall_clock
    from services.assemble.checkpoint import restore_fluid
    from sph_engine.kinds import FLUID

    # the modules a build imports (a fixed ~15-20 MB of code objects, not per particle) are
    # loaded by a coarse build first, so tracemalloc's peak below is the run's own memory
    build_run(load_scene("dam-break-3d", {"sph.dp": 0.1}))
    rows = []
    # rounds outermost: every size and variant once per round, so a drift of the machine's
    # speed between rounds falls on all of them alike (the best of each is compared below)
    plan = [(dp, integ, nb, loop) for _ in range(args.repeat)
            for dp in sorted(args.dp, reverse=True) for integ in args.integrator
            for nb in args.neighbours for loop in args.pair_loop]
    for dp, integ, nb, loop in plan:
        scene = load_scene("dam-break-3d", {"sph.dp": dp, "sph.integrator": integ,
                                            "sph.neighbours": nb, "sph.pair_loop": loop})
        if args.start > 0.0:
            midrun_state(scene, args.start, (integ, nb, loop))  # made (untimed) if not cached
        tracemalloc.start()
        run = build_run(scene)
        if args.start > 0.0:
            restore_fluid(run, *midrun_state(scene, args.start, (integ, nb, loop)))
        t0 = time.perf_counter()
        advance(run, 10.0, max_steps=1)
        first = time.perf_counter() - t0
        restart_wall_clock(run)
        advance(run, 10.0, max_steps=args.steps)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        n = run.p.n
        n_fluid = int((run.p.kind == FLUID).sum())
        ps = n * run.wall_steps / run.wall_s
        builds = run.nlist.builds if run.nlist is not None else None  # before the count's
        pairs = interacting_pairs(run)  # after the timing: at the last step's state
        evaluations = run.wall_steps * scene.sph.force_evaluations
        rows.append({"dp": dp, "integrator": integ, "neighbours": nb,
                     "pair_loop": "pair-once" if scene.sph.pair_once else "gather",
                     "pair_loop_asked": loop,
                     "fluid_particles": n_fluid,
                     "list_builds": builds,
                     "force_evaluations_per_step": scene.sph.force_evaluations, "particles": n, "steps": run.wall_steps,
                     "wall_s": round(run.wall_s, 3), "first_step_s": round(first, 3),
                     "particle_steps_per_s": round(ps), "s_per_step": round(run.wall_s / run.wall_steps, 4),
                     "ns_per_particle_step": round(1e9 / ps, 1),
                     # the dam break's walls are a fixed number of layers: the finer the dp,
                     # the larger the fluid's share and the more pairs a particle has
                     "ns_per_fluid_particle_step": round(1e9 * run.wall_s / (run.wall_steps * n_fluid), 1),
                     "peak_bytes_per_particle": round(peak / n),
                     # the pair loop's unit of work: the cost per particle follows the pairs
                     # per particle, which the scene's wall share and its resolution set
                     "pairs": pairs, "pairs_per_particle": round(2.0 * pairs / n, 1),
                     "ns_per_pair": round(1e9 * run.wall_s / (evaluations * pairs), 2),
                     "start_s": args.start, "sim_time_s": run.t})
    best = best_of(rows)
    info = {"benchmark": "dam-break-3d", "threads": numba.get_num_threads(), "cold_cache": args.cold,
            "numba": numba.__version__, "python": sys.version.split()[0], "runs": rows,
            "best": [{"integrator": k[0], "neighbours": k[1], "pair_loop": k[2], "dp": dp,
                      "ns_per_particle_step": v[0], "ns_per_fluid_particle_step": v[1],
                      "ns_per_pair": v[2]}
                     for k, by_dp in best.items() for dp, v in by_dp.items()]}
    if args.json:
        print(json.dumps(info))
        return 0
    print(f"dam-break-3d, Wendland C2, h = 1.3 dp; {info['threads']} threads, "
          f"numba {info['numba']}, {'cold' if args.cold else 'warm'} JIT cache")
    print(f"{'dp':>6} {'integrator':>19} {'neighbours':>11} {'pair loop':>9} {'particles':>10} {'steps':>6} {'wall s':>8} {'1st step s':>10} "
          f"{'p-steps/s':>11} {'ns/p-step':>9} {'ns/fluid':>8} {'pairs/p':>7} {'ns/pair':>7} {'B/particle':>10}")
    for r in rows:
        print(f"{r['dp']:>6g} {r['integrator']:>19} {r['neighbours']:>11} {r['pair_loop']:>9} {r['particles']:>10,} {r['steps']:>6} {r['wall_s']:>8.2f} "
              f"{r['first_step_s']:>10.2f} {r['particle_steps_per_s']:>11,} "
              f"{r['ns_per_particle_step']:>9} {r['ns_per_fluid_particle_step']:>8} "
              f"{r['pairs_per_particle']:>7} {r['ns_per_pair']:>7} "
              f"{r['peak_bytes_per_particle']:>10}")
    if args.repeat > 1 or len(args.dp) > 1:
        print(f"best of {args.repeat} round(s), ns per particle-step (per fluid particle-step; "
              f"per pair and force evaluation):")
        for (integ, nb, loop), by_dp in best.items():
            cells = ", ".join(f"dp {dp:g} {v[0]:.0f} ({v[1]:.0f}; {v[2]:.1f})"
                              for dp, v in by_dp.items())
            ns = [v[0] for v in by_dp.values()]
            per_pair = [v[2] for v in by_dp.values()]
            print(f"  {integ} / {nb} / {loop}: {cells}; largest / smallest {max(ns) / min(ns):.2f} "
                  f"per particle-step, {max(per_pair) / min(per_pair):.2f} per pair")
    return 0


def interacting_pairs(run) -> int:
    """Pairs of particles closer than the kernel support with at least one fluid particle: what
    the pair loop evaluates (wall-wall pairs it skips before the distance), each pair once;
    counted at the run's current state, re-sorted by cell (the counting walk of the Verlet
    list's build, neighbours.walk_neighbours)."""
    import numpy as np
    from sph_engine.kinds import FLUID, WALL
    from sph_engine.neighbours import walk_neighbours
    from sph_engine.solver import sort_by_cell
    sort_by_cell(run)
    w, o = run.work, run.opts
    count = np.zeros(run.p.n, np.int64)
    walk_neighbours(run.p.pos, run.p.kind, w.cell, w.cell_start, run.grid.ncell, o.reach,
                    o.support ** 2, FLUID, WALL, False, False, count, np.zeros(1, np.int64),
                    np.zeros(0, np.int32))
    return int(count.sum()) // 2  # each pair was counted from both sides


def best_of(rows) -> dict:
    """{(integrator, neighbours, pair loop): {dp: (best ns/particle-step, its ns/fluid
    particle-step, its ns/pair)}}: the fastest round of each size (this machine's speed switches between
    two levels ~1.5x apart; the best round is the one that holds)."""
    best = {}
    for r in rows:
        # by the variant asked for ("auto" and what it resolves to are two variants)
        by_dp = best.setdefault((r["integrator"], r["neighbours"], r["pair_loop_asked"]), {})
        got = by_dp.get(r["dp"])
        if got is None or r["ns_per_particle_step"] < got[0]:
            by_dp[r["dp"]] = (r["ns_per_particle_step"], r["ns_per_fluid_particle_step"],
                              r["ns_per_pair"])
    return best


if __name__ == "__main__":
    sys.exit(main())
