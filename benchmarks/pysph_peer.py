"""The 3D dam break against PySPH, side by side in one run (issue 17, item 4).

Installs PySPH once, into a virtual environment of its own under benchmarks/.cache/ (pysph from
the package registry, built from source with Cython < 3.1, which its 1.0b2 needs; about ten
minutes on 2 cores), then runs PySPH's own `dam_break_3d` example and our `dam-break-3d` scene at
the same dx for the same number of steps, alternately (A B A B ...), each on the same number of
threads, after one warm-up run of each (PySPH generates and compiles its kernels, numba loads or
fills its cache). Prints the particle-steps per second of each round and the ratio of the
median of the per-round ratios, for all particles and for the fluid ones (the two codes' walls
differ: PySPH's dam_break_3d has 62,348 non-fluid particles at dx 0.02, ours 60,820). PySPH's
EPEC integrator and our symplectic default do two force evaluations per step; --ours runs other
variants of ours in the same rounds (integrator/neighbours), e.g. the Verlet integrator (one
evaluation per step, as DualSPHysics) with the Verlet list.

    python benchmarks/pysph_peer.py                       # dx 0.02, 30 steps, 2 rounds
    python benchmarks/pysph_peer.py --dx 0.04 --steps 50 --rounds 3 --json
    python benchmarks/pysph_peer.py --ours symplectic/cell-list verlet/verlet-list
    python benchmarks/pysph_peer.py --ours symplectic/cell-list/gather symplectic/cell-list
    python benchmarks/pysph_peer.py --dx 0.03 --start 0.3   # mid-run, the splashing flow

A ratio against a stored figure means nothing on a machine whose speed drifts by 1.7x between
hours; this measures both in the same window.
"""
import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
CACHE = HERE / ".cache"
VENV = CACHE / "pysph-venv"
# PySPH 1.0b2's Cython sources need Cython 3.0 (3.1 dropped what they use); its setup.py
# imports these, so they are installed first and the build runs without isolation
BUILD_DEPS = ["cython>=3.0,<3.1", "numpy", "mako", "setuptools", "wheel", "cyarray", "compyle",
              "pytools", "beaker"]


def pysph_python() -> Path:
    """The interpreter of the PySPH environment, created and built on first use."""
    py = VENV / "bin" / "python"
    ok = py.is_file() and subprocess.run([str(py), "-c", "import pysph.examples.dam_break_3d"],
                                         capture_output=True).returncode == 0
    if ok:
        return py
    print(f"installing PySPH into {VENV} (once; it builds from source) ...", file=sys.stderr)
    CACHE.mkdir(parents=True, exist_ok=True)
    subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
    pip = [str(py), "-m", "pip", "install", "-q"]
    subprocess.run(pip + BUILD_DEPS, check=True)
    subprocess.run(pip + ["--no-build-isolation", "pysph"], check=True)
    return py


def pysph_state(py: Path, dx: float, start: float, threads: int) -> tuple:
    """(file, iteration) of PySPH's dam_break_3d at flow time `start`: its output there, run
    once and kept in benchmarks/.cache/midrun (a restart file for the mid-run timing)."""
    folder = CACHE / "midrun" / f"pysph-dam_break_3d-dx{dx:g}-t{start:g}"
    done = sorted(folder.glob("dam_break_3d_*.npz")) if (folder / "done").is_file() else []
    if not done:
        print(f"making PySPH's state at t = {start:g} s in {folder} (once) ...", file=sys.stderr)
        folder.mkdir(parents=True, exist_ok=True)
        env = dict(os.environ, OMP_NUM_THREADS=str(threads))
        r = subprocess.run([str(py), "-m", "pysph.examples.dam_break_3d", "--dx", str(dx),
                            "--tf", str(start), "--pfreq", "1000000000", "--openmp",
                            "-d", str(folder)], capture_output=True, text=True, env=env,
                           cwd=folder)
        if r.returncode != 0:
            raise RuntimeError(f"PySPH failed ({r.returncode}): {(r.stdout + r.stderr)[-2000:]}")
        (folder / "done").write_text("")
        done = sorted(folder.glob("dam_break_3d_*.npz"))
    last = done[-1]  # its output at the end, dam_break_3d_<iteration>.npz
    return last, int(re.search(r"_(\d+)\.npz$", last.name).group(1))


def run_pysph(py: Path, dx: float, steps: int, threads: int, start: float = 0.0) -> dict:
    """PySPH's dam_break_3d for `steps` steps, OpenMP on `threads` threads, no output; from
    its state at flow time `start` (pysph_state, its --restart-file) when start > 0."""
    restart, count = pysph_state(py, dx, start, threads) if start > 0.0 else (None, 0)
    with tempfile.TemporaryDirectory(prefix="pysph-db3d-") as out:
        env = dict(os.environ, OMP_NUM_THREADS=str(threads))
        more = ["--restart-file", str(restart)] if restart else []
        t0 = time.perf_counter()
        r = subprocess.run([str(py), "-m", "pysph.examples.dam_break_3d", "--dx", str(dx),
                            "--max-steps", str(count + steps), "--tf", "100", "--disable-output",
                            "--openmp", "-d", out] + more, capture_output=True, text=True,
                           env=env, cwd=out)
        wall = time.perf_counter() - t0
        text = r.stdout + r.stderr
        if r.returncode != 0:
            raise RuntimeError(f"PySPH failed ({r.returncode}): {text[-2000:]}")
        took = re.search(r"Run took:\s*([0-9.eE+-]+)\s*secs", text)
        logs = list(Path(out).glob("*.log"))
        log = logs[0].read_text() if logs else ""
        # "No of particles:\n  fluid: ...\n  Total: N" (its log and its stdout)
        n = re.search(r"No of particles:(?:.|\n)*?Total:\s*(\d+)", text + log)
        nf = re.search(r"No of particles:(?:.|\n)*?fluid:\s*(\d+)", text + log)
    if took is None or n is None or nf is None:
        raise RuntimeError(f"could not read PySPH's run time / particle count from: {text[-1500:]}")
    secs, particles, fluid = float(took.group(1)), int(n.group(1)), int(nf.group(1))
    return {"particles": particles, "fluid_particles": fluid, "steps": steps, "run_s": secs,
            "process_s": round(wall, 2), "particle_steps_per_s": round(particles * steps / secs),
            "fluid_particle_steps_per_s": round(fluid * steps / secs)}


def run_ours(dx: float, steps: int, variant: str = "symplectic/cell-list",
             start: float = 0.0) -> dict:
    """Our dam-break-3d (benchmarks/dam_break_3d.py) for `steps` steps after its warm-up step
    (from flow time `start`); variant = "integrator/neighbours[/pair loop]" (variant_keys)."""
    keys = variant_keys(variant)
    r = subprocess.run([sys.executable, str(HERE / "dam_break_3d.py"), "--dp", str(dx),
                        "--start", str(start),
                        "--steps", str(steps), "--integrator", keys["sph.integrator"],
                        "--neighbours", keys["sph.neighbours"], "--pair-loop",
                        keys["sph.pair_loop"], "--json"], capture_output=True, text=True,
                       cwd=HERE.parent)
    if r.returncode != 0:
        raise RuntimeError(f"dam_break_3d.py failed: {r.stderr[-2000:]}")
    row = json.loads(r.stdout)["runs"][0]
    ps = row["particle_steps_per_s"]
    return {"variant": variant, "particles": row["particles"],
            "fluid_particles": row["fluid_particles"], "steps": row["steps"],
            "run_s": row["wall_s"], "particle_steps_per_s": ps,
            "fluid_particle_steps_per_s": round(ps * row["fluid_particles"] / row["particles"]),
            "peak_bytes_per_particle": row["peak_bytes_per_particle"]}


def variant_keys(variant: str) -> dict:
    """Scene keys of one of our variants, "integrator/neighbours[/pair loop]" (pair loop
    "auto" when not given), e.g. symplectic/cell-list/gather."""
    parts = variant.split("/")
    return {"sph.integrator": parts[0], "sph.neighbours": parts[1],
            "sph.pair_loop": parts[2] if len(parts) > 2 else "auto"}


def add_side_by_side_arguments(ap, default_ours) -> None:
    """The options every PySPH-against-ours driver takes: --threads, --ours, --json."""
    ap.add_argument("--threads", type=int, default=int(os.environ.get("NUMBA_NUM_THREADS", 2)))
    ap.add_argument("--ours", nargs="+", default=list(default_ours),
                    help="our variants, integrator/neighbours[/pair loop], each run in "
                         "every round")
    ap.add_argument("--json", action="store_true")


def check_side_by_side_arguments(ap, args) -> None:
    """--ours well formed; our processes on --threads threads."""
    for v in args.ours:
        if v.count("/") not in (1, 2):
            ap.error(f"--ours {v!r}: expected integrator/neighbours[/pair loop], e.g. "
                     f"verlet/verlet-list or symplectic/cell-list/gather")
    os.environ["NUMBA_NUM_THREADS"] = str(args.threads)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dx", type=float, default=0.02)
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--rounds", type=int, default=2, help="A B pairs (after one warm-up each)")
    ap.add_argument("--start", type=float, default=0.0,
                    help="mid-run: both from their own state at this flow time [s] (each made "
                         "once, untimed, and cached), e.g. 0.3 for the splashing flow")
    add_side_by_side_arguments(ap, ["symplectic/cell-list"])
    args = ap.parse_args(argv)
    check_side_by_side_arguments(ap, args)
    py = pysph_python()
    run_pysph(py, args.dx, 2, args.threads, args.start)   # warm-up: PySPH compiles its kernels
    for v in args.ours:
        run_ours(args.dx, 2, v, args.start)               # warm-up: numba's cache
    rows = []
    for i in range(args.rounds):
        for v in args.ours:  # A B1 A B2 ...: each of ours right after a PySPH run of its own
            a = run_pysph(py, args.dx, args.steps, args.threads, args.start)
            b = run_ours(args.dx, args.steps, v, args.start)
            rows.append({"round": i + 1, "pysph": a, "ditchsim": b,
                         "ratio": round(b["particle_steps_per_s"] / a["particle_steps_per_s"], 2),
                         "fluid_ratio": round(b["fluid_particle_steps_per_s"]
                                              / a["fluid_particle_steps_per_s"], 2)})
    med = {}
    for v in args.ours:
        mine = [r for r in rows if r["ditchsim"]["variant"] == v]
        med[v] = {k: round(statistics.median(r[k] for r in mine), 2)
                  for k in ("ratio", "fluid_ratio")}
    res = {"dx": args.dx, "steps": args.steps, "start_s": args.start, "threads": args.threads,
           "rounds": rows,
           "median_ratios": med}
    if args.json:
        print(json.dumps(res))
        return 0
    print(f"3D dam break, dx = {args.dx:g}, {args.steps} steps from t = {args.start:g} s, "
          f"{args.threads} threads, "
          f"alternating PySPH / ditchsim (each of ours right after a PySPH run)")
    print(f"{'round':>5} {'ours':>24} {'PySPH N (fluid)':>17} {'p-steps/s':>10} "
          f"{'ours N (fluid)':>17} {'p-steps/s':>10} {'ratio':>6} {'fluid ratio':>11} {'B/part':>7}")
    for r in rows:
        a, b = r["pysph"], r["ditchsim"]
        print(f"{r['round']:>5} {b['variant']:>24} {a['particles']:>8,} ({a['fluid_particles']:,})"
              f" {a['particle_steps_per_s']:>10,} {b['particles']:>8,} ({b['fluid_particles']:,})"
              f" {b['particle_steps_per_s']:>10,} {r['ratio']:>6} {r['fluid_ratio']:>11}"
              f" {b['peak_bytes_per_particle']:>7}")
    for v, m in med.items():
        print(f"median {v}: ditchsim / PySPH = {m['ratio']} (all particles), "
              f"{m['fluid_ratio']} (fluid particles)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
