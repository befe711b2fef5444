"""`ditch plot`: PNG time histories of a log (height, velocity, acceleration, attitude, loads,
accelerometers, skin pressure) and particle snapshots."""
from pathlib import Path

import numpy as np

from .read import by_topic, point_fields, probe_table, records


def _vec(v):
    return np.array([v.x, v.y, v.z])


def time_histories(recs) -> dict:
    """Arrays of the body state and loads by step."""
    states = by_topic(recs, "/body/state")
    out = {}
    if states:
        out["t"] = np.array([r.msg.sim_time for r in states])
        out["x"] = np.array([_vec(r.msg.position) for r in states])
        out["v"] = np.array([_vec(r.msg.velocity) for r in states])
        out["a"] = np.array([_vec(r.msg.acceleration) for r in states])
        q = np.array([[r.msg.orientation.w, r.msg.orientation.x, r.msg.orientation.y,
                       r.msg.orientation.z] for r in states])
        # aircraft Tait-Bryan angles: yaw about z, then pitch about y, then roll about x
        from scipy.spatial.transform import Rotation
        ypr = Rotation.from_quat(q, scalar_first=True).as_euler("ZYX", degrees=True)
        out["yaw"], out["pitch"], out["roll"] = ypr.T
    for name in ("sph", "rotor"):
        loads = by_topic(recs, f"/{name}/loads")
        if loads:
            out[f"{name}_t"] = np.array([r.msg.sim_time for r in loads])
            out[f"{name}_force"] = np.array([_vec(r.msg.force) for r in loads])
    return out


def plot_particles(recs, path, n_snapshots=4):
    """Particle snapshots (x-z) from the log's point-cloud frames."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    frames = by_topic(recs, "/sph/particles")
    if not frames:
        return None
    pick = [frames[int(round(i))] for i in np.linspace(0, len(frames) - 1, n_snapshots)]
    clouds = [point_fields(r.msg) for r in pick]
    lo = np.min([c.min(0) for c in clouds], axis=0)
    hi = np.max([c.max(0) for c in clouds], axis=0)
    fig, axes = plt.subplots(len(pick), 1, figsize=(8, 2.2 * len(pick)), sharex=True)
    for ax, r, xyz in zip(np.atleast_1d(axes), pick, clouds):
        ax.scatter(xyz[:, 0], xyz[:, 2], s=0.5, c=xyz[:, 2], cmap="Blues_r")
        ax.set_title(f"t = {r.msg.timestamp.ToNanoseconds() * 1e-9:.3f} s", fontsize=9)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[2], hi[2])
        ax.set_aspect("equal")
        ax.set_ylabel("z [m]")
    np.atleast_1d(axes)[-1].set_xlabel("x [m]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot(path, out_dir) -> list:
    """PNG time histories: height, vertical velocity, vertical acceleration, pitch and roll,
    fluid and rotor forces; particle snapshots. Returns the files written."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    recs, _ = records(path)
    h = time_histories(recs)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = [f for f in [plot_particles(recs, out / "particles.png")] if f is not None]
    files += plot_probes(recs, out)
    scene = _scene_or_none(path)
    if scene is not None and scene.waves is not None:
        files += plot_waves(recs, out, scene, h)
    if "t" not in h:
        if not files:
            raise ValueError(f"{path}: neither body states nor particle frames; nothing to plot")
        return files
    def history(fname, ylabel, curves, title=""):
        """One time-history PNG: curves is [(t, y, label or None), ...]."""
        fig, ax = plt.subplots(figsize=(7, 3.5))
        for t, y, label in curves:
            ax.plot(t, y, lw=1, label=label)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(ylabel)
        if title:
            ax.set_title(title)
        if any(label for _, _, label in curves):
            ax.legend()
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(out / fname, dpi=110)
        plt.close(fig)
        files.append(out / fname)

    t = h["t"]
    history("body_height.png", "CG height [m]", [(t, h["x"][:, 2], None)])
    history("vertical_velocity.png", "vertical velocity [m/s]", [(t, h["v"][:, 2], None)])
    history("vertical_acceleration.png", "vertical acceleration [m/s$^2$]", [(t, h["a"][:, 2], None)])
    history("attitude.png", "attitude [deg]", [(t, h["pitch"], "pitch"), (t, h["roll"], "roll")])
    acc = by_topic(recs, "/body/accelerometers")
    if acc:
        ta = np.array([r.msg.sim_time for r in acc])
        az = np.array([[v.z for v in r.msg.acceleration] for r in acc])
        history("accelerometers.png", "vertical acceleration [g]",
                [(ta, az[:, j] / 9.81, n) for j, n in enumerate(acc[0].msg.names)],
                "virtual accelerometers (kinematic, world z)")
    skin = by_topic(recs, "/sph/skin_pressure")
    if skin:
        files.append(plot_skin(skin, out / "skin_pressure.png"))
    history("forces.png", "vertical force [kN] (2D: per m depth)",
            [(h[f"{n}_t"], h[f"{n}_force"][:, 2] / 1e3, label)
             for n, label in (("sph", "fluid"), ("rotor", "rotor")) if f"{n}_t" in h])
    rotor = by_topic(recs, "/rotor/state")
    if rotor:
        files.append(plot_flight(rotor, h, out / "flight.png"))
    return files


def plot_flight(rotor, h, path):
    """The flight beside the water: airspeed (hub), attitude, rotor thrust and speed, the
    controller's collective and cyclic, and the fluid's vertical load; a line at contact."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    m = [r.msg for r in rotor]
    tr = np.array([x.sim_time for x in m])
    col = {k: np.array([getattr(x, k) for x in m]) for k in
           ("thrust", "omega", "collective", "cyclic_long", "cyclic_lat", "airspeed", "hub_height")}
    contact = next((x.sim_time for x in m if x.in_contact), None)
    fig, axes = plt.subplots(5, 1, figsize=(8, 11), sharex=True)
    ax = axes[0]
    ax.plot(tr, col["airspeed"], label="airspeed at the hub")
    ax.plot(h["t"], np.linalg.norm(h["v"][:, :2], axis=1), "--", label="CG ground speed")
    ax.plot(h["t"], -h["v"][:, 2], ":", label="descent rate")
    ax.set_ylabel("[m/s]")
    ax = axes[1]
    ax.plot(h["t"], h["pitch"], label="pitch (about body y)")
    ax.plot(h["t"], h["roll"], label="roll")
    ax.set_ylabel("attitude [deg]")
    ax = axes[2]
    ax.plot(tr, col["thrust"], label="thrust [N]")
    ax2 = ax.twinx()
    ax2.plot(tr, col["omega"], "k:", lw=1, label="rotor speed [rad/s]")
    ax2.set_ylabel("Omega [rad/s]")
    ax.set_ylabel("thrust [N]")
    ax = axes[3]
    for k in ("collective", "cyclic_long", "cyclic_lat"):
        ax.plot(tr, col[k], label=k)
    ax.set_ylabel("controls [deg]")
    ax = axes[4]
    if "sph_t" in h:
        ax.plot(h["sph_t"], h["sph_force"][:, 2], label="fluid, vertical")
    ax.set_ylabel("water load [N]")
    ax.set_xlabel("time [s]")
    for ax in axes:
        if contact is not None:
            ax.axvline(contact, color="r", lw=0.8, alpha=0.6)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axes[0].set_title("flight and water entry" + (f" (contact at t = {contact:.3f} s)" if contact is not None else ""))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _scene_or_none(path):
    from .read import LogError, scene_of
    try:
        return scene_of(path)
    except (LogError, ValueError):  # an old log, or a scene that no longer loads: no extras
        return None


def wave_theory(scene, x, t):
    """The regular wave's surface at x (from the tank origin) over times t: Stokes II (the
    linear wave plus its bound second harmonic) with the phase of linear wave-maker theory,
    NaN before the fully ramped train can have arrived (a tank started still)."""
    from sph_engine import waves as wv
    w = scene.waves
    wave = w.wave
    th = wave.k * (x - w.position) - wave.omega * t + w.paddle_phase
    a2 = wv.bound_second_harmonic(wave.height, wave.k, wave.depth)
    eta = 0.5 * wave.height * np.cos(th) + a2 * np.cos(2 * th)
    if w.start != "waves":
        arrive = w.ramp * wave.period + (x - w.position) / wave.group_velocity
        eta = np.where(t >= arrive, eta, np.nan)
    return eta


def plot_waves(recs, out, scene, h) -> list:
    """A wave scene's extras: the gauges above the still level with the theory line (dashed),
    the space-time picture of the surface when the gauges form a row along x, and the body's
    heave, surge, pitch and roll (the paper's Fig. 19)."""
    import matplotlib.pyplot as plt
    files = []
    table = probe_table(recs, "/sph/wave_gauges")
    w = scene.waves
    if table is not None:
        t, _, names, cols = table
        eta = cols["level"] - w.depth
        xs = np.array([p.x for p in by_topic(recs, "/sph/wave_gauges")[0].msg.positions])
        fig, ax = plt.subplots(figsize=(8, 4))
        show = np.linspace(0, len(names) - 1, min(len(names), 4)).round().astype(int)
        for j, c in zip(show, ("C0", "C1", "C2", "C3")):
            ax.plot(t, eta[:, j], c, lw=1, label=f"{names[j]} (x = {xs[j]:.3g} m)")
            if w.regular:
                ax.plot(t, wave_theory(scene, xs[j], t), c + "--", lw=0.8)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("elevation above still water [m]")
        ax.set_title("wave gauges" + (" (dashed: Stokes II theory)" if w.regular else ""))
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(out / "wave_theory.png", dpi=110)
        plt.close(fig)
        files.append(out / "wave_theory.png")
        order = np.argsort(xs)
        if np.unique(xs.round(9)).size >= 6:
            fig, ax = plt.subplots(figsize=(7, 5))
            lim = 0.6 * (w.wave.height if w.regular else np.nanmax(np.abs(eta)))
            m = ax.pcolormesh(xs[order], t, eta[:, order], shading="nearest", cmap="RdBu_r",
                              vmin=-lim, vmax=lim)
            fig.colorbar(m, ax=ax, label="elevation [m]")
            ax.set_xlabel("x [m]")
            ax.set_ylabel("time [s]")
            ax.set_title("surface elevation along the gauges (space-time)")
            fig.tight_layout()
            fig.savefig(out / "wave_space_time.png", dpi=110)
            plt.close(fig)
            files.append(out / "wave_space_time.png")
    if "t" in h:
        fig, ax = plt.subplots(4, 1, figsize=(7, 8), sharex=True)
        x0 = h["x"][0]
        for a, y, label in zip(ax, (h["x"][:, 2] - x0[2], h["x"][:, 0] - x0[0], h["pitch"], h["roll"]),
                               ("heave [m]", "surge [m]", "pitch [deg]", "roll [deg]")):
            a.plot(h["t"], y, lw=1)
            a.set_ylabel(label)
            a.grid(alpha=0.3)
        ax[0].set_title("body motion in waves (surge > 0: towards the far end)")
        ax[-1].set_xlabel("time [s]")
        fig.tight_layout()
        fig.savefig(out / "motion.png", dpi=110)
        plt.close(fig)
        files.append(out / "motion.png")
    return files


def plot_probes(recs, out) -> list:
    """Pressure probes [kPa], wave gauges [m] and section forces (vertical, [kN]) against time,
    one PNG per kind the log has."""
    import matplotlib.pyplot as plt
    files = []
    specs = (("/sph/pressure_probes", "pressure", 1e-3, "pressure [kPa] (gauge)",
              "pressure_probes.png", "pressure probes (kernel interpolation of the fluid)"),
             ("/sph/wave_gauges", "level", 1.0, "free-surface elevation [m]", "wave_gauges.png",
              "wave gauges"),
             ("/sph/section_loads", "force", 1e-3, "vertical fluid force [kN] (2D: per m)",
              "section_loads.png", "section loads"))
    for suffix, field, scale, ylabel, fname, title in specs:
        table = probe_table(recs, suffix)
        if table is None:
            continue
        t, _, names, cols = table
        y = cols[field]
        if y.ndim == 3:
            y = y[:, :, 2]
        fig, ax = plt.subplots(figsize=(7, 3.5))
        for j, n in enumerate(names):
            ax.plot(t, y[:, j] * scale, lw=1, label=n)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        if len(names) <= 12:
            ax.legend(fontsize=7, ncol=2)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(out / fname, dpi=110)
        plt.close(fig)
        files.append(out / fname)
    return files


def plot_skin(skin, path):
    """Skin pressure at peak load (the frame with the largest summed |p|), from below and aside."""
    import matplotlib.pyplot as plt
    peak = max(skin, key=lambda r: float(np.abs(np.asarray(r.msg.pressure)).sum()))
    c = np.array([[v.x, v.y, v.z] for v in peak.msg.centres])
    pr = np.asarray(peak.msg.pressure) / 1e3
    lower = c[:, 2] <= np.median(c[:, 2])
    fig, axes = plt.subplots(2, 1, figsize=(8, 6))
    views = ((lower, 1, "y [m]", f"skin pressure at peak load, t = {peak.msg.sim_time:.3f} s "
                                 f"(lower half, seen from below)"),
             (np.ones(len(c), bool), 2, "z [m]", "side view"))
    for ax, (sel, k, ylabel, title) in zip(axes, views):
        sc = ax.scatter(c[sel, 0], c[sel, k], c=pr[sel], s=18, cmap="viridis")
        ax.set_xlabel("x [m] (body axes, aft +)")
        ax.set_ylabel(ylabel)
        ax.set_aspect("equal")
        ax.set_title(title)
        fig.colorbar(sc, ax=ax, label="pressure [kPa]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
