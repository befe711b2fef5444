"""`ditch export`: CSV of the step channels, VTK of the particle frames for ParaView."""
import csv
from pathlib import Path

import numpy as np

from .read import by_topic, point_fields, records


def export_csv(path, out_dir) -> list:
    """One CSV per step channel: body state, fluid loads, rotor loads."""
    recs, _ = records(path)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    states = by_topic(recs, "/body/state")
    if states:
        f = out / "body_state.csv"
        with open(f, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["step", "t_s", "x_m", "y_m", "z_m", "qw", "qx", "qy", "qz", "vx_m_s", "vy_m_s",
                        "vz_m_s", "wx_rad_s", "wy_rad_s", "wz_rad_s", "ax_m_s2", "ay_m_s2", "az_m_s2"])
            for r in states:
                m = r.msg
                w.writerow([m.step, repr(m.sim_time), *(repr(c) for c in (
                    m.position.x, m.position.y, m.position.z, m.orientation.w, m.orientation.x,
                    m.orientation.y, m.orientation.z, m.velocity.x, m.velocity.y, m.velocity.z,
                    m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z,
                    m.acceleration.x, m.acceleration.y, m.acceleration.z))])
        files.append(f)
    loads_topics = sorted({r.topic for r in recs if r.schema == "ditch.v1.Loads"})
    for topic in loads_topics:
        f = out / ("_".join(topic.split("/")[2:]) + ".csv")
        with open(f, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["step", "t_s", "dt_s", "fx_N", "fy_N", "fz_N", "mx_Nm", "my_Nm", "mz_Nm", "source"])
            for r in recs:
                if r.topic == topic:
                    m = r.msg
                    w.writerow([m.step, repr(m.sim_time), repr(m.dt), *(repr(c) for c in (
                        m.force.x, m.force.y, m.force.z, m.moment.x, m.moment.y, m.moment.z)), m.source])
        files.append(f)
    return files


def export_vtk(path, out_dir) -> list:
    """Particle frames as legacy-VTK polydata (one .vtk per frame) for ParaView."""
    recs, _ = records(path, topics=["/sph/particles"])
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    for i, r in enumerate(recs):
        xyz = point_fields(r.msg)
        f = out / f"particles_{i:05d}.vtk"
        with open(f, "w") as fh:
            fh.write(f"# vtk DataFile Version 3.0\nditchsim particles t={r.msg.timestamp.ToNanoseconds() * 1e-9:.6f} s\n")
            fh.write(f"ASCII\nDATASET POLYDATA\nPOINTS {len(xyz)} float\n")
            np.savetxt(fh, xyz, fmt="%.6g")
            fh.write(f"VERTICES {len(xyz)} {2 * len(xyz)}\n")
            np.savetxt(fh, np.column_stack([np.ones(len(xyz), int), np.arange(len(xyz))]), fmt="%d")
        files.append(f)
    return files
