"""`ditch validate filters`: the paper's Figs. 5-6 study. cube-drop-2d with no density filter,
Shepard and MLS (sph.density_filter, every filter_every steps), and with particle shifting
instead (sph.shifting = "lind" and "fixed-surface", the other remedy against the noise): the
particle-scale pressure
noise (each fluid particle's pressure about the kernel-weighted mean of its neighbours, over the
frames after the impact), the body's motion (the paper found it "largely unchanged"), and each
filter's cost against the unfiltered step."""
import math

import numpy as np

from ..assemble.inprocess import timed_run
from .common import case_scene, row
from .registry import case

# (name, scene overrides) of each variant; the first is the baseline
def _variant(density_filter="none", shifting="none"):
    return {"sph.density_filter": density_filter, "sph.shifting": shifting}


# (name, scene overrides) of each variant, both keys set (a --set cannot move the baseline);
# the first is the baseline
VARIANTS = (("none", _variant()), ("shepard", _variant("shepard")), ("mls", _variant("mls")),
            ("shift lind", _variant(shifting="lind")),
            ("shift fixed", _variant(shifting="fixed-surface")))


def pressure_noise(pos, p, radius) -> float:
    """The particle-scale pressure noise [Pa]: the std of each particle's pressure about the
    kernel-weighted linear least-squares fit of its neighbours' within `radius` (itself left
    out; Wendland weights), the smooth field at the kernel's scale: a linear field (hydrostatic)
    gives 0, inside and at the edges."""
    from scipy.spatial import cKDTree
    dim, n = pos.shape
    tree = cKDTree(pos.T)
    d = tree.sparse_distance_matrix(tree, radius, output_type="coo_matrix")
    off = d.row != d.col
    i, j, r = d.row[off], d.col[off], d.data[off]
    q = 2.0 * r / radius
    w = (1.0 - 0.5 * q) ** 4 * (2.0 * q + 1.0)
    e = np.vstack([np.ones(i.size), (pos[:, j] - pos[:, i]) / radius])  # (1, dx / radius)
    a = np.zeros((n, dim + 1, dim + 1))
    b = np.zeros((n, dim + 1))
    for u in range(dim + 1):
        b[:, u] = np.bincount(i, w * e[u] * p[j], minlength=n)
        for v in range(dim + 1):
            a[:, u, v] = np.bincount(i, w * e[u] * e[v], minlength=n)
    ok = np.abs(np.linalg.det(a)) > 1e-9 * np.maximum(a[:, 0, 0], 1e-300) ** (dim + 1)
    fit = np.linalg.solve(a[ok], b[ok][..., None])[:, 0, 0]
    return float(np.std(p[ok] - fit))


def filtered_run(variant, dp, quiet, overrides):
    """One cube-drop-2d run with these variant overrides: (scene, run, compile_s, noise samples
    (t, Pa), body history (t, z, v))."""
    from sph_engine.eos import pressure_field
    from sph_engine.kinds import FLUID
    scene = case_scene("cube-drop-2d", dp, {**(overrides or {}), **variant})
    cfg = scene.bodies[0]
    t_impact = math.sqrt(2 * (cfg.center[-1] - cfg.size[-1] / 2 - scene.fluid[0].max[-1]) / 9.81)
    samples = []

    def sample(run):
        if run.t < t_impact + 0.05:
            return
        fl = run.p.kind == FLUID
        o = run.opts
        p = pressure_field(run.p.rho[fl], o.rho0, run.b, o.gamma)
        samples.append((run.t, pressure_noise(run.p.pos[:, fl], p, 2.0 * o.h)))
    run, compile_s = timed_run(scene, on_output=sample, output_dt=0.02, quiet=quiet)
    h = run.bodies[0].history
    hist = (np.array([r[0] for r in h]), np.array([r[1][2] for r in h]), np.array([r[2][2] for r in h]))
    return scene, run, compile_s, np.array(samples), hist, t_impact


@case(name="filters", scene="cube-drop-2d",
      reference="paper Figs. 5-6 (Shepard and MLS density filters against none): pressure noise "
                "falls, the body's motion is largely unchanged; particle shifting (Lind et al. "
                "2012) beside them",
      gate="the pressure noise with each filter (and with shifting) below the unfiltered run's; "
           "the CG's path within 5 % of the body size of the unfiltered one",
      dps=(None,), dim=2, plots=True,
      summary="density filters and shifting on cube-drop-2d: pressure noise, body motion, cost")
def filters(dps, quiet=False, overrides=None, plot=None) -> dict:
    runs, curves = [], {}
    for method, variant in VARIANTS:
        scene, run, compile_s, noise, (t, z, v), t_imp = filtered_run(variant, dps[0], quiet, overrides)
        curves[method] = (noise, t, z)
        runs.append(row(scene, run, compile_s, float(noise[:, 1].mean()), True, filter=method,
                        noise_max=round(float(noise[:, 1].max()), 2),
                        ns_per_particle_step=round(1e9 * run.wall_s / max(run.wall_steps * run.p.n, 1), 1),
                        final_cg=round(float(z[-1]), 4), min_velocity=round(float(v.min()), 4)))
    base = runs[0]
    size = scene.bodies[0].size[-1]
    t0, z0 = curves["none"][1], curves["none"][2]
    for r in runs:
        _, t, z = curves[r["filter"]]
        r["cg_deviation"] = round(float(np.abs(np.interp(t0, t, z) - z0).max()), 5)
        r["cost"] = round(r["ns_per_particle_step"] / base["ns_per_particle_step"] - 1.0, 4)
        r["noise_ratio"] = round(r["error"] / base["error"], 4)
        r["passed"] = bool((r is base or r["error"] < base["error"]) and r["cg_deviation"] <= 0.05 * size)
    if plot:
        draw(plot, curves)
    every = scene.sph.filter_every
    paper = [r for r in runs if not r["filter"].startswith("shift")]
    return {"runs": runs, "passed": all(r["passed"] for r in paper),
            "columns": (("filter", "variant", ">12s"), ("noise_ratio", "noise/0", "9.3f"),
                        ("cg_deviation", "CG dev", "9.4f"), ("cost", "cost", "9.3f")),
            "notes": [f"error = mean pressure noise [Pa] (std of p_i about the kernel-weighted linear fit of its neighbours within 2h) over "
                      f"frames every 0.02 s from 0.05 s after the impact; noise/0 = against no "
                      f"filter; CG dev = max |z_CG - z_CG(no filter)| [m]; cost = ns per "
                      f"particle-step against no filter - 1 (filter every {every} steps; the cores "
                      f"may be shared: a rough figure)",
                      "the case result is the paper's study (the three filter rows); the shifting "
                      "rows (sph.shifting, shifting_coefficient = "
                      f"{scene.sph.shifting_coefficient:g}) are held to the same gate and "
                      "reported, not counted"]}


def draw(path, curves):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a, b) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for name, (noise, t, z) in curves.items():
        a.plot(noise[:, 0], noise[:, 1], label=name)
        b.plot(t, z, label=name)
    a.set_ylabel("pressure noise [Pa]")
    a.set_title("cube-drop-2d: density filters (paper Figs. 5-6) and shifting")
    b.set_ylabel("CG height [m]")
    b.set_xlabel("time [s]")
    for ax in (a, b):
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
