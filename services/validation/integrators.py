"""`ditch validate integrators`: the paper's four time integrators (section 2.6) on the 2D dam
break (surge front against Martin & Moyce) and the 2D floating box (equilibrium draft), each with
its error and wall time, its steps, and its cost per particle-step and per simulated second
against the symplectic default. The symplectic scheme evaluates the forces twice per step, the
others once, so at the same CFL step they cost about half as much; what they give up is what
the error columns show."""
from .bodies import floating_cube
from .fluid import dam_break_2d
from .registry import case

INTEGRATORS = ("symplectic", "verlet", "leapfrog", "semi-implicit-euler")
FLOAT_DP = 0.5  # floating-cube-2d at its middle resolution (the case's ladder is 1, 0.5, 0.25)


def _stable(fn, dps, quiet, over):
    """The case's result, or a failed row saying where the integrator went unstable."""
    from sph_engine.solver import StabilityError
    try:
        return fn(dps, quiet, over)
    except StabilityError as e:
        return {"runs": [{"dp": dps[0], "particles": 0, "steps": 0, "wall_s": 0.0,
                          "compile_s": 0.0, "error": float("nan"), "passed": False,
                          "stopped": str(e)}]}


@case(name="integrators", scene="dam-break-2d",
      reference="paper section 2.6: symplectic, Verlet (Euler every N), leap-frog, "
                "semi-implicit Euler, each on the dam-break and floating-box cases",
      gate="every integrator stable to the end and inside each case's own gate",
      dps=(0.0303,), dim=2,
      summary="the four time integrators on dam-break-2d and floating-cube-2d: error, wall time, cost")
def integrators(dps, quiet=False, overrides=None, plot=None) -> dict:
    runs = []
    for name in INTEGRATORS:
        over = {**(overrides or {}), "sph.integrator": name}
        for label, result in (("dam-break-2d", _stable(dam_break_2d, dps[:1], quiet, over)),
                              ("floating-cube-2d", _stable(
                                  lambda d, q, o: floating_cube("floating-cube-2d", d, q, o),
                                  (FLOAT_DP,), quiet, over))):
            r = result["runs"][0]
            r.update(case=label, integrator=name,
                     lead_at_T2=r.get("lead_at_T2", float("nan")),
                     ns_per_particle_step=round(1e9 * (r["wall_s"] - r["compile_s"])
                                                / max(r["steps"] * r["particles"], 1), 1))
            runs.append(r)
    base = {r["case"]: r for r in runs if r["integrator"] == "symplectic"}
    for r in runs:
        b = base[r["case"]]
        if not (b["steps"] and r["steps"]):  # one of them stopped: no cost to compare
            r["cost_per_step"] = r["cost_per_second"] = float("nan")
            continue
        r["cost_per_step"] = round(r["ns_per_particle_step"] / b["ns_per_particle_step"], 3)
        # per simulated second: steps x cost per step (the wall time without the compile)
        r["cost_per_second"] = round((r["wall_s"] - r["compile_s"])
                                     / (b["wall_s"] - b["compile_s"]), 3)
    return {"runs": runs, "passed": all(r["passed"] for r in runs),
            "columns": (("case", "case", ">16s"), ("integrator", "scheme", ">19s"),
                        ("lead_at_T2", "lead T=2", "9.4f"),
                        ("ns_per_particle_step", "ns/p-step", "9.1f"),
                        ("cost_per_step", "x step", "9.3f"),
                        ("cost_per_second", "x wall", "9.3f")),
            "notes": ["error: dam-break-2d as its case (max |Z - Z_exp| / Z_exp, 1 <= T <= 3); "
                      "floating-cube-2d |CG above surface - (size/2 - draft)| [m], at dp "
                      f"{FLOAT_DP}",
                      "x step: ns per particle-step against the symplectic run of the same case "
                      "(two force evaluations per step against one); x wall: its stepping wall "
                      "time against the symplectic run's (steps x cost per step). Measured "
                      "one after the other: the cores may drift between runs"]
            + [f"{r['integrator']} on {r['case']} stopped: {r['stopped']}" for r in runs
               if "stopped" in r]}
