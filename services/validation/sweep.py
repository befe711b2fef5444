"""`ditch validate --all`: every validation case at three (or more) resolutions, error against
wall time, the observed convergence order, and the gates; a JSON record with versions and git
commit; a log-log PNG of error against wall seconds.

--budget S picks, per case, the finest resolutions whose predicted cost fits a share of S: the
coarsest run is measured, finer ones are predicted by cost ~ dp^-(dim + 1) (particles x steps).
"""
import json
import math
import time

import numpy as np

from ..assemble.provenance import git_commit, versions
from .registry import cases as registered, run_case


def observed_order(runs) -> float:
    """Slope of log(error) against log(dp) (NaN with fewer than two positive errors)."""
    pts = [(r["dp"], r["error"]) for r in runs if r.get("error", 0) and r["error"] > 0]
    if len(pts) < 2:
        return float("nan")
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def run_all(budget_s=None, quiet=True, cases=None, stream=None) -> dict:
    reg = registered()
    cases = cases or list(reg)
    share = budget_s / len(cases) if budget_s else None
    out = []
    t_all = time.perf_counter()
    for name in cases:
        c = reg[name]
        if not c.ladder:  # no resolution study (a count, a boundary comparison): run once
            res = run_case(name, quiet=quiet)
        else:
            ladder, dim = c.ladder, c.dim
            res = run_case(name, [ladder[0]], quiet=quiet)
            spent = res["runs"][0]["wall_s"]
            for dp in ladder[1:]:
                predicted = res["runs"][0]["wall_s"] * (ladder[0] / dp) ** (dim + 1)
                if share is not None and spent + predicted > share:
                    res.setdefault("skipped", []).append({"dp": dp, "predicted_s": round(predicted, 1)})
                    continue
                more = run_case(name, [dp], quiet=quiet)
                res["runs"] += more["runs"]
                res["passed"] = res["passed"] and more["passed"]
                spent += more["runs"][0]["wall_s"]
            res["observed_order"] = observed_order(res["runs"])
        out.append(res)
        if stream is not None:
            print(f"{name}: {'pass' if res['passed'] else 'FAIL'}", file=stream, flush=True)
    return {"cases": out, "passed": all(c["passed"] for c in out),
            "total_wall_s": round(time.perf_counter() - t_all, 1), "budget_s": budget_s,
            "git_commit": git_commit(), "versions": versions()}


def table(result) -> str:
    lines = [f"{'case':<18} {'dp':>8} {'particles':>10} {'steps':>7} {'wall s':>8} {'error':>10}  gate"]
    for c in result["cases"]:
        for r in c["runs"]:
            label = f" ({r['boundary']})" if "boundary" in r else ""
            lines.append(f"{c['case']:<18} {r['dp']:>8.4g} {r['particles']:>10} {r['steps']:>7} "
                         f"{r['wall_s']:>8.2f} {r['error']:>10.4g}  {'pass' if r['passed'] else 'FAIL'}"
                         + label)
        order = c.get("observed_order")
        tail = f"order {order:.2f}" if order is not None and not math.isnan(order) else "order -"
        lines.append(f"{'':<18} {tail}; case {'PASSED' if c['passed'] else 'FAILED'}: {c['gate']}")
        for s in c.get("skipped", []):
            lines.append(f"{'':<18} skipped dp {s['dp']} (predicted {s['predicted_s']} s > budget)")
    lines.append(f"total {result['total_wall_s']} s; {'ALL PASSED' if result['passed'] else 'SOME FAILED'}")
    return "\n".join(lines)


def plot(result, path) -> None:
    reg = registered()
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7.5, 5))
    for c in result["cases"]:
        runs = [r for r in c["runs"] if r["wall_s"] > 0 and r["error"] > 0 and reg[c["case"]].ladder]
        if not runs:
            continue
        ax.loglog([r["wall_s"] for r in runs], [r["error"] for r in runs], "o-",
                  label=f"{c['case']} (order {c.get('observed_order', float('nan')):.2f})")
        for r in runs:
            ax.annotate(f"dp={r['dp']:g}", (r["wall_s"], r["error"]), fontsize=7,
                        textcoords="offset points", xytext=(3, 3))
    ax.set_xlabel("wall time per run [s] (2 cores)")
    ax.set_ylabel("error against the reference [case units]")
    ax.set_title("ditch validate --all: error against run time")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_record(result, path) -> None:
    with open(path, "w") as f:
        json.dump(result, f, indent=1, default=float)
