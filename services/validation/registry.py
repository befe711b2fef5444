"""The validation cases, one record each: `ditch validate CASE`, `--all`, `--plot` and the help
all read this registry. A new case is one decorated function in a case module (fluid.py,
bodies.py, or a module named in CASE_MODULES) and its test; nothing else names it.

A case's function takes (dps, quiet=False, overrides=None, plot=None) and returns
{"runs": [row, ...], "passed": bool, ...} (rows from common.row); `run_case` adds the record's
name, reference and gate."""
import importlib
from dataclasses import dataclass
from typing import Callable, Optional

CASE_MODULES = ("fluid", "bodies", "entry", "probes", "waves", "rotor", "flight", "filters",
                "integrators")


@dataclass(frozen=True)
class Case:
    name: str
    run: Callable
    reference: str                 # what the case is compared with
    gate: str                      # what passing means
    scene: Optional[str] = None    # the built-in scene it runs (None: no run, e.g. counting)
    dps: tuple = (None,)           # default resolutions of `ditch validate CASE` (None: the scene's)
    ladder: tuple = ()             # --all: resolutions coarse to fine; () = run once at `dps`
    dim: int = 2                   # for the cost model of --budget: cost ~ dp^-(dim + 1)
    takes_set: bool = True         # accepts --set TABLE.KEY=VALUE (it runs a scene)
    plots: bool = False            # draws a figure with --plot PNG
    summary: str = ""              # one line for the help


_CASES = {}


def case(**fields):
    """Register the decorated function as a validation case: @case(name=..., reference=...)."""
    def wrap(fn):
        c = Case(run=fn, **fields)
        if c.name in _CASES:
            raise ValueError(f"validation case {c.name!r} registered twice")
        _CASES[c.name] = c
        return fn
    return wrap


def cases() -> dict:
    """name -> Case, every case module loaded."""
    for m in CASE_MODULES:
        importlib.import_module(f"{__package__}.{m}")
    return dict(_CASES)


def run_case(name: str, dps=None, quiet=False, overrides=None, plot=None) -> dict:
    c = cases()[name]
    res = c.run(list(dps or c.dps), quiet=quiet, overrides=overrides, plot=plot)
    out = {"case": c.name, "reference": c.reference, "gate": c.gate}
    out.update(res)
    if overrides:
        out["overrides"] = overrides
    return out
