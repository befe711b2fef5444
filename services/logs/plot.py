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
