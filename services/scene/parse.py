"""Scene files: TOML -> the typed, frozen configs of model.py, validated before any work starts.
Every error names the file, the key path and the reason. `load_scene` takes a built-in name or a
path; `--set TABLE.KEY=VALUE` overrides go through the same checks."""
import dataclasses
import math
import os
import tomllib
from importlib import resources
from pathlib import Path
from typing import Optional

import numpy as np

from sph_engine.options import (BODY_BC, BOUNDARY_METHODS, CONTINUITY, DIFFUSION, FILTERS,
                                INTEGRATORS, KERNEL_CORRECTIONS, KERNELS, NEIGHBOURS, PAIR_LOOPS,
                                SHIFTING, VISCOSITY, SPHOptions)
from sph_engine.particles import FILLS
from sph_engine.shapes import SHAPES, ShapeError, pitch_rotation

from .model import (DOFS, LATTICES, BodyConfig, Boundary, CheckpointConfig, FluidBlock, Gauge, PressureProbe,
                    Probes, RotorConfig, Scene, SceneError, Section, TimeConfig)

BYTES_PER_PARTICLE = {2: 260, 3: 330}  # measured peak of the solver's arrays, with headroom
BYTES_PER_CELL = 9  # cell_start (int64) and the fluid flag (int8)
SCENES_DIR = "scenes"  # built-in scenes, in this package


# --- schema: key -> (type, choices or None); the key path names errors -------------------
_SPH_KEYS = {
    "dp": (float, None), "kernel": (str, tuple(KERNELS)), "h_factor": (float, None),
    "rho0": (float, None), "gamma": (float, None), "c0": (float, None),
    "speed_max": (float, None), "continuity": (str, tuple(CONTINUITY)),
    "density_diffusion": (str, tuple(DIFFUSION)), "delta": (float, None),
    "viscosity": (str, tuple(VISCOSITY)), "alpha": (float, None), "nu": (float, None),
    "xsph": (float, None), "neighbours": (str, tuple(NEIGHBOURS)), "cfl": (float, None),
    "dt_min": (float, None), "dt_fixed": (float, None),
    "density_filter": (str, tuple(FILTERS)), "filter_every": (int, None),
    "integrator": (str, tuple(INTEGRATORS)), "verlet_every": (int, None),
    "sps_smagorinsky": (float, None), "sps_blin": (float, None),
    "kernel_correction": (str, tuple(KERNEL_CORRECTIONS)), "neighbour_skin": (float, None),
    "shifting": (str, tuple(SHIFTING)), "shifting_coefficient": (float, None),
    "shifting_surface": (float, None), "pair_loop": (str, PAIR_LOOPS),
}
_POSITIVE = {"dp", "h_factor", "rho0", "gamma", "c0", "speed_max", "cfl", "dt_min", "dt_fixed",
             "end", "output_every", "nu", "shifting_surface"}
_NON_NEGATIVE = {"delta", "alpha", "xsph", "sps_smagorinsky", "sps_blin", "neighbour_skin",
                 "shifting_coefficient"}
_TOP_KEYS = {"name", "description", "tank", "fluid", "boundary", "sph", "time", "gravity",
             "domain_top", "body", "rotor", "probes", "checkpoint", "waves", "controller", "airframe"}


def _err(src, path, msg):
    return SceneError(f"{src}: {path}: {msg}")


def _check_keys(src, path, table, known):
    if not isinstance(table, dict):
        raise _err(src, path, f"expected a table, got {type(table).__name__}")
    for k in table:
        if k not in known:
            raise _err(src, f"{path}.{k}" if path else k,
                       f"unknown key (known: {', '.join(sorted(known))})")


def _scalar(src, path, value, typ, choices=None):
    if typ is int:  # a count: a whole number >= 1
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise _err(src, path, f"expected a whole number >= 1, got {value!r}")
        return value
    if typ is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _err(src, path, f"expected a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise _err(src, path, f"must be finite, got {value!r}")
        key = path.rsplit(".", 1)[-1]
        if key in _POSITIVE and value <= 0.0:
            raise _err(src, path, f"must be positive, got {value!r}")
        if key in _NON_NEGATIVE and value < 0.0:
            raise _err(src, path, f"must be >= 0, got {value!r}")
        return value
    if not isinstance(value, str):
        raise _err(src, path, f"expected a string, got {value!r}")
    if choices is not None and value not in choices:
        raise _err(src, path, f"{value!r} is not one of {', '.join(choices)}")
    return value


def _vector(src, path, value, dim=None, what=None):
    """A list of numbers; `dim` entries when given (`what` says what they are, by default the
    tank's axes)."""
    if not isinstance(value, list) or not value:
        raise _err(src, path, f"expected a list of numbers, got {value!r}")
    out = tuple(_scalar(src, f"{path}[{i}]", v, float) for i, v in enumerate(value))
    if dim is not None and len(out) != dim:
        why = what or f"the tank is {dim}D: tank.size has {dim} entries"
        raise _err(src, path, f"expected {dim} entries ({why}), got {len(out)}")
    return out


def parse_scene(data: dict, src: str = "<scene>") -> Scene:
    """Validate a parsed TOML dict and resolve defaults. Raises SceneError."""
    _check_keys(src, "", data, _TOP_KEYS)
    for req in ("tank", "fluid", "sph"):
        if req not in data:
            raise _err(src, req, "missing (required)")
    _check_keys(src, "tank", data["tank"], {"size"})
    if "size" not in data["tank"]:
        raise _err(src, "tank.size", "missing (required)")
    size = _vector(src, "tank.size", data["tank"]["size"])
    dim = len(size)
    if dim not in (2, 3):
        raise _err(src, "tank.size", f"expected 2 or 3 entries, got {dim}")
    for i, s in enumerate(size):
        if s <= 0:
            raise _err(src, f"tank.size[{i}]", f"must be positive, got {s}")

    blocks = data["fluid"]
    if not isinstance(blocks, list):
        raise _err(src, "fluid", "expected an array of tables ([[fluid]])")
    fluid = []
    for i, b in enumerate(blocks):
        path = f"fluid[{i}]"
        _check_keys(src, path, b, {"min", "max"})
        for k in ("min", "max"):
            if k not in b:
                raise _err(src, f"{path}.{k}", "missing (required)")
        lo, hi = _vector(src, f"{path}.min", b["min"], dim), _vector(src, f"{path}.max", b["max"], dim)
        for d in range(dim):
            if not lo[d] < hi[d]:
                raise _err(src, f"{path}", f"min[{d}] = {lo[d]} must be below max[{d}] = {hi[d]}")
            if lo[d] < -1e-12 or hi[d] > size[d] + 1e-12:
                raise _err(src, f"{path}", f"fluid outside the tank along axis {d}: "
                           f"[{lo[d]}, {hi[d]}] not within [0, {size[d]}]")
        for j, other in enumerate(fluid):  # overlapping blocks would double the water there
            if all(lo[d] < other.max[d] - 1e-12 and other.min[d] < hi[d] - 1e-12 for d in range(dim)):
                raise _err(src, path, f"overlaps fluid[{j}] (the water would be counted twice "
                           f"where they meet); make the blocks touch, not overlap")
        fluid.append(FluidBlock(lo, hi))

    bnd = data.get("boundary", {})
    _check_keys(src, "boundary", bnd, {"lattice", "fill", "body", "body_lattice", "method"})
    boundary = Boundary(
        lattice=_scalar(src, "boundary.lattice", bnd.get("lattice", "support"), str, LATTICES),
        fill=_scalar(src, "boundary.fill", bnd.get("fill", "exact"), str, FILLS),
        body=_scalar(src, "boundary.body", bnd.get("body", "dbc"), str, tuple(k for k in BODY_BC if k != "none")),
        body_lattice=_scalar(src, "boundary.body_lattice", bnd.get("body_lattice", "support"),
                             str, LATTICES),
        method=_scalar(src, "boundary.method", bnd.get("method", "dbc"), str, BOUNDARY_METHODS))
    bodies = _parse_bodies(src, data.get("body", []), size)
    rotor = _parse_rotor(src, data.get("rotor"), bool(bodies))

    tm = data.get("time", {})
    _check_keys(src, "time", tm, {"end", "output_every"})
    time_cfg = TimeConfig(**{k: _scalar(src, f"time.{k}", v, float) for k, v in tm.items()})

    g_default = [0.0] * (dim - 1) + [-9.81]
    gravity = _vector(src, "gravity", data.get("gravity", g_default), dim)

    sph_in = data["sph"]
    _check_keys(src, "sph", sph_in, set(_SPH_KEYS))
    if "dp" not in sph_in:
        raise _err(src, "sph.dp", "missing (required)")
    sph = {k: _scalar(src, f"sph.{k}", v, *_SPH_KEYS[k]) for k, v in sph_in.items()}
    top = max((b.max[-1] for b in fluid), default=size[-1])
    g_mag = math.sqrt(sum(x * x for x in gravity))
    # default c0: 10x the largest expected speed, the free-fall speed from the highest fluid
    speed_max = sph.pop("speed_max", math.sqrt(2.0 * g_mag * top) if g_mag > 0 else 1.0)
    sph.setdefault("c0", 10.0 * speed_max)
    if bodies or "waves" in data:  # a wave maker's paddle is a boundary body too
        sph.update(body_boundary=boundary.body, still_water_level=top, water_depth=top)
    sph["boundary_method"] = boundary.method
    if sph.get("shifting", "none") != "none" and boundary.body == "repulsive" and (
            bodies or "waves" in data):
        raise _err(src, "sph.shifting", "particle shifting needs bodies with the dbc boundary "
                   "(boundary.body = \"dbc\"): a repulsive body's single particle layer has no "
                   "SPH volume, so fluid beside it would be taken for free surface")
    if sph.get("shifting_surface", 0.0) >= dim:
        raise _err(src, "sph.shifting_surface", f"{sph['shifting_surface']} is not below {dim}, "
                   f"the divergence of position inside a full support: every particle would be "
                   f"taken for a surface one (1.5 in 2D, 2.75 in 3D are usual)")
    try:
        opts = SPHOptions(dim=dim, gravity=gravity, **sph)
    except TypeError as e:  # pragma: no cover - the key check above catches these
        raise _err(src, "sph", str(e)) from None
    if opts.pair_loop == "pair-once" and opts.gather_only:
        raise _err(src, "sph.pair_loop", "\"pair-once\" has no form for "
                   f"{', '.join(opts.gather_only)} as chosen: use \"auto\" (the gather loop "
                   "then runs) or \"gather\"")

    domain_top = _scalar(src, "domain_top", data.get("domain_top", 2.0 * size[-1]), float)
    if domain_top < size[-1]:
        raise _err(src, "domain_top", f"must be at least the tank height {size[-1]}")
    for i, b in enumerate(bodies):
        _, hi = b.shape.bounds_at(pitch_rotation(b.pitch, dim))
        if b.center[-1] + hi[-1] > domain_top:
            raise _err(src, f"body[{i}].center", f"the body reaches z = {b.center[-1] + hi[-1]:.4g}"
                       f", above the domain top {domain_top:g} (raise domain_top or lower it)")
    name = _scalar(src, "name", data.get("name", Path(src).stem), str)
    if not name or name in (".", "..") or any(c in name for c in "/\\\0") or name.startswith("-"):
        raise _err(src, "name", f"{name!r}: a scene name names the run folder: no path "
                   "separators, not '.' or '..', not starting with '-'")
    scene = Scene(name=name,
                  description=_scalar(src, "description", data.get("description", ""), str),
                  tank_size=size, fluid=tuple(fluid), boundary=boundary, sph=opts,
                  time=time_cfg, domain_top=domain_top, source=src, bodies=bodies, rotor=rotor)
    scene = dataclasses.replace(scene, probes=_parse_probes(src, data.get("probes"), scene),
                                checkpoint=_parse_checkpoint(src, data.get("checkpoint")))
    if "waves" in data:
        from .parse_waves import parse_waves
        scene = dataclasses.replace(scene, waves=parse_waves(
            src, data["waves"], tank_size=size, fluid=scene.fluid, dp=opts.dp,
            wall_layers=scene.wall_layers, t_end=time_cfg.end, gravity=gravity, base=_base_dir(src)))
    if "airframe" in data or "controller" in data:
        from .parse_flight import parse_airframe, parse_controller
        if "airframe" in data:
            scene = dataclasses.replace(scene, airframe=parse_airframe(src, data["airframe"], scene))
        if "controller" in data:
            scene = dataclasses.replace(scene, controller=parse_controller(src, data["controller"], scene))
    if scene.rotor is not None or scene.airframe is not None:
        from .parse_flight import unify_axes
        scene = unify_axes(src, data, scene)
    check_memory(scene)
    return scene


def _parse_checkpoint(src, table) -> CheckpointConfig:
    """[checkpoint]: every_steps (whole number >= 0), every_minutes (>= 0); 0 turns one off."""
    if table is None:
        return CheckpointConfig()
    if not isinstance(table, dict):
        raise _err(src, "checkpoint", "expected a table ([checkpoint])")
    _check_keys(src, "checkpoint", table, {"every_steps", "every_minutes"})
    steps = table.get("every_steps", CheckpointConfig.every_steps)
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
        raise _err(src, "checkpoint.every_steps",
                   f"expected a whole number of steps >= 0 (0: off), got {steps!r}")
    minutes = _scalar(src, "checkpoint.every_minutes",
                      table.get("every_minutes", CheckpointConfig.every_minutes), float)
    if minutes < 0:
        raise _err(src, "checkpoint.every_minutes", f"must be >= 0 (0: off), got {minutes!r}")
    return CheckpointConfig(every_steps=steps, every_minutes=minutes)


def _probe_list(src, path, value):
    if value is None:
        return []
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise _err(src, path, "expected an array of tables ([[%s]])" % path)
    return value


def _parse_probes(src, table, scene: Scene) -> Probes:
    """[probes]: every, [[probes.pressure]], [[probes.gauge]], [[probes.section]]."""
    if table is None:
        return Probes()
    _check_keys(src, "probes", table, {"every", "pressure", "gauge", "section"})
    every = table.get("every", 1)
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise _err(src, "probes.every", f"expected a whole number of steps >= 1, got {every!r}")
    dim, size = scene.dim, scene.tank_size
    names = set()

    def name_of(path, t, default):
        n = _scalar(src, f"{path}.name", t.get("name", default), str)
        if n in names:
            raise _err(src, f"{path}.name", f"{n!r} is already the name of another probe")
        names.add(n)
        return n

    def body_of(path, t):
        k = t.get("body", -1)
        if isinstance(k, bool) or not isinstance(k, int) or not -1 <= k < len(scene.bodies):
            raise _err(src, f"{path}.body", f"expected the index of a [[body]] (0 to "
                       f"{len(scene.bodies) - 1}), got {k!r}" if scene.bodies else
                       f"the scene has no [[body]], got {k!r}")
        return k

    def in_tank(path, pos, axes):
        for d in axes:
            top = scene.domain_top if d == dim - 1 else size[d]
            if not 0.0 <= pos[d] <= top:
                raise _err(src, f"{path}.position", f"outside the tank along axis {d}: "
                           f"{pos[d]} not within [0, {top}]")

    pressure = []
    for i, t in enumerate(_probe_list(src, "probes.pressure", table.get("pressure"))):
        path = f"probes.pressure[{i}]"
        _check_keys(src, path, t, {"name", "position", "body", "offset"})
        if "position" not in t:
            raise _err(src, f"{path}.position", "missing (required)")
        pos = _vector(src, f"{path}.position", t["position"], dim)
        k = body_of(path, t)
        offset = _scalar(src, f"{path}.offset", t.get("offset", 0.0), float)
        if offset < 0:
            raise _err(src, f"{path}.offset", f"must be >= 0, got {offset}")
        if k < 0:
            if "offset" in t:
                raise _err(src, f"{path}.offset", "only for a probe on a body (give body)")
            in_tank(path, pos, range(dim))
        else:
            shape = scene.bodies[k].shape
            local = np.asarray(pos, float) - shape.origin
            d = float(shape.distance(local[:, None])[0])
            tol = 0.05 * max(shape.extents)
            if abs(d) > tol:
                raise _err(src, f"{path}.position", f"{abs(d):.4g} m from the surface of body "
                           f"{k} (a body probe sits on its surface, within {tol:.3g} m)")
        pressure.append(PressureProbe(name_of(path, t, f"p{i}"), pos, k, offset))
    gauges = []
    for i, t in enumerate(_probe_list(src, "probes.gauge", table.get("gauge"))):
        path = f"probes.gauge[{i}]"
        _check_keys(src, path, t, {"name", "position"})
        if "position" not in t:
            raise _err(src, f"{path}.position", "missing (required)")
        pos = _vector(src, f"{path}.position", t["position"], dim - 1,
                      what="x" if dim == 2 else "x, y")
        in_tank(path, pos, range(dim - 1))
        from sph_engine.options import support_factor
        reach = support_factor(scene.sph.kernel_id) * scene.sph.h
        for d in range(dim - 1):  # the colour sum of the fluid alone halves at a wall
            if min(pos[d], size[d] - pos[d]) < reach:
                raise _err(src, f"{path}.position", f"{pos[d]} is within the kernel support "
                           f"({reach:.4g} m) of a wall along axis {d}, where a gauge cannot read "
                           f"the level; keep it {reach:.4g} m from the walls")
        gauges.append(Gauge(name_of(path, t, f"g{i}"), pos))
    sections = []
    for i, t in enumerate(_probe_list(src, "probes.section", table.get("section"))):
        path = f"probes.section[{i}]"
        _check_keys(src, path, t, {"name", "body", "axis", "min", "max"})
        for req in ("body", "axis", "min", "max"):
            if req not in t:
                raise _err(src, f"{path}.{req}", "missing (required)")
        k = body_of(path, t)
        if k < 0:
            raise _err(src, f"{path}.body", "a section belongs to a body (0 or above)")
        axis = _scalar(src, f"{path}.axis", t["axis"], str, ("x", "z") if dim == 2 else ("x", "y", "z"))
        lo, hi = (_scalar(src, f"{path}.{e}", t[e], float) for e in ("min", "max"))
        if not lo < hi:
            raise _err(src, path, f"min = {lo} must be below max = {hi}")
        shape = scene.bodies[k].shape
        a = {"x": 0, "y": 1, "z": 2}[axis] if dim == 3 else {"x": 0, "z": 1}[axis]
        blo, bhi = (float(np.asarray(v)[a] + shape.origin[a]) for v in shape.bounds)
        if hi <= blo or lo >= bhi:
            raise _err(src, path, f"[{lo}, {hi}] along {axis} misses body {k}, which spans "
                       f"[{blo:.4g}, {bhi:.4g}] in its shape's coordinates")
        sections.append(Section(name_of(path, t, f"s{i}"), k, axis, lo, hi))
    return Probes(every, tuple(pressure), tuple(gauges), tuple(sections))


def _parse_rotor(src, table, has_body):
    if table is None:
        return None
    if not isinstance(table, dict):
        raise _err(src, "rotor", "expected a table")
    if not has_body:
        raise _err(src, "rotor", "a rotor needs a [[body]] to act on")
    table = dict(table)
    model = _scalar(src, "rotor.model", table.pop("model", "constant-fraction"), str)
    if model.startswith("fmu:"):  # an FMU's path is relative to the scene file
        model = "fmu:" + str((Path(_base_dir(src)) / Path(model[4:]).expanduser()).resolve())
    hub = _vector(src, "rotor.hub", table.pop("hub"), 3) if "hub" in table else (0.0, 0.0, 0.0)
    cfg = RotorConfig(model=model, params=tuple(sorted(table.items())), hub=hub)
    from rotor import RotorModelError, make_model
    try:  # the model validates its own parameters; a weight is all it may need to start
        make_model(model, cfg.param_dict)
    except RotorModelError as e:
        raise _err(src, "rotor", str(e)) from None
    return cfg


def _builtin_dir():
    return resources.files("services.scene") / SCENES_DIR


def _shape_value(src, path, kind, value, dim):
    """A shape key's value, checked by the kind the shape declares (sph_engine/shapes.py)."""
    if kind == "vector":
        return _vector(src, path, value, dim)
    if kind == "vector3":
        return _vector(src, path, value, 3)
    if kind == "positive":
        v = _scalar(src, path, value, float)
        if v <= 0:
            raise _err(src, path, f"must be positive, got {v}")
        return v
    if kind == "number":
        return _scalar(src, path, value, float)
    if kind == "flag":
        if not isinstance(value, bool):
            raise _err(src, path, f"expected true or false, got {value!r}")
        return value
    if kind == "points":
        if not isinstance(value, list) or not value:
            raise _err(src, path, f"expected a list of [x, z] points, got {value!r}")
        return tuple(_vector(src, f"{path}[{i}]", v, 2) for i, v in enumerate(value))
    if kind == "units":
        from sph_engine.mesh_particles import UNITS
        return _scalar(src, path, value, str, tuple(UNITS))
    v = _scalar(src, path, value, str)
    if kind == "file":  # relative to the scene file (built-in scenes: to their folder)
        f = Path(v)
        if not f.is_absolute():
            base = Path(src).parent if Path(src).is_file() else Path(str(_builtin_dir()))
            f = base / f
        # absolute: the scene written into a run folder or a log loads again from anywhere
        return os.path.abspath(f)
    return v


def _parse_shape(src, path, b, dim):
    name = _scalar(src, f"{path}.shape", b.get("shape", "box"), str, tuple(SHAPES))
    cls = SHAPES[name]
    for k in b:  # a key of another shape is named as such
        owners = [n for n, c in SHAPES.items() if k in c.keys and k not in cls.keys]
        if owners and k not in _BODY_KEYS:
            raise _err(src, f"{path}.{k}", f"only for shape = {' or '.join(repr(o) for o in owners)}")
    _check_keys(src, path, b, _BODY_KEYS | set(cls.keys))
    values = {k: _shape_value(src, f"{path}.{k}", spec[0], b[k], dim)
              for k, spec in cls.keys.items() if k in b}
    try:
        shape = cls.from_keys(dim, values)
    except ShapeError as e:
        raise _err(src, f"{path}.{e.key}", str(e)) from None
    if getattr(shape, "repaired", ""):  # said once, where the scene is read
        import sys
        print(f"ditch: note: {src}: {path}.file: {shape.repaired}", file=sys.stderr)
    return shape


_BODY_KEYS = {f.name for f in dataclasses.fields(BodyConfig)}  # every shape takes these


def _parse_bodies(src, tables, tank_size) -> tuple:
    if not isinstance(tables, list):
        raise _err(src, "body", "expected an array of tables ([[body]])")
    dim = len(tank_size)
    out = []
    for i, b in enumerate(tables):
        path = f"body[{i}]"
        if not isinstance(b, dict):
            raise _err(src, path, f"expected a table, got {type(b).__name__}")
        shape = _parse_shape(src, path, b, dim)
        if "center" not in b:
            raise _err(src, f"{path}.center", "missing (required)")
        center = _vector(src, f"{path}.center", b["center"], dim)
        pitch = b.get("pitch", 0.0)
        if isinstance(pitch, bool) or not isinstance(pitch, (int, float)):
            raise _err(src, f"{path}.pitch", f"expected a number of degrees, got {pitch!r}")
        lo, hi = shape.bounds_at(pitch_rotation(float(pitch), dim))  # as it will start
        for d in range(dim):
            if center[d] + lo[d] < 0 or center[d] + hi[d] > (tank_size[d] if d < dim - 1 else math.inf):
                raise _err(src, path, f"the body does not fit in the tank along axis {d}")
        density = _scalar(src, f"{path}.density", b.get("density", 0.0), float)
        mass = _scalar(src, f"{path}.mass", b.get("mass", 0.0), float)
        if (density > 0) == (mass > 0):
            raise _err(src, path, "give exactly one of density or mass, positive")
        fixed = b.get("fixed", [])
        if not isinstance(fixed, list) or any(f not in DOFS[dim] for f in fixed):
            raise _err(src, f"{path}.fixed", f"expected a list of {', '.join(DOFS[dim])}, got {fixed!r}")
        motion, prescribed = _parse_motion(src, path, b, dim)
        vel = _vector(src, f"{path}.velocity", b["velocity"], dim) if "velocity" in b else \
            ((0.0,) * dim if motion == "free" else ())
        added = _scalar(src, f"{path}.added_mass", b.get("added_mass", 0.0), float)
        if added < 0:
            raise _err(src, f"{path}.added_mass", f"must be >= 0, got {added}")
        inertia = ()
        if "inertia" in b:
            inertia = _vector(src, f"{path}.inertia", b["inertia"])
            if len(inertia) not in (3, 9):
                raise _err(src, f"{path}.inertia", f"expected 3 (principal) or 9 entries, got {len(inertia)}")
        acc = []
        accs = b.get("accelerometers", [])
        if not isinstance(accs, list):
            raise _err(src, f"{path}.accelerometers", "expected a list of {name, position} tables")
        for j, a in enumerate(accs):
            _check_keys(src, f"{path}.accelerometers[{j}]", a, {"name", "position"})
            if "position" not in a:
                raise _err(src, f"{path}.accelerometers[{j}].position", "missing (required)")
            acc.append((_scalar(src, f"{path}.accelerometers[{j}].name", a.get("name", f"acc{j}"), str),
                        _vector(src, f"{path}.accelerometers[{j}].position", a["position"], 3)))
        cfg = BodyConfig(shape=shape, center=center, density=density, mass=mass, velocity=vel,
                         fixed=tuple(fixed), added_mass=added, inertia=inertia,
                         pitch=float(pitch), accelerometers=tuple(acc), motion=motion,
                         prescribed=prescribed)
        try:  # the mass properties exist (a bad inertia is named now, not in a service)
            shape.mass_properties(cfg.body_mass, inertia or None)
        except ShapeError as e:
            raise _err(src, f"{path}.{e.key}", str(e)) from None
        out.append(cfg)
    return tuple(out)


MOTIONS = ("free", "fixed", "prescribed")
SIGNALS = {"velocity": "CG velocity [m/s]", "displacement": "CG displacement from center [m]",
           "pitch": "pitch change from the initial pitch [deg]"}


def _base_dir(src) -> str:
    return str(Path(src).resolve().parent) if Path(src).is_file() else str(Path.cwd())


def _parse_motion(src, path, b, dim):
    """motion = "free" | "fixed" | "prescribed"; prescribed = { velocity | displacement, pitch },
    each a constant, { table = [[t, ...], ...] }, { file = "rows.csv" } or "module:function"."""
    motion = _scalar(src, f"{path}.motion", b.get("motion", "free"), str, MOTIONS)
    spec = b.get("prescribed")
    if motion != "free" and "velocity" in b:
        raise _err(src, f"{path}.velocity", f"a {motion} body's velocity comes from its motion"
                   + (" (prescribed)" if motion == "prescribed" else " (zero)") + "; remove this key")
    if motion != "free" and b.get("fixed"):
        raise _err(src, f"{path}.fixed", f"holds degrees of freedom of a free body; a {motion} "
                   "body moves only as its motion says")
    if motion != "prescribed":
        if spec is not None:
            raise _err(src, f"{path}.prescribed", f"only with motion = \"prescribed\" (this body "
                       f"is {motion!r})")
        return motion, ()
    if spec is None:
        raise _err(src, f"{path}.prescribed", "missing (required for motion = \"prescribed\"): "
                   "give velocity or displacement, and/or pitch")
    _check_keys(src, f"{path}.prescribed", spec, set(SIGNALS))
    if "velocity" in spec and "displacement" in spec:
        raise _err(src, f"{path}.prescribed", "give velocity or displacement, not both")
    if not spec:
        raise _err(src, f"{path}.prescribed", "empty: give velocity or displacement, and/or pitch")
    out = []
    for name in ("velocity", "displacement", "pitch"):
        if name in spec:
            n = 1 if name == "pitch" else dim
            where = f"{path}.prescribed.{name}"
            form, data, at0 = _signal(src, where, spec[name], n, _base_dir(src))
            # the particles are laid out, and the fluid cut, at center and pitch: a
            # displacement or pitch change must start from zero, or the body jumps into the water
            if name != "velocity" and np.abs(at0).max() > 1e-12:
                raise _err(src, where, f"must be 0 at t = 0 (it is {at0.tolist()}); put the "
                           f"starting {'position in center' if name == 'displacement' else 'attitude in pitch'}")
            out.append((name, form, data))
    return motion, tuple(out)


def _signal(src, path, value, n, base):
    """(form, data) of a signal: n numbers; a table of rows [t, n numbers] strictly increasing
    in t; a CSV file of such rows; or "module:function" (imported now, and called at t = 0)."""
    if isinstance(value, str):
        from rigid_body.motion import from_callable
        f, spec = import_callable(src, path, value, base)
        try:
            at0 = from_callable(f, n).value(0.0)
        except Exception as e:
            raise _err(src, path, f"{value} cannot give the motion: {e}") from None
        return "callable", spec, at0
    if isinstance(value, dict):
        _check_keys(src, path, value, {"table", "file"})
        if len(value) != 1:
            raise _err(src, path, "give one of table or file")
        if "file" in value:
            f = Path(_scalar(src, f"{path}.file", value["file"], str))
            f = f if f.is_absolute() else Path(base) / f
            try:
                rows = np.loadtxt(f, delimiter=",", ndmin=2, comments="#")
            except (OSError, ValueError) as e:
                raise _err(src, f"{path}.file", f"{f}: cannot read rows of numbers: {e}") from None
            rows = [list(r) for r in rows]
            where = f"{path}.file ({f})"
        else:
            rows = value["table"]
            where = f"{path}.table"
            if not isinstance(rows, list):
                raise _err(src, where, "expected a list of rows [t, values...]")
        table = tuple(_vector(src, f"{where}[{i}]", r, n + 1, what="rows [t, values...]")
                      for i, r in enumerate(rows))
        if len(table) < 2:
            raise _err(src, where, "expected at least two rows [t, values...]")
        t = [r[0] for r in table]
        for i in range(1, len(t)):
            if not t[i] > t[i - 1]:
                raise _err(src, where, f"time is not increasing: row {i} has t = {t[i]} after "
                           f"t = {t[i - 1]}")
        rows = np.asarray(table, float)
        return "table", table, np.array([np.interp(0.0, rows[:, 0], rows[:, j]) for j in range(1, n + 1)])
    if n == 1 and not isinstance(value, list):
        v = (_scalar(src, path, value, float),)
    else:
        v = _vector(src, path, value, n, what="values")
    return "constant", v, np.asarray(v)


def import_callable(src, path, spec: str, base: str):
    """The function named "module:function" or "file.py:function" -> (function, the spec that
    finds it again from anywhere). A module or file in the scene's folder `base` is loaded from
    that file (before sys.path: a scene's `wave.py` is not the standard library's) and the spec
    becomes its absolute "path/to/file.py:function"; other modules are imported from sys.path."""
    import importlib
    import importlib.util
    mod, sep, attr = spec.rpartition(":")
    if not sep or not mod or not attr:
        raise _err(src, path, f"{spec!r}: expected \"module:function\" or \"file.py:function\"")
    if mod.endswith(".py"):
        file = Path(mod) if Path(mod).is_absolute() else Path(base or ".") / mod
    else:
        file = Path(base or ".") / (mod.replace(".", "/") + ".py")
    try:
        if file.is_file():
            name = f"ditch_motion_{abs(hash(str(file.resolve())))}"
            loader = importlib.util.spec_from_file_location(name, file)
            obj = importlib.util.module_from_spec(loader)
            loader.loader.exec_module(obj)
            resolved = f"{file.resolve()}:{attr}"
        elif mod.endswith(".py"):
            raise _err(src, path, f"{file}: no such file")
        else:
            obj = importlib.import_module(mod)
            resolved = spec
    except SceneError:
        raise
    except Exception as e:
        raise _err(src, path, f"cannot import module {mod!r}: {type(e).__name__}: {e}") from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise _err(src, path, f"module {mod!r} has no {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise _err(src, path, f"{spec} is not callable")
    return obj, resolved


def available_memory() -> int:
    """Bytes of memory available to a new run (psutil: MemAvailable on Linux, the equivalent
    elsewhere)."""
    import psutil
    return int(psutil.virtual_memory().available)


def check_memory(scene: Scene) -> None:
    n, cells = scene.particle_estimate(), scene.cell_estimate()
    need = n * BYTES_PER_PARTICLE[scene.dim] + cells * BYTES_PER_CELL
    if scene.sph.verlet_list:  # int32 neighbour indices, at most this many per particle
        need += n * 4 * scene.sph.list_neighbours
    have = available_memory()
    if need > 0.8 * have:
        raise SceneError(
            f"{scene.source}: sph.dp: dp = {scene.sph.dp} m gives about {n:,} particles and "
            f"{cells:,} neighbour cells, needing ~{need / 2**30:.1f} GiB; only "
            f"{have / 2**30:.1f} GiB is available. Use a larger dp.")


def builtin_scenes() -> dict:
    """name -> path of the scenes shipped in the package."""
    root = _builtin_dir()
    return {Path(str(p)).stem: Path(str(p)) for p in root.iterdir() if str(p).endswith(".toml")}


def load_scene(name_or_path: str, overrides: Optional[dict] = None) -> Scene:
    """A built-in scene by name, or a TOML file by path. `overrides` maps "table.key" to a value
    (e.g. {"sph.dp": 0.01}) and is validated like the file."""
    builtin = builtin_scenes()
    path = builtin.get(name_or_path) or Path(name_or_path)
    if not path.is_file():
        raise SceneError(f"{name_or_path}: no such scene file or built-in scene "
                         f"(built-in: {', '.join(sorted(builtin))})")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise SceneError(f"{path}: not valid TOML: {e}") from None
    except (UnicodeDecodeError, OSError) as e:
        raise SceneError(f"{path}: cannot be read as a TOML text file: {e}") from None
    for key, value in (overrides or {}).items():
        table, _, leaf = key.rpartition(".")
        target = data
        for part in filter(None, table.split(".")):
            target = target.setdefault(part, {})
            if not isinstance(target, dict):
                raise SceneError(f"{path}: --set {key}: {part!r} is not a table (set "
                                 f"{key.rsplit('.', 1)[0]} as a whole, e.g. [..] for a list)")
        target[leaf] = value
    return parse_scene(data, str(path) if name_or_path not in builtin else name_or_path)


