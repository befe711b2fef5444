"""What every validation case shares: its scene at a resolution, a timed run with progress, the
result row, reference tables, and the text table of a result."""
import time
from importlib import resources

import numpy as np

from sph_engine.solver import advance

from ..assemble.progress import Progress
from ..assemble.run import build_run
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


def timed_run(scene, on_output=None, output_dt=None, quiet=False):
    """Build and run a scene to its end; returns (run, compile_s). The first step (compiling,
    or loading the numba cache) is timed apart from the stepping."""
    run = build_run(scene)
    t0 = time.perf_counter()
    advance(run, scene.time.end, max_steps=1, on_output=on_output, output_dt=output_dt)
    compile_s = time.perf_counter() - t0
    run.wall_s, run.wall_steps = 0.0, 0
    bar = None if quiet else Progress(scene.time.end, label=f"{scene.name} dp={scene.sph.dp:g} ")
    advance(run, scene.time.end, on_output=on_output, output_dt=output_dt, progress=bar)
    if bar is not None:
        bar(run)
        bar.done()
    return run, compile_s


def row(scene, run, compile_s, error, passed, **extra):
    """One run of a case: resolution, size, cost (wall = stepping + first step) and outcome."""
    return {"dp": scene.sph.dp, "particles": run.p.n, "steps": run.step,
            "wall_s": round(run.wall_s + compile_s, 3), "compile_s": round(compile_s, 3),
            "error": error, "passed": bool(passed), **extra}


def format_table(result: dict) -> str:
    """The case as a text table; a case may name extra per-run columns (key, header, format
    spec 9 wide) and notes explaining them."""
    cols = result.get("columns", ())
    lines = [f"{result['case']}: {result['reference']}", f"gate: {result['gate']}"]
    if result.get("overrides"):
        lines.append("with " + ", ".join(f"{k} = {v!r}" for k, v in result["overrides"].items()))
    lines += [
             f"{'dp [m]':>10} {'particles':>10} {'steps':>8} {'wall [s]':>9} {'error':>9}"
             + "".join(f" {head:>9}" for _, head, _ in cols) + "  result"]
    for r in result["runs"]:
        lines.append(f"{r['dp']:>10.4g} {r['particles']:>10d} {r['steps']:>8d} {r['wall_s']:>9.2f} "
                     f"{r['error']:>9.4f}" + "".join(f" {r[key]:{fmt}}" for key, _, fmt in cols)
                     + f"  {'pass' if r['passed'] else 'FAIL'}")
    lines += result.get("notes", [])
    lines.append("PASSED" if result["passed"] else "FAILED")
    return "\n".join(lines)
