"""Water-entry validation: a 2D wedge entering calm water at constant speed (von Karman 1929,
Wagner 1932; the project's reference data, section 4).

For deadrise beta and speed V the force per unit length grows linearly in the time t since the
keel met the surface:  von Karman F = pi rho V^3 t / tan^2(beta),  Wagner F = (pi^3 / 4) rho
V^3 t / tan^2(beta); the true force lies between them, closer to Wagner. Wagner's wetted
half-width is c = (pi / 2) V t / tan(beta) and his peak pressure coefficient
Cp = p_max / (0.5 rho V^2) = pi^2 / (4 tan^2(beta)). At 30 degrees: 9.425, 23.25 and 7.40.

How the case reads a run: F is the vertical fluid force on the prescribed wedge (the wrench
the engine sums over its particles each step); t starts when the keel crosses the still-water
level. Pressures come from body probes along both faces every dp/2 (Shepard kernel
interpolation of the fluid pressure one dp outside the skin, sph_engine/probes.py), averaged
over 2 dp of face (5 probes); the peak is the largest such average at each sample. Both are
judged over the window where c >= 10 dp (fewer particles across the wetted face cannot carry
the pressure peak) and before the flow reaches the chines.
"""
import math

import numpy as np

from ..assemble.probes import probed_run
from .common import case_scene, row
from .registry import case

WEDGE_SCENE = "wedge-entry-2d"
CP_GATE = 0.25          # peak Cp within 25 % of Wagner's
MIN_C_OVER_DP = 10.0    # the window starts when the wetted half-width is 10 dp
PROBE_EVERY = 4         # steps between pressure samples (the peak moves ~dp/10 per step)


def theory(deadrise_deg: float) -> dict:
    tb = math.tan(math.radians(deadrise_deg))
    return {"von_karman": math.pi / tb ** 2, "wagner": math.pi ** 3 / 4 / tb ** 2,
            "cp": math.pi ** 2 / (4 * tb ** 2), "c_rate": 0.5 * math.pi / tb}


def face_probes(shape, dp: float) -> list:
    """Probes every dp/2 along both faces from the keel to the chines, in the shape's
    coordinates (keel at the origin)."""
    beta = math.radians(shape.values["deadrise"])
    length = 0.5 * shape.values["breadth"] / math.cos(beta)
    s = np.arange(0.5 * dp, length - 0.25 * dp, 0.5 * dp)
    out = []
    for side, sign in (("port", -1.0), ("stbd", 1.0)):
        for k, sk in enumerate(s):
            out.append({"name": f"{side}{k:03d}", "body": 0,
                        "position": [sign * sk * math.cos(beta), sk * math.sin(beta)]})
    return out


def wedge_run(dp, quiet=False, overrides=None):
    """Run the wedge at spacing dp; returns (scene, run, compile_s, series dict)."""
    base = case_scene(WEDGE_SCENE, dp, overrides)
    cfg = base.bodies[0]
    scene = case_scene(WEDGE_SCENE, dp, {**(overrides or {}),
                                         "probes.pressure": face_probes(cfg.shape, base.sph.dp),
                                         "probes.every": PROBE_EVERY})
    name, form, data = scene.bodies[0].prescribed[0]
    if (name, form) != ("velocity", "constant"):  # checked before the run, not after it
        from ..scene import SceneError
        raise SceneError(f"{WEDGE_SCENE}: the case compares with constant-speed theory; the "
                         f"body's prescribed motion must be a constant velocity, not {name} ({form})")
    run, compile_s, log = probed_run(scene, quiet=quiet)
    v = -float(data[-1])  # the entry speed
    water = max(b.max[-1] for b in scene.fluid)
    from sph_engine.shapes import pitch_rotation
    keel0 = cfg.center[-1] + (pitch_rotation(cfg.pitch, scene.dim) @ cfg.shape.keel)[-1]
    t_entry = (keel0 - water) / v
    hist = run.bodies[0].history
    t = np.array([h[0] for h in hist])
    fz = np.array([h[4][2] for h in hist])
    return scene, run, compile_s, {
        "v": v, "t_entry": t_entry, "t": t - t_entry, "force": fz,
        "probe_t": log.array("t") - t_entry, "pressure": log.array("pressure"),
        "names": log.sampler.names}


def peak_pressure(pressure, names, window: int = 5) -> np.ndarray:
    """Largest 2 dp-average (`window` probes at dp/2) of the face pressures, per sample."""
    best = np.full(pressure.shape[0], -np.inf)
    for side in ("port", "stbd"):
        cols = [j for j, n in enumerate(names) if n.startswith(side)]
        p = pressure[:, cols]
        kernel = np.ones(window) / window
        avg = np.array([np.convolve(row, kernel, mode="valid") for row in p])
        best = np.maximum(best, avg.max(axis=1))
    return best


def wedge_measures(scene, series, dp: float) -> dict:
    shape = scene.bodies[0].shape
    th = theory(shape.values["deadrise"])
    rho, v = scene.sph.rho0, series["v"]
    half = 0.5 * shape.values["breadth"]
    c = th["c_rate"] * v * series["t"]
    window = (c >= MIN_C_OVER_DP * dp) & (c <= half)
    k = series["force"] / (rho * v ** 3 * np.maximum(series["t"], 1e-12))
    cp_t = th["c_rate"] * v * series["probe_t"]
    pwin = (cp_t >= MIN_C_OVER_DP * dp) & (cp_t <= half)
    cp = peak_pressure(series["pressure"], series["names"]) / (0.5 * rho * v * v)
    if not window.any() or not pwin.any():
        from ..scene import SceneError
        raise SceneError(f"{WEDGE_SCENE}: dp = {dp:g} m is too coarse: the wetted half-width "
                         f"never reaches {MIN_C_OVER_DP:g} dp before the chines; use a smaller dp")
    k_mean = float(k[window].mean())
    cp_mean = float(cp[pwin].mean())
    # F/(rho V^3 t) in bins of c/dp, for the table against resolution
    cdp = c / dp
    bins = {}
    for lo in range(0, int(cdp[c <= half].max()) + 1, 2):
        sel = (cdp >= lo) & (cdp < lo + 2) & (series["t"] > 0)
        if sel.any():
            bins[f"{lo}-{lo + 2}"] = round(float(k[sel].mean()), 3)
    return {"force_coefficient": round(k_mean, 3),
            "force_coefficient_std": round(float(k[window].std()), 3),
            "peak_cp": round(cp_mean, 3), "cp_error": round(abs(cp_mean / th["cp"] - 1.0), 4),
            "c_over_dp_end": round(float(cdp[c <= half].max()), 1),
            "force_by_c_over_dp": bins, "theory": th,
            "within_theories": bool(th["von_karman"] <= k_mean <= th["wagner"])}


WEDGE_COLUMNS = (("c_over_dp_end", "c/dp end", ">9.1f"), ("force_coefficient", "F/rV3t", ">9.2f"),
                 ("peak_cp", "peak Cp", ">9.2f"))


@case(name="wedge-entry-2d", scene=WEDGE_SCENE,
      reference="von Karman 1929 / Wagner 1932 wedge entry, 30 deg deadrise, constant speed",
      gate=f"F/(rho V^3 t) averaged where c >= {MIN_C_OVER_DP:g} dp between von Karman (9.425) and "
           f"Wagner (23.25); peak Cp (2 dp average) within {CP_GATE:.0%} of Wagner's 7.40",
      dps=(0.01, 0.0075, 0.005), ladder=(0.01, 0.0075, 0.005, 0.0035), dim=2, plots=True,
      summary="slamming: a wedge entering calm water, force and peak pressure against theory")
def wedge_entry_2d(dps, quiet=False, overrides=None, plot=None) -> dict:
    runs, curves = [], []
    for dp in dps:
        scene, run, compile_s, series = wedge_run(dp, quiet=quiet, overrides=overrides)
        m = wedge_measures(scene, series, scene.sph.dp)
        ok = m["within_theories"] and m["cp_error"] <= CP_GATE
        runs.append(row(scene, run, compile_s, m["cp_error"], ok, **m))
        curves.append((scene.sph.dp, series, scene.sph.rho0))
    if plot:
        plot_wedge(curves, runs[0]["theory"], plot)
    return {"columns": WEDGE_COLUMNS,
            "notes": ["error: |peak Cp / 7.40 - 1| (Wagner's peak pressure coefficient)",
                      f"F/rV3t: vertical force per metre over rho V^3 t, mean where c >= "
                      f"{MIN_C_OVER_DP:g} dp (von Karman 9.425, Wagner 23.25)",
                      "c/dp end: Wagner's wetted half-width over dp at the end of the run "
                      "(before the flow reaches the chines)"],
            "runs": runs, "passed": all(r["passed"] for r in runs)}


def plot_wedge(curves, th, path):
    """F(t) per resolution with both theory lines."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4))
    tmax = 0.0
    for dp, s, rho in curves:
        sel = s["t"] > 0
        ax.plot(s["t"][sel], s["force"][sel], lw=0.8, label=f"SPH dp = {dp:g} m")
        tmax = max(tmax, float(s["t"].max()))
        v = s["v"]
    t = np.linspace(0.0, tmax, 50)
    for key, style, label in (("wagner", "k--", "Wagner"), ("von_karman", "k:", "von Karman")):
        ax.plot(t, th[key] * rho * v ** 3 * t, style, label=label)
    ax.set_xlabel("time since the keel met the water [s]")
    ax.set_ylabel("vertical force [N per m]")
    ax.set_title("30 deg wedge, constant entry speed")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
