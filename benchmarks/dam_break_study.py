"""Why the 2D dam break leads Martin & Moyce: the front error against resolution and against the
numerical and physical choices that could move it, each with its wall time.

Rows: the built-in dam-break-2d at 25, 33, 50 (and --fine: 66) particles across, with the
scene's artificial viscosity (alpha 0.01) and with the alpha = 0.1 the established codes use in
their dam-break examples; at 25 across, a stiffer EOS (c0 x 2), half the CFL number, Molteni
instead of Fourtakas diffusion, and the experiment's own scale (a = 2.25 in) with water's
laminar viscosity instead of artificial viscosity. Columns: max error for 1 <= T <= 3 (the
gate, 15 %), the T where it is worst, the signed error at T = 2 (established codes at ~33 across:
+12 to +14 %), and the max error after the experiment's release delay (T + 0.175).

    python benchmarks/dam_break_study.py            # ~2 min on 2 cores
    python benchmarks/dam_break_study.py --fine     # adds 66 across (~2.5 min more)
    python benchmarks/dam_break_study.py --json
"""
import argparse
import json
import math
import sys

MM_INCH = 0.0254
C0 = 10 * math.sqrt(2 * 9.81 * 2.0)  # the scene's default c0: 10 x the free-fall speed from 2a


def _scaled(scale):
    """Overrides that rescale dam-break-2d (a = 1 m) by `scale`, Froude-scaling the times, so
    T = t sqrt(2 g / a) is unchanged."""
    return {"tank.size": [5.0 * scale, 3.0 * scale],
            "fluid": [{"min": [0.0, 0.0], "max": [scale, 2.0 * scale]}],
            "time.end": 0.75 * math.sqrt(scale), "time.output_every": 0.01 * math.sqrt(scale)}


def _row(label, dp, overrides, quiet):
    from services.validation.fluid import dam_break_2d
    (r,) = dam_break_2d([dp], quiet=quiet, overrides=overrides)["runs"]
    return {"case": label, "across": r["particles_across"], "particles": r["particles"],
            "steps": r["steps"], "wall_s": r["wall_s"], "compile_s": r["compile_s"],
            "error": round(r["error"], 4), "worst_T": r["worst_T"], "lead_at_T2": r["lead_at_T2"],
            "shifted_error": r["release_corrected_error"], "max_slope": r["max_slope"]}


def study(fine=False, quiet=True):
    across = [25, 33, 50] + ([66] if fine else [])
    rows = [_row(f"alpha {alpha:g}", 1.0 / n, {"sph.alpha": alpha}, quiet)
            for alpha in (0.01, 0.1) for n in across]
    rows.append(_row("alpha 0.01, c0 x 2", 0.04, {"sph.c0": 2 * C0}, quiet))
    rows.append(_row("alpha 0.01, cfl 0.1", 0.04, {"sph.cfl": 0.1}, quiet))
    rows.append(_row("alpha 0.01, Molteni", 0.04, {"sph.density_diffusion": "molteni"}, quiet))
    a = 2.25 * MM_INCH
    rows.append(_row("a = 2.25 in, laminar nu 1e-6", 0.04 * a,
                     {**_scaled(a), "sph.viscosity": "laminar", "sph.nu": 1.0e-6}, quiet))
    return rows


def table(rows) -> str:
    head = (f"{'case':<30} {'across':>6} {'particles':>9} {'wall [s]':>8} {'error':>7} "
            f"{'worst T':>7} {'lead T=2':>8} {'shifted':>7}")
    out = [head]
    for r in rows:
        out.append(f"{r['case']:<30} {r['across']:>6d} {r['particles']:>9d} {r['wall_s']:>8.1f} "
                   f"{r['error']:>7.3f} {r['worst_T']:>7.3f} {r['lead_at_T2']:>+8.3f} "
                   f"{r['shifted_error']:>7.3f}")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fine", action="store_true", help="add 66 particles across")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    rows = study(args.fine)
    print(json.dumps(rows) if args.json else table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
