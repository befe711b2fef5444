"""Body validation cases: the paper's lattice buoyancy (Tables 2-3), floating cubes at
equilibrium, and the cube drop comparing fluid-body boundaries (paper Fig. 7)."""
import math

import numpy as np

from sph_engine.bodies import box_surface, displaced_count
from sph_engine.diagnostics import free_surface_level
from sph_engine.particles import fluid_block

from ..assemble.inprocess import timed_run
from .common import case_scene, reference_csv, row
from .registry import case

# --- paper Tables 2 and 3: lattice buoyancy -------------------------------------------------
TANK, DEPTH, CUBE = 3.0, 2.0, 1.0


def _axes(dp, fill):
    """Fluid lattice coordinates per axis of the 3 x 3 x 3 m tank with 2 m of water."""
    return [fluid_block([0.0], [hi], dp, fill)[0][0] for hi in (TANK, TANK, DEPTH)]


def lattice_buoyancy(dp, fill="paper", shift=0.0, cube=CUBE):
    """Body particles of a type-1 cube and the fluid particles it displaces, submerged (Table 2)
    and floating at 0.2 m draft (Table 3). shift moves the cube off the lattice [m]."""
    axes = _axes(dp, fill)
    vol = fluid_block([0.0] * 3, [dp] * 3, dp, fill)[1] if fill == "exact" else dp ** 3
    m = 1000.0 * vol
    lo = np.array([1.0, 1.0, 0.5]) + shift
    sub = displaced_count(axes, lo, lo + cube)
    draft = 0.2 * cube
    flo = np.array([1.0 + shift, 1.0 + shift, DEPTH - draft])
    flt = displaced_count(axes, flo, flo + np.array([cube, cube, draft]))
    body = box_surface([cube] * 3, dp, 1, fill)[0].shape[1]
    true_sub, true_flt = 1000.0 * cube ** 3, 1000.0 * cube ** 2 * draft
    return {"dp": dp, "body_particles": body,
            "submerged": {"displaced": sub, "mass": sub * m, "error_pct": 100 * (sub * m / true_sub - 1)},
            "floating": {"displaced": flt, "mass": flt * m, "error_pct": 100 * (flt * m / true_flt - 1)}}


@case(name="buoyancy-tables", reference="Woodgate et al. 2013 Tables 2-3",
      gate="paper counts and errors exact; default convention exact when size/dp is whole",
      dps=(0.1, 0.07, 0.05, 0.03, 0.02), dim=3, takes_set=False,
      summary="lattice buoyancy of a cube, as the paper counts it (no run)")
def buoyancy_tables(dps, quiet=False, overrides=None, plot=None) -> dict:
    ref = reference_csv("paper_lattice_tables.csv")
    runs = []
    for table, key in ((2, "submerged"), (3, "floating")):
        sel = ref["table"] == table
        for dp, bp, disp, mass, err in zip(
                ref["dp_m"][sel], ref["body_particles"][sel], ref["displaced_particles"][sel],
                ref["displaced_mass_kg"][sel], ref["percent_error"][sel]):
            got = lattice_buoyancy(dp, "paper")
            # the paper prints masses rounded to whole kg and its errors from those
            true = 1000.0 if key == "submerged" else 200.0
            ok = (got["body_particles"] == bp and got[key]["displaced"] == disp
                  and round(got[key]["mass"]) == mass
                  and round(100 * (round(got[key]["mass"]) / true - 1), 1) == err)
            runs.append({"dp": float(dp), "table": table, "particles": got["body_particles"], "steps": 0,
                         "wall_s": 0.0, "displaced": got[key]["displaced"],
                         "error": round(got[key]["error_pct"], 2), "paper_error": float(err),
                         "passed": bool(ok), "fill": "paper"})
    # the default convention: exact whenever the cube is a whole number of dp, wherever it sits;
    # otherwise the error falls with dp
    for dp in dps:
        for shift in (0.0, 0.37 * dp):
            got = lattice_buoyancy(dp, "exact", shift=shift)
            err = abs(got["submerged"]["error_pct"])
            whole = abs(CUBE / dp - round(CUBE / dp)) < 1e-9
            runs.append({"dp": dp, "table": "exact", "shift": round(shift, 4),
                         "particles": got["body_particles"], "steps": 0, "wall_s": 0.0,
                         "displaced": got["submerged"]["displaced"], "error": round(err, 4),
                         "floating_error": round(abs(got["floating"]["error_pct"]), 4),
                         "passed": bool(err < 1e-9 if whole else err < 100 * 3 * dp / CUBE),
                         "fill": "exact"})
    return {"runs": runs, "passed": all(r["passed"] for r in runs)}


# --- floating cube: equilibrium height relative to the free surface ------------------------------
def floating_cube(name, dps, quiet=False, overrides=None) -> dict:
    runs = []
    for dp in dps:
        scene = case_scene(name, dp, overrides)
        cfg = scene.bodies[0]
        height = cfg.size[-1]
        draft = cfg.body_mass / (scene.sph.rho0 * math.prod(cfg.size[:-1]))
        target = 0.5 * height - draft  # CG above the free surface at equilibrium
        t, rel = [], []
        margin = np.asarray(cfg.size[:-1]) / 2 + 2 * dp  # the level is read away from the body

        def record(run):
            b = run.bodies[0]
            x = b.pose()[0]
            level = free_surface_level(run.p.pos, run.p.kind, dp, x[:-1] - margin, x[:-1] + margin)
            t.append(run.t)
            rel.append(x[-1] - level)

        run, compile_s = timed_run(scene, on_output=record, output_dt=scene.time.output_every,
                                    quiet=quiet)
        t, rel = np.asarray(t), np.asarray(rel)
        late = t >= 0.6 * t[-1]
        mean = float(rel[late].mean())
        err = abs(mean - target)
        runs.append(row(scene, run, compile_s, err, err <= dp / 2, target=target,
                         cg_above_surface=round(mean, 4),
                         heave_amplitude=round(float(np.ptp(rel[late]) / 2), 4),
                         absolute_cg=round(float(run.bodies[0].pose()[0][-1]), 4)))
    return {"runs": runs, "passed": all(r["passed"] for r in runs)}


FLOATING = dict(reference="equilibrium: CG at size/2 - draft above the free surface",
                gate="error <= dp/2")


@case(name="floating-cube-2d", scene="floating-cube-2d", dps=(1.0, 0.5, 0.25),
      ladder=(1.0, 0.5, 0.25), dim=2, summary="a 2D box floats at its draft", **FLOATING)
def floating_cube_2d(dps, quiet=False, overrides=None, plot=None):
    return floating_cube("floating-cube-2d", dps, quiet, overrides)


@case(name="floating-cube-3d", scene="floating-cube-3d", dps=(2.0, 1.5, 1.0),
      ladder=(2.0, 1.5, 1.0), dim=3, summary="a 3D box floats at its draft", **FLOATING)
def floating_cube_3d(dps, quiet=False, overrides=None, plot=None):
    return floating_cube("floating-cube-3d", dps, quiet, overrides)


# --- cube drop: DBC against the repulsive boundary (paper Fig. 7) -----------------------------
def _oscillation(t, v, t0, window=0.1):
    """Amplitude of the velocity oscillation after t0: RMS of v minus its moving average over
    `window` seconds (the slow heave motion is not oscillation)."""
    sel = t >= t0
    t, v = t[sel], v[sel]
    if t.size < 5:
        return float("nan")
    k = max(1, int(round(window / np.median(np.diff(t)))))
    smooth = np.convolve(v, np.ones(k) / k, mode="same")
    inner = slice(k, -k) if v.size > 2 * k + 1 else slice(None)
    return float(np.sqrt(np.mean((v - smooth)[inner] ** 2)))


def cube_drop_history(boundary, dp=None, quiet=False, method="dbc", overrides=None):
    over = {**(overrides or {}), "boundary.body": boundary, "boundary.method": method}
    scene = case_scene("cube-drop-2d", dp, over)
    run, compile_s = timed_run(scene, quiet=quiet)
    h = run.bodies[0].history
    t = np.array([r[0] for r in h])
    z = np.array([r[1][2] for r in h])
    v = np.array([r[2][2] for r in h])
    a = np.array([r[3][2] for r in h])
    cfg = scene.bodies[0]
    water = scene.fluid[0].max[-1]
    t_impact = math.sqrt(2 * (cfg.center[-1] - cfg.size[-1] / 2 - water) / 9.81)
    return scene, run, compile_s, t, z, v, a, t_impact


@case(name="cube-drop-2d", scene="cube-drop-2d",
      reference="paper Fig. 7: DBC oscillates, repulsive does not (and mDBC, for comparison)",
      gate="velocity oscillation (RMS about a 0.1 s moving average) lower with repulsive",
      dim=2, plots=True, summary="a box dropped on water: DBC, repulsive and mDBC boundaries")
def cube_drop_2d(dps, quiet=False, overrides=None, plot=None) -> dict:
    runs, curves = [], {}
    # the paper's pair (DBC, repulsive), then DBC bodies and walls with mDBC densities
    for boundary, method in (("dbc", "dbc"), ("repulsive", "dbc"), ("dbc", "mdbc")):
        scene, run, compile_s, t, z, v, a, t_imp = cube_drop_history(
            boundary, dps[0], quiet, method, overrides)
        name = "mdbc" if method == "mdbc" else boundary
        # the body's own sample spacing is dt; resample to 1 ms for a fair comparison
        tr = np.arange(t[0], t[-1], 1e-3)
        vr, ar = np.interp(tr, t, v), np.interp(tr, t, a)
        osc_v = _oscillation(tr, vr, t_imp + 0.05)
        osc_a = _oscillation(tr, ar, t_imp + 0.05)
        curves[name] = (tr, vr, ar)
        runs.append(row(scene, run, compile_s, osc_v, bool(np.isfinite(osc_v)), boundary=name,
                         velocity_oscillation_rms=round(osc_v, 5),
                         acceleration_oscillation_rms=round(osc_a, 3),
                         min_velocity=round(float(v.min()), 4), final_cg=round(float(z[-1]), 4)))
    if plot:
        plot_cube_drop(curves, plot)
    dbc, rep = runs[0]["error"], runs[1]["error"]
    return {"columns": (("boundary", "boundary", ">9s"),
                        ("acceleration_oscillation_rms", "acc RMS", ">9.3f")),
            "notes": ["error: velocity oscillation RMS [m/s]; acc RMS: the same for the "
                      "acceleration [m/s^2]; mdbc: DBC body and walls with mDBC densities"],
            "runs": runs, "passed": bool(rep < dbc), "plot": plot}


def plot_cube_drop(curves, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for name, (t, v, a) in curves.items():
        ax1.plot(t, v, label=name, lw=1)
        ax2.plot(t, a, label=name, lw=1)
    ax1.set_ylabel("vertical velocity [m/s]")
    ax2.set_ylabel("vertical acceleration [m/s$^2$]")
    ax2.set_xlabel("time [s]")
    ax1.legend(title="fluid-body boundary")
    ax1.set_title("cube-drop-2d: 0.5 m square, 500 kg/m$^3$, released 0.5 m above the water")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
