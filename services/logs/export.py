"""`ditch export`: CSV of the step channels, VTK of the particle frames for ParaView."""
import csv
from pathlib import Path

import numpy as np

from .read import PROBE_CHANNELS, by_topic, point_fields, probe_table, records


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
    files += export_probes(recs, out)
    return files


def export_probes(recs, out) -> list:
    """One CSV per probe channel: step, t, then a column per probe (and component), named
    <probe>_<field>[_<axis>]_<unit>."""
    files = []
    for suffix, fields in PROBE_CHANNELS.items():
        table = probe_table(recs, suffix)
        if table is None:
            continue
        t, steps, names, cols = table
        header, blocks = ["step", "t_s"], []
        for field, unit in fields:
            a = cols[field]
            u = unit.replace(" ", "")
            if a.ndim == 3:
                header += [f"{n}_{field}_{ax}_{u}" for n in names for ax in "xyz"]
                blocks.append(a.reshape(len(t), -1))
            else:
                header += [f"{n}_{field}_{u}" for n in names]
                blocks.append(a)
        f = out / (suffix.rsplit("/", 1)[-1] + ".csv")
        with open(f, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            for k in range(len(t)):
                w.writerow([int(steps[k]), repr(float(t[k]))] + [repr(float(v)) for b in blocks for v in b[k]])
        files.append(f)
    return files


def export_vtk(path, out_dir) -> list:
    """Particle frames for ParaView: one VTK XML unstructured grid per frame (meshio; points as
    vertex cells, every per-point field of the cloud beside x, y, z as point data, e.g. pressure
    and speed) and a `particles.pvd` collection giving each frame its sim time, so ParaView plays
    them at the right times. Returns the files written, the collection last."""
    import xml.etree.ElementTree as ET

    import meshio
    recs, _ = records(path, topics=["/sph/particles"])
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    pvd = ET.Element("VTKFile", type="Collection", version="0.1")
    coll = ET.SubElement(pvd, "Collection")
    for i, r in enumerate(recs):
        extra = [f.name for f in r.msg.fields if f.name not in ("x", "y", "z")]
        cols = point_fields(r.msg, ("x", "y", "z", *extra))
        xyz = np.ascontiguousarray(cols[:, :3], float)
        mesh = meshio.Mesh(xyz, [("vertex", np.arange(len(xyz)).reshape(-1, 1))],
                           point_data={n: np.ascontiguousarray(cols[:, 3 + k], float)
                                       for k, n in enumerate(extra)})
        f = out / f"particles_{i:05d}.vtu"
        meshio.write(f, mesh, file_format="vtu")
        t = r.msg.timestamp.ToNanoseconds() * 1e-9
        ET.SubElement(coll, "DataSet", timestep=repr(t), part="0", file=f.name)
        files.append(f)
    if files:
        index = out / "particles.pvd"
        ET.ElementTree(pvd).write(index, xml_declaration=True, encoding="utf-8")
        files.append(index)
    return files
