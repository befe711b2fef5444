"""Error against run time on the 2D dam break, PySPH and ours side by side (issue 17).

PySPH's own `dam_break_2d` example (its WCSPH scheme, as shipped: water column 1 m x 2 m, 4 m
tank) and our `dam-break-2d` scene (Martin & Moyce's 1 m x 2 m column) both to t = 0.75 s at
the same particle spacing, alternately (A B A B), each on the same number of threads. For each:
the solver's wall time (PySPH's "Run took" of a run with its output off, as our stepping time
leaves our outputs out; compilation apart) and the surge front's signed error against Martin &
Moyce (1952) at T = t sqrt(2 g / a) = 2, the validation's `lead T=2`, from the same reference
data and interpolation. PySPH's front is the `x_max` its post-processing writes (a second run,
output every 20 iterations); its wall particles' inner row is at x = 0 and its fluid starts one
dx from it, so `lead T=2 (face)` also gives it measured from the wall face at dx/2 (ours is
measured from our wall face; PySPH's column is 1 + dx wide as shipped). Our variants run in the
same rounds (--ours integrator/neighbours ...).

    python benchmarks/pysph_dam_break_2d.py                        # dx 0.03 and 0.02, 1 round
    python benchmarks/pysph_dam_break_2d.py --dx 0.03 0.02 --rounds 2 \
        --ours symplectic/cell-list verlet/verlet-list --json

PySPH is the environment benchmarks/pysph_peer.py builds (once, under benchmarks/.cache).
"""
import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

T_END = 0.75  # [s], both codes


def lead_at_t2(T, Z) -> float:
    """Signed front error at the reference point nearest T = 2 (services/validation/fluid.py)."""
    from services.validation.fluid import DAM_T2, dam_break_error
    _, rel, t_ref, _ = dam_break_error(np.asarray(T), np.asarray(Z))
    return float(rel[np.argmin(np.abs(t_ref - DAM_T2))])


def pysph_once(py: Path, dx: float, threads: int, timeout: float, output: bool):
    """(run seconds, (T, Z) or None, iterations or None, failure text or None)."""
    with tempfile.TemporaryDirectory(prefix="pysph-db2d-") as out:
        env = dict(os.environ, OMP_NUM_THREADS=str(threads))
        cmd = [str(py), "-m", "pysph.examples.dam_break_2d", "--dx", str(dx), "--tf", str(T_END),
               "--openmp", "-d", out] + (["--pfreq", "20"] if output else ["--disable-output"])
        log = Path(out) / "dam_break_2d.log"
        try:
            r = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=out,
                               timeout=timeout)
        except subprocess.TimeoutExpired:
            lines = log.read_text().strip().splitlines() if log.is_file() else []
            return None, None, None, (f"not done in {timeout:g} s; its log's last line: "
                                      f"{lines[-1][-160:] if lines else '(none)'}")
        text = r.stdout + r.stderr
        took = re.search(r"Run took:\s*([0-9.eE+-]+)\s*secs", text)
        its = re.findall(r"iteration (\d+)", log.read_text()) if log.is_file() else []
        res = Path(out) / "results.npz"  # written before its plot (which needs matplotlib)
        if took is None or (output and not res.is_file()):  # a crash (1.0b2 segfaults at some dx)
            tail = " | ".join(text.strip().splitlines()[-2:])[-200:]
            return None, None, None, f"exit {r.returncode}: {tail}"
        front = None
        if output:
            d = np.load(res)
            front = (d["t"], d["x_max"])  # T = t sqrt(2 g / a), Z = x_max / a with a = 1 m
        return float(took.group(1)), front, int(its[-1]) if its else None, None


def run_pysph(py: Path, dx: float, threads: int, timeout: float) -> dict:
    """PySPH's dam_break_2d: timed with its output off, its front from a run with output."""
    secs, _, _, failed = pysph_once(py, dx, threads, timeout, output=False)
    if failed is None:
        _, (T, Z), its, failed = pysph_once(py, dx, threads, timeout, output=True)
    if failed is not None:
        return {"code": "pysph", "dx": dx, "run_s": None, "steps": None, "lead_at_T2": None,
                "failed": failed}
    return {"code": "pysph", "dx": dx, "run_s": secs, "steps": its,
            "lead_at_T2": round(lead_at_t2(T, Z), 4),
            "lead_at_T2_face": round(lead_at_t2(T, Z - 0.5 * dx), 4)}


def run_ours(dx: float, variant: str) -> dict:
    from pysph_peer import variant_keys
    from services.validation.common import case_scene
    from services.validation.fluid import front_history
    scene = case_scene("dam-break-2d", dx, variant_keys(variant))
    run, compile_s, T, Z = front_history(scene, quiet=True)
    return {"code": f"ditchsim {variant}", "dx": dx, "run_s": round(run.wall_s, 3),
            "steps": run.step, "compile_s": round(compile_s, 2),
            "lead_at_T2": round(lead_at_t2(T, Z), 4)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dx", type=float, nargs="+", default=[0.03, 0.02])
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--pysph-timeout", type=float, default=300.0,
                    help="seconds before a PySPH run counts as failed (a collapsing dt)")
    from pysph_peer import add_side_by_side_arguments, check_side_by_side_arguments, pysph_python
    add_side_by_side_arguments(ap, ["symplectic/cell-list", "verlet/verlet-list"])
    args = ap.parse_args(argv)
    check_side_by_side_arguments(ap, args)
    py = pysph_python()
    rows = []
    for rnd in range(args.rounds):
        for dx in args.dx:
            rows.append(dict(run_pysph(py, dx, args.threads, args.pysph_timeout), round=rnd + 1))
            for v in args.ours:
                try:
                    rows.append(dict(run_ours(dx, v), round=rnd + 1))
                except Exception as e:  # one variant's failure is a row, the others go on
                    rows.append({"code": f"ditchsim {v}", "dx": dx, "round": rnd + 1,
                                 "failed": f"{type(e).__name__}: {e}"[:300]})
    if args.json:
        print(json.dumps({"benchmark": "dam-break-2d error vs run time", "t_end": T_END,
                          "threads": args.threads, "runs": rows}))
        return 0
    print(f"2D dam break to t = {T_END} s, {args.threads} threads, alternating; lead = signed "
          f"front error against Martin & Moyce at T = 2")
    print(f"{'round':>5} {'dx':>6} {'code':>34} {'steps':>7} {'run s':>8} {'lead T=2':>9} "
          f"{'(face)':>8}")
    for r in rows:
        if r.get("failed"):
            print(f"{r['round']:>5} {r['dx']:>6g} {r['code']:>34}  FAILED: {r['failed']}")
            continue
        face = r.get("lead_at_T2_face")
        print(f"{r['round']:>5} {r['dx']:>6g} {r['code']:>34} {r['steps'] or '':>7} "
              f"{r['run_s']:>8.2f} {r['lead_at_T2']:>+9.4f} "
              f"{'' if face is None else format(face, '+8.4f'):>8}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
