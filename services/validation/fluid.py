"""Fluid validation cases: the hydrostatic tank and the 2D dam break (Martin & Moyce 1952).
References: the project's reference data (hydrostatics; the dam-break experiment and what
established SPH codes give on it), copied into services/validation/reference/."""
import math

import numpy as np

from sph_engine.eos import pressure_field
from sph_engine.kinds import FLUID

from ..assemble.inprocess import timed_run
from ..assemble.run import build_run
from ..scene import SceneError
from .common import case_scene, reference_csv, row
from .registry import case


# --- hydrostatic tank: p = rho0 g (H - z) from a Tait-consistent start --------------------------
HYDROSTATIC_GATE = 0.02
# Particle masses never change, so "mass conserved" must be read from the densities: in a closed
# tank of still water the volume they imply, sum m / rho, is fixed, and it drifts only if density
# diffusion or the walls add or remove density. 1e-4 is the density change of a pressure error
# of the gate (2 % of rho0 g H) at c0 = 10 sqrt(2 g H): 0.02 g H / c0^2.
HYDROSTATIC_VOLUME_GATE = 1e-4


def fluid_volume(run) -> float:
    """The water's volume implied by its densities, sum over fluid particles of m / rho."""
    f = run.p.kind == FLUID
    return float((run.p.mass[f] / run.p.rho[f]).sum())


def hydrostatic_error(run, depth: float, width: float) -> float:
    """RMS |p - rho0 g (H - z)| / (rho0 g H) over fluid particles 3h from walls and surface."""
    p, o = run.p, run.opts
    g = float(np.linalg.norm(o.gravity))
    z = p.pos[-1]
    keep = (p.kind == FLUID) & (z > 3 * o.h) & (z < depth - 3 * o.h)
    for d in range(p.dim - 1):
        keep &= (p.pos[d] > 3 * o.h) & (p.pos[d] < width - 3 * o.h)
    if not keep.any():
        raise SceneError(f"hydrostatic: dp = {o.dp:g} m is too coarse for this tank: no fluid "
                         f"particle lies 3h = {3 * o.h:g} m from its walls and surface; use a "
                         f"smaller dp")
    pressure = pressure_field(p.rho[keep], o.rho0, run.b, o.gamma)  # Tait, paper eq. 36
    ref = o.rho0 * g * (depth - z[keep])
    return float(np.sqrt(np.mean((pressure - ref) ** 2)) / (o.rho0 * g * depth))


@case(name="hydrostatic", scene="hydrostatic-2d", reference="p = rho0 g (H - z)",
      gate=f"RMS pressure error <= {HYDROSTATIC_GATE:.0%} of rho0 g H; water volume from the "
           f"densities (sum m / rho) within {HYDROSTATIC_VOLUME_GATE:g} of its start",
      dps=(0.04, 0.02), ladder=(0.04, 0.02, 0.01), dim=2,
      summary="still water: pressure against rho0 g (H - z), mass conservation")
def hydrostatic(dps, quiet=False, overrides=None, plot=None) -> dict:
    runs = []
    for dp in dps:
        scene = case_scene("hydrostatic-2d", dp, overrides)
        depth = scene.fluid[0].max[-1]
        v0 = fluid_volume(build_run(scene))
        run, compile_s = timed_run(scene, quiet=quiet)
        err = hydrostatic_error(run, depth, scene.tank_size[0])
        fluid = run.p.kind == FLUID
        drift = abs(fluid_volume(run) / v0 - 1.0)
        runs.append(row(scene, run, compile_s, err,
                        err <= HYDROSTATIC_GATE and drift <= HYDROSTATIC_VOLUME_GATE,
                        volume_drift=drift, fluid_particles=int(fluid.sum()),
                         max_speed=float(np.abs(run.p.vel[:, fluid]).max())))
    return {"runs": runs, "passed": all(r["passed"] for r in runs)}


# --- dam break, Martin & Moyce 1952 --------------------------------------------------------------
# Every weakly-compressible SPH code leads this experiment: its gate takes time to open and its bed
# has friction, and the lead at T ~ 1.2 grows with resolution towards ~20 % (the converged
# instantaneous-release answer). The reference's gate is therefore (a) the lead at T = 2 within
# 15 % (established codes at ~33 across: +12 to +14 %), (b) with the experiment's release delay
# T + 0.175 (as VOF comparisons add it, e.g. Lethe's Martin & Moyce example) the max error over
# 1 <= T <= 3 within 10 %, (c) dZ/dT < 2 (shallow-water limit). The raw error is the case's
# `error` (and its worst T), reported always.
DAM_T2_GATE = 0.15
DAM_SHIFTED_GATE = 0.10
DAM_T_RANGE = (1.0, 3.0)
DAM_MAX_SLOPE = 2.0
DAM_RELEASE_SHIFT = 0.175
DAM_T2 = 1.997  # the reference point nearest T = 2
DAM_COLUMNS = (("particles_across", "across", ">9d"), ("worst_T", "worst T", ">9.3f"),
               ("lead_at_T2", "lead T=2", ">+9.4f"), ("release_corrected_error", "shifted", ">9.4f"))


def front_history(scene, quiet=False):
    """Run the dam break; returns (run, compile_s, T, Z) with Z = max fluid x / a."""
    a = scene.fluid[0].max[0] - scene.fluid[0].min[0]
    g = float(np.linalg.norm(scene.sph.gravity))
    times, fronts = [], []

    def record(run):
        if times and run.t <= times[-1]:
            return
        times.append(run.t)
        fronts.append(float(run.p.pos[0, run.p.kind == FLUID].max()))

    run, compile_s = timed_run(scene, on_output=record, output_dt=scene.time.output_every,
                                quiet=quiet)
    T = np.asarray(times) * math.sqrt(2 * g / a)
    Z = np.asarray(fronts) / a
    return run, compile_s, T, Z


def dam_break_error(T, Z, shift=0.0):
    """(max relative front error over the reference points with 1 <= T <= 3, signed error at
    each of them, their T, max dZ/dT over windows of dT >= 0.2). `shift` is added to the
    simulated T (a release delay of the experiment) before comparing."""
    ref = reference_csv("martin_moyce_1952.csv")
    sel = (ref["T"] >= DAM_T_RANGE[0]) & (ref["T"] <= DAM_T_RANGE[1])
    t_ref, z_ref = ref["T"][sel], ref["Z"][sel]
    z_sim = np.interp(t_ref, np.asarray(T) + shift, Z)
    rel = (z_sim - z_ref) / z_ref
    # slope over windows of at least 0.2 in T, so one noisy sample is not a "speed"
    k = max(1, int(np.ceil(0.2 / max(np.median(np.diff(T)), 1e-9))))
    slope = float(np.max((Z[k:] - Z[:-k]) / (T[k:] - T[:-k]))) if Z.size > k else 0.0
    return float(np.max(np.abs(rel))), rel, t_ref, slope


@case(name="dam-break-2d", scene="dam-break-2d", reference="Martin & Moyce 1952, n^2 = 2",
      gate=f"lead at T = 2 within {DAM_T2_GATE:.0%}; with the release delay T + {DAM_RELEASE_SHIFT} "
           f"max error within {DAM_SHIFTED_GATE:.0%} for {DAM_T_RANGE[0]:g} <= T <= "
           f"{DAM_T_RANGE[1]:g}; dZ/dT < {DAM_MAX_SLOPE:g}",
      dps=(0.04, 0.0303, 0.02), ladder=(0.04, 0.0303, 0.02), dim=2,
      summary="2D water column collapse: surge front against the experiment")
def dam_break_2d(dps, quiet=False, overrides=None, plot=None) -> dict:
    runs = []
    for dp in dps:
        scene = case_scene("dam-break-2d", dp, overrides)
        run, compile_s, T, Z = front_history(scene, quiet=quiet)
        err, rel, t_ref, slope = dam_break_error(T, Z)
        shifted, _, _, _ = dam_break_error(T, Z, DAM_RELEASE_SHIFT)
        a = scene.fluid[0].max[0] - scene.fluid[0].min[0]
        worst = int(np.argmax(np.abs(rel)))
        lead_t2 = float(rel[np.argmin(np.abs(t_ref - DAM_T2))])
        runs.append(row(scene, run, compile_s, err,
                        abs(lead_t2) <= DAM_T2_GATE and shifted <= DAM_SHIFTED_GATE
                        and slope < DAM_MAX_SLOPE,
                         particles_across=round(a / dp), max_slope=round(slope, 3),
                         worst_T=float(t_ref[worst]),
                         lead_at_T2=round(lead_t2, 4),
                         release_corrected_error=round(shifted, 4),
                         signed_error={f"T={t:.3f}": round(float(r), 4) for t, r in zip(t_ref, rel)}))
    return {"columns": DAM_COLUMNS,
            "notes": ["error: the raw max |Z - Z_exp| / Z_exp for 1 <= T <= 3 (worst at 'worst T')",
                      f"lead T=2: signed error at T = {DAM_T2} (established SPH codes at ~33 "
                      "across: +0.12 to +0.14)",
                      f"shifted: max error with the experiment's release delay T = "
                      f"{DAM_RELEASE_SHIFT} added to the simulated time"],
            "runs": runs, "passed": all(r["passed"] for r in runs)}


