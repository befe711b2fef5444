"""Reading run logs (MCAP): messages decoded with the schemas embedded in the file, metadata,
and the scene the run used. A log cut short by a crash (no footer) is read front to back up to
its torn end. A resumed run's segments (run.mcap, run.resume1.mcap, ...) read as one log, given
the run folder or any of them."""
import tomllib
from pathlib import Path

import numpy as np

from ..cosim.logfile import scan_log, segments_of


class LogError(ValueError):
    """A file that is not a readable run log; names the file."""


def _check(path) -> Path:
    p = Path(path)
    if p.is_dir():
        segs = segments_of(p)
        if not segs:
            raise LogError(f"{p}: a folder with no run.mcap in it")
        p = segs[0]
    if not p.is_file():
        raise LogError(f"{p}: no such log file")
    with open(p, "rb") as f:
        if not f.read(8).startswith(b"\x89MCAP"):
            raise LogError(f"{p}: not an MCAP file")
    return p


def records(path, topics=None):
    """Every message of the log in file order (which is step order for each channel). Returns
    (records, complete): complete is False for a torn file, whose records are every complete
    message before the cut."""
    _check(path)
    sc = scan_log(path, topics)
    return sc.records, sc.complete


def scan(path, topics=None):
    """The whole pass (records, metadata, channels, whether the file is complete and why not)."""
    _check(path)
    return scan_log(path, topics)


def metadata(path) -> dict:
    _check(path)
    return scan_log(path, want_messages=False).metadata


def last_step(recs):
    """(step, sim time) of the last body state or fluid load in the records, else (None, None):
    how far a torn log got."""
    for r in reversed(recs):
        if r.msg is not None and hasattr(r.msg, "sim_time") and hasattr(r.msg, "step"):
            return int(r.msg.step), float(r.msg.sim_time)
    return None, None


def scene_of(path):
    """The resolved scene recorded in the log's metadata."""
    from ..scene import parse_scene
    text = metadata(path).get("scene")
    if not text:
        raise LogError(f"{path}: the log has no scene in its metadata")
    return parse_scene(tomllib.loads(text), f"{path} (recorded scene)")


# foxglove.PackedElementField.NumericType -> numpy type (Foxglove's packed data is little-endian)
_NUMERIC = {1: "<u1", 2: "<i1", 3: "<u2", 4: "<i2", 5: "<u4", 6: "<i4", 7: "<f4", 8: "<f8"}


def point_fields(cloud, names=("x", "y", "z")) -> np.ndarray:
    """(N, len(names)) array of the named per-point fields of a foxglove.PointCloud, read by
    each field's offset and type within the point stride (any fields, any order, any padding)."""
    fields = {f.name: f for f in cloud.fields}
    missing = [n for n in names if n not in fields]
    if missing:
        raise LogError(f"point cloud has no field(s) {missing}; it has {list(fields)}")
    if any(fields[n].type not in _NUMERIC for n in names):
        raise LogError(f"point cloud field of unknown type among {list(names)}")
    dtype = np.dtype({"names": list(names), "formats": [_NUMERIC[fields[n].type] for n in names],
                      "offsets": [fields[n].offset for n in names], "itemsize": cloud.point_stride})
    pts = np.frombuffer(cloud.data, dtype, count=len(cloud.data) // cloud.point_stride)
    return np.column_stack([pts[n] for n in names]) if len(pts) else np.zeros((0, len(names)))


def by_topic(recs, suffix: str):
    return [r for r in recs if r.topic.endswith(suffix)]


# the probe channels: topic suffix -> (the message's per-name fields, unit of each)
PROBE_CHANNELS = {
    "/sph/pressure_probes": (("pressure", "Pa"),),
    "/sph/wave_gauges": (("level", "m"),),
    "/sph/section_loads": (("force", "N"), ("moment", "N m")),
}


def probe_table(recs, suffix: str):
    """A probe channel as columns: (times (K,), steps (K,), names, {field: (K, names[, 3])}),
    or None when the log has no such channel."""
    rs = by_topic(recs, suffix)
    if not rs:
        return None
    names = list(rs[0].msg.names)
    cols = {}
    for field, _ in PROBE_CHANNELS[suffix]:
        vals = [getattr(r.msg, field) for r in rs]
        if vals and len(vals[0]) and hasattr(vals[0][0], "x"):
            cols[field] = np.array([[[v.x, v.y, v.z] for v in row] for row in vals])
        else:
            cols[field] = np.array([list(row) for row in vals], float)
    return (np.array([r.msg.sim_time for r in rs]), np.array([r.msg.step for r in rs]), names,
            cols)
