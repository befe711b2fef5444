"""Probe and gauge validation: what the scene's measuring instruments read where the answer is
known. In the still tank, pressure probes against rho0 g (H - z) and wave gauges against the
still level; on the dam break, a row of gauges along the bed against the surge front the
dam-break case measures from the particles."""

import numpy as np

from ..assemble.probes import probed_run
from .common import case_scene, row
from .registry import case

PROBE_GATE = 0.02        # |p - rho0 g (H - z)| <= 2 % of rho0 g H, away from the surface
GAUGE_GATE = 0.25        # |level - H| <= dp / 4
PROBE_DEPTHS = (0.1, 0.3, 0.5, 0.7, 0.9)  # of H, below the surface
GAUGE_XS = (0.2, 0.5, 0.8)               # of the tank width


def _probe_run(scene_name, dp, overrides, probes, quiet, record_front=False):
    scene = case_scene(scene_name, dp, {**(overrides or {}), **probes})
    fronts = []

    def front(run):  # the particles' front at each sample, beside the gauges'
        from sph_engine.kinds import FLUID
        fronts.append(float(run.p.pos[0, run.p.kind == FLUID].max()))
    run, compile_s, log = probed_run(scene, quiet, front if record_front else None)
    return scene, run, compile_s, log, np.asarray(fronts)


@case(name="probes-hydrostatic", scene="hydrostatic-2d",
      reference="p = rho0 g (H - z) at the probes; the still level H at the gauges; the dam "
                "break's particle front at a row of bed gauges",
      gate=f"probes within {PROBE_GATE:.0%} of rho0 g H (depths {PROBE_DEPTHS[0]:g}-"
           f"{PROBE_DEPTHS[-1]:g} H), gauges within dp/{1 / GAUGE_GATE:g} of H, averaged over the "
           "last quarter of the run; on the dam break (at 2 dp) the bed gauges' front within a gauge "
           "spacing + 2h of the particles'",
      dps=(0.04, 0.02, 0.01), ladder=(0.04, 0.02, 0.01), dim=2,
      summary="pressure probes and wave gauges in still water, bed gauges on the dam break")
def probes_hydrostatic(dps, quiet=False, overrides=None, plot=None) -> dict:
    runs = []
    for dp in dps:
        base = case_scene("hydrostatic-2d", dp, overrides)
        width, depth = base.tank_size[0], base.fluid[0].max[-1]
        probes = {"probes.pressure": [{"name": f"z{f:g}H", "position": [0.5 * width, (1 - f) * depth]}
                                      for f in PROBE_DEPTHS],
                  "probes.gauge": [{"name": f"x{f:g}", "position": [f * width]} for f in GAUGE_XS],
                  "probes.every": 10}
        scene, run, compile_s, log, _ = _probe_run("hydrostatic-2d", dp, overrides, probes, quiet)
        g = float(np.linalg.norm(scene.sph.gravity))
        rho0 = scene.sph.rho0
        t = log.array("t")
        late = t >= 0.75 * t[-1]
        z = np.array([(1 - f) * depth for f in PROBE_DEPTHS])
        p = log.array("pressure")[late].mean(axis=0)
        p_err = np.abs(p - rho0 * g * (depth - z)) / (rho0 * g * depth)
        lv = log.array("level")[late].mean(axis=0)
        lv_err = np.abs(lv - depth) / scene.sph.dp
        # the dam break, at twice the spacing (its own case's resolutions: 25-50 across at
        # 0.04-0.02) with a gauge every 2 dp along the bed
        dam = case_scene("dam-break-2d", 2 * scene.sph.dp, overrides)
        spacing = 2 * dam.sph.dp
        reach = 2.0 * dam.sph.h  # gauges keep the kernel support from the walls
        xs = np.arange(reach, dam.tank_size[0] - reach, spacing)
        dprobes = {"probes.gauge": [{"name": f"bed{k:03d}", "position": [float(x)]}
                                    for k, x in enumerate(xs)], "probes.every": 20}
        _, drun, dcompile, dlog, fronts = _probe_run("dam-break-2d", dam.sph.dp, overrides, dprobes, quiet,
                                                     record_front=True)
        levels = dlog.array("level")  # one per sample, as the fronts
        wet = np.isfinite(levels)
        gauge_front = np.array([xs[np.flatnonzero(w).max()] if w.any() else 0.0 for w in wet])
        n = min(len(gauge_front), len(fronts))
        front_gap = np.abs(gauge_front[:n] - fronts[:n])
        front_tol = spacing + 2 * dam.sph.h
        passed = (p_err.max() <= PROBE_GATE and lv_err.max() <= GAUGE_GATE
                  and front_gap.max() <= front_tol)
        runs.append(row(scene, run, compile_s + dcompile, float(p_err.max()), passed,
                        probe_error=[round(float(e), 5) for e in p_err],
                        gauge_error_dp=[round(float(e), 4) for e in lv_err],
                        max_gauge_error_dp=round(float(lv_err.max()), 4),
                        front_gap_max_m=round(float(front_gap.max()), 4),
                        front_gap_over_tolerance=round(float(front_gap.max() / front_tol), 3),
                        dam_break_wall_s=round(drun.wall_s + dcompile, 2)))
        runs[-1]["wall_s"] = round(runs[-1]["wall_s"] + drun.wall_s, 3)
    return {"columns": (("max_gauge_error_dp", "gauge/dp", ">9.4f"),
                        ("front_gap_over_tolerance", "front/tol", ">9.3f")),
            "notes": ["error: the worst probe's |p - rho0 g (H - z)| / (rho0 g H)",
                      "gauge/dp: the worst still-water gauge's |level - H| / dp (gate 0.25)",
                      "front/tol: the worst gap between the bed gauges' front (the furthest wet "
                      "gauge) and the particles' front, over its tolerance (gauge spacing 2 dp "
                      "+ 2h; <= 1 passes)",
                      "wall: both runs (still tank and dam break)"],
            "runs": runs, "passed": all(r["passed"] for r in runs)}
