"""The flight side of a scene: [controller] (a flight controller on the rotor) and [airframe]
(fuselage aerodynamics on the body). Each key is checked here or by the model it configures;
errors name the key."""
import math

from .model import AirframeConfig, ControllerConfig, SceneError

AIRFRAME_KEYS = {"drag_area", "lift_slope_area", "center", "forward", "up", "wind", "rho_air"}


def _err(src, path, msg):
    return SceneError(f"{src}: {path}: {msg}")


def _vec3(src, path, value, nonneg=False, nonzero=False):
    if not (isinstance(value, (list, tuple)) and len(value) == 3 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)):
        raise _err(src, path, f"expected 3 finite numbers, got {value!r}")
    if nonneg and any(v < 0 for v in value):
        raise _err(src, path, f"must not be negative, got {value}")
    if nonzero and not any(value):
        raise _err(src, path, "must not be the zero vector")
    return tuple(float(v) for v in value)


def parse_airframe(src, table, scene) -> AirframeConfig:
    if not isinstance(table, dict):
        raise _err(src, "airframe", "expected a table ([airframe])")
    if not scene.bodies:
        raise _err(src, "airframe", "fuselage aerodynamics need a [[body]] to act on")
    if scene.dim != 3:
        raise _err(src, "airframe", "fuselage aerodynamics need a 3D scene")
    unknown = set(table) - AIRFRAME_KEYS
    if unknown:
        raise _err(src, "airframe", f"unknown key(s) {', '.join(sorted(unknown))} "
                   f"(known: {', '.join(sorted(AIRFRAME_KEYS))})")
    if "drag_area" not in table:
        raise _err(src, "airframe.drag_area", "missing (required): C_D S along body x, y, z [m^2]")
    out = {"drag_area": _vec3(src, "airframe.drag_area", table["drag_area"], nonneg=True)}
    for k in ("center", "wind"):
        if k in table:
            out[k] = _vec3(src, f"airframe.{k}", table[k])
    for k in ("forward", "up"):
        if k in table:
            v = _vec3(src, f"airframe.{k}", table[k], nonzero=True)
            n = math.sqrt(sum(c * c for c in v))
            out[k] = tuple(c / n for c in v)
    f, u = out.get("forward", (1.0, 0.0, 0.0)), out.get("up", (0.0, 0.0, 1.0))
    if abs(sum(a * b for a, b in zip(f, u))) > 1e-6:
        raise _err(src, "airframe", f"forward {list(f)} and up {list(u)} must be perpendicular")
    for k, lo in (("lift_slope_area", None), ("rho_air", 0.0)):
        if k in table:
            v = table[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise _err(src, f"airframe.{k}", f"expected a number, got {v!r}")
            if lo is not None and not v > lo:
                raise _err(src, f"airframe.{k}", f"must be positive, got {v}")
            out[k] = float(v)
    return AirframeConfig(**out)


def parse_controller(src, table, scene) -> ControllerConfig:
    if not isinstance(table, dict):
        raise _err(src, "controller", "expected a table ([controller])")
    if scene.rotor is None:
        raise _err(src, "controller", "a flight controller flies the rotor: add a [rotor]")
    from rotor import RotorModelError, make_model
    from rotor.controller import Controller
    try:
        model = make_model(scene.rotor.model, scene.rotor.param_dict)
    except RotorModelError as e:  # pragma: no cover - the [rotor] check came first
        raise _err(src, "rotor", str(e)) from None
    if not getattr(model, "accepts_controls", False):
        raise _err(src, "controller", f"rotor model {scene.rotor.model!r} takes no controls: use "
                   f"shaft-rotor, or an FMU with collective / cyclic_long / cyclic_lat inputs")
    if table.get("trim", True) is True and hasattr(model, "save_state"):
        raise _err(src, "controller.trim", f"the trim at the start steps the rotor model, and "
                   f"{scene.rotor.model!r} keeps state between steps: set trim = false (the "
                   f"integrators then start at zero)")
    try:
        Controller().initialise(dict(table))
    except (ValueError, TypeError) as e:
        raise _err(src, "controller", str(e).removeprefix("controller: ")) from None
    return ControllerConfig(params=tuple(sorted((k, tuple(v) if isinstance(v, list) else v)
                                                for k, v in table.items())))


AXIS_TABLES = ("rotor", "airframe", "controller")


def unify_axes(src, data, scene):
    """One nose (forward) and one up axis, body axes, for the rotor, the airframe and the
    controller: given in any of their tables (normalised), the same where given in several (an
    error names both), the others take it. Returns the scene with every table holding them."""
    import dataclasses
    import numpy as np
    axes = {}
    for key in ("forward", "up"):
        given = []
        for table in AXIS_TABLES:
            t = data.get(table)
            if isinstance(t, dict) and key in t:
                v = np.asarray(_vec3(src, f"{table}.{key}", t[key], nonzero=True))
                given.append((table, v / np.linalg.norm(v)))
        for (ta, a), (tb, b) in zip(given, given[1:]):
            if float(np.abs(a - b).max()) > 1e-9:
                raise _err(src, f"{tb}.{key}", f"{b.round(6).tolist()} differs from {ta}.{key} = "
                           f"{a.round(6).tolist()}: the fuselage has one {key} axis (give it once)")
        axes[key] = tuple(float(c) for c in given[0][1]) if given else None
    if axes["forward"] is None and axes["up"] is None:
        return scene
    f = np.asarray(axes["forward"] or (1.0, 0.0, 0.0))
    u = np.asarray(axes["up"] or (0.0, 0.0, 1.0))
    if abs(float(f @ u)) > 1e-6:
        raise _err(src, "forward", f"forward {f.round(6).tolist()} and up {u.round(6).tolist()} "
                   f"must be perpendicular")
    f, u = tuple(float(c) for c in f), tuple(float(c) for c in u)
    out = {}
    if scene.rotor is not None and scene.rotor.model == "shaft-rotor":
        params = dict(scene.rotor.params) | {"forward": f, "up": u}
        out["rotor"] = dataclasses.replace(scene.rotor, params=tuple(sorted(params.items())))
    if scene.airframe is not None:
        out["airframe"] = dataclasses.replace(scene.airframe, forward=f, up=u)
    if scene.controller is not None:
        params = dict(scene.controller.params) | {"forward": f, "up": u}
        out["controller"] = dataclasses.replace(scene.controller, params=tuple(sorted(params.items())))
    return dataclasses.replace(scene, **out)
