"""The resolved scene back to TOML (tomli-w): `ditch scene show`, and the scene recorded in every
log's metadata. Loading the text again gives the same scene."""
import dataclasses

import tomli_w

from .model import BodyConfig, Scene

_DERIVED_SPH = ("dim", "gravity", "rho_bounds", "body_boundary", "still_water_level", "water_depth",
                "reach", "boundary_method")  # set from other tables, not [sph] keys


def scene_to_dict(scene: Scene) -> dict:
    """The resolved scene as plain TOML-able data; loading it again gives the same scene."""
    sph = {k: v for k, v in dataclasses.asdict(scene.sph).items()
           if v is not None and k not in _DERIVED_SPH}
    out = {
        "name": scene.name, "description": scene.description,
        "gravity": list(scene.sph.gravity), "domain_top": scene.domain_top,
        "tank": {"size": list(scene.tank_size)},
        "boundary": dataclasses.asdict(scene.boundary),
        "sph": sph,
        "time": dataclasses.asdict(scene.time),
        "fluid": [{"min": list(b.min), "max": list(b.max)} for b in scene.fluid],
    }
    if scene.rotor:
        out["rotor"] = {"model": scene.rotor.model, "hub": list(scene.rotor.hub)} | scene.rotor.param_dict
    if scene.bodies:
        out["body"] = [body_dict(b) for b in scene.bodies]
    if scene.waves is not None:
        out["waves"] = waves_dict(scene.waves)
    if scene.controller is not None:
        out["controller"] = {k: _plain(v) for k, v in scene.controller.params}
    if scene.airframe is not None:
        out["airframe"] = {k: _plain(v) for k, v in dataclasses.asdict(scene.airframe).items()}
    if scene.checkpoint != type(scene.checkpoint)():
        out["checkpoint"] = dataclasses.asdict(scene.checkpoint)
    if scene.probes:
        pr = scene.probes
        out["probes"] = {"every": pr.every}
        for key, items in (("pressure", pr.pressure), ("gauge", pr.gauges), ("section", pr.sections)):
            if items:
                out["probes"][key] = [{k: _plain(v) for k, v in dataclasses.asdict(x).items()
                                       if not ((k == "body" and v == -1) or (k == "offset" and v == 0.0))}
                                      for x in items]
    return out


_WAVE_INPUT = {"height": ("height", "period", "length"), "sea_state": ("sea_state", "scale", "steepness"),
               "stroke": ()}


def waves_dict(w) -> dict:
    """The [waves] keys as given (the wave's form, its options that differ from the defaults)
    and the absorber's resolved zone."""
    from .model import WavesConfig
    form = "stroke" if w.series else "sea_state" if w.sea_state else "height"
    out = {"maker": w.maker, "position": w.position}
    out |= {k: getattr(w, k) for k in _WAVE_INPUT[form] if getattr(w, k)}
    if w.series:  # inline: the recorded scene needs no file (a resumed or replayed run)
        out["stroke"] = _plain(w.series)
    for k in ("ramp", "order", "phase", "crest", "start"):
        if getattr(w, k) != getattr(WavesConfig, k) and not (form == "stroke" and k != "start"):
            out[k] = _plain(getattr(w, k))
    out["absorber"] = w.absorber
    if w.damping:
        out["damping"] = dict(zip(("start", "end", "strength"), w.damping))
    if w.beach:
        out["beach"] = dict(zip(("start", "slope"), w.beach))
    return out


def _plain(v):
    if isinstance(v, (tuple, list)):
        return [_plain(x) for x in v]
    return v


def body_dict(b: BodyConfig) -> dict:
    """A body's scene keys: its shape's, then the common ones that differ from the defaults."""
    out = {"shape": b.shape.name} | {k: _plain(v) for k, v in b.shape.to_keys().items()}
    for f in dataclasses.fields(b):
        v = getattr(b, f.name)
        if f.name == "shape" or v == f.default:
            continue
        if f.name == "accelerometers":
            v = [{"name": n, "position": list(p)} for n, p in v]
        if f.name == "prescribed":
            v = {name: _signal_value(form, data) for name, form, data in v}
        out[f.name] = _plain(v)
    return out


def _signal_value(form, data):
    if form == "table":
        return {"table": _plain(data)}
    if form == "constant":
        return data[0] if len(data) == 1 else list(data)
    return data  # "module:function"


def describe(scene: Scene) -> str:
    """What the scene resolves to, as TOML comment lines."""
    return (f"# resolved: {scene.dim}D, h = {scene.sph.h:.6g} m, {scene.wall_layers} wall "
            f"layers, ~{scene.particle_estimate():,} particles\n")


def to_toml(data: dict) -> str:
    return tomli_w.dumps(data)
