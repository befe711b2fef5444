"""What every validation case shares: its scene at a resolution, the result row, reference
tables, and the text table of a result (the timed run is assemble.inprocess.timed_run)."""
from importlib import resources

import numpy as np

from ..scene import load_scene


def reference_csv(name: str) -> dict:
    """A reference table shipped in services/validation/reference/ (copies of the project's
    reference data): column name -> float array; '#' lines are comments, the first other line
    the header, empty fields NaN."""
    text = (resources.files(__package__) / "reference" / name).read_text()
    lines = [line for line in text.splitlines() if line.strip() and not line.startswith("#")]
    # (genfromtxt alone would take the first '#' line, a comment here, for the header)
    data = np.genfromtxt(lines, delimiter=",", names=True, dtype=float, filling_values=np.nan,
                         deletechars="")
    return {col: np.atleast_1d(data[col]).astype(float) for col in data.dtype.names}


def case_scene(name: str, dp, overrides=None):
    """A case's scene at spacing dp (None: the scene's own), with the user's `--set` overrides."""
    return load_scene(name, {**(overrides or {})} | ({"sph.dp": dp} if dp else {}))


def row(scene, run, compile_s, error, passed, **extra):
    """One run of a case: resolution, size, cost (wall = stepping + first step) and outcome."""
    return {"dp": scene.sph.dp, "particles": run.p.n, "steps": run.step,
            "wall_s": round(run.wall_s + compile_s, 3), "compile_s": round(compile_s, 3),
            "error": error, "passed": bool(passed), **extra}


def format_table(result: dict) -> str:
    """The case as a text table; a case may name extra per-run columns (key, header, format
    spec 9 wide) and notes explaining them, or (no SPH run) all its columns as "fields"."""
    cols = result.get("columns", ())
    lines = [f"{result['case']}: {result['reference']}", f"gate: {result['gate']}"]
    if result.get("overrides"):
        lines.append("with " + ", ".join(f"{k} = {v!r}" for k, v in result["overrides"].items()))
    if "fields" in result:  # a case with no SPH run names all its columns
        cols = result["fields"]
        lines.append(" ".join(f"{head:>9}" for _, head, _ in cols) + "  result")
        for r in result["runs"]:
            lines.append(" ".join(f"{r[key]:{fmt}}" for key, _, fmt in cols)
                         + f"  {'pass' if r['passed'] else 'FAIL'}")
    else:
        lines.append(f"{'dp [m]':>10} {'particles':>10} {'steps':>8} {'wall [s]':>9} {'error':>9}"
                     + "".join(f" {head:>9}" for _, head, _ in cols) + "  result")
        for r in result["runs"]:
            lines.append(f"{r['dp']:>10.4g} {r['particles']:>10d} {r['steps']:>8d} "
                         f"{r['wall_s']:>9.2f} {r['error']:>9.4f}"
                         + "".join(f" {r[key]:{fmt}}" for key, _, fmt in cols)
                         + f"  {'pass' if r['passed'] else 'FAIL'}")
    lines += result.get("notes", [])
    lines.append("PASSED" if result["passed"] else "FAILED")
    return "\n".join(lines)
