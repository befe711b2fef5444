"""The [waves] table: which wave, made how, absorbed how; every wave that cannot be made is
refused here, naming the key (a breaking wave, a stroke the tank cannot hold, a wave the
particles cannot resolve)."""
import math

import numpy as np

from sph_engine import waves as wv

from .model import SceneError, WavesConfig

KEYS = {"maker", "height", "period", "length", "sea_state", "scale", "steepness", "file", "stroke",
        "position", "ramp", "order", "phase", "crest", "start", "absorber", "damping", "beach"}
ABSORBERS = ("damping", "beach", "none")
STARTS = ("still", "waves")


def _err(src, key, msg):
    return SceneError(f"{src}: waves.{key}: {msg}")


def _number(src, key, value, positive=False, non_negative=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _err(src, key, f"expected a finite number, got {value!r}")
    value = float(value)
    if positive and not value > 0:
        raise _err(src, key, f"must be positive, got {value!r}")
    if non_negative and value < 0:
        raise _err(src, key, f"must be >= 0, got {value!r}")
    return value


def _table(src, key, value, known):
    if not isinstance(value, dict):
        raise _err(src, key, f"expected a table {{{', '.join(sorted(known))}}}, got {value!r}")
    for k in value:
        if k not in known:
            raise _err(src, f"{key}.{k}", f"unknown key (known: {', '.join(sorted(known))})")
    return value


def _series(src, file, base):
    from pathlib import Path
    f = Path(file)
    f = f if f.is_absolute() else Path(base) / f
    try:
        rows = np.loadtxt(f, delimiter=",", ndmin=2, comments="#")
    except (OSError, ValueError) as e:
        raise _err(src, "file", f"{f}: cannot read rows of numbers (t, X): {e}") from None
    if rows.shape[1] != 2 or rows.shape[0] < 2:
        raise _err(src, "file", f"{f}: expected at least two rows of two numbers (t [s], X [m]), "
                   f"got {rows.shape[0]} rows of {rows.shape[1]}")
    if not np.all(np.isfinite(rows)):
        raise _err(src, "file", f"{f}: a value is not a finite number")
    bad = np.flatnonzero(np.diff(rows[:, 0]) <= 0)
    if bad.size:
        raise _err(src, "file", f"{f}: time is not increasing at row {bad[0] + 1}")
    return str(f.resolve()), tuple(tuple(float(v) for v in r) for r in rows)


def _rows(src, key, rows):
    """An inline stroke: [[t, X], ...] with t strictly increasing."""
    if not (isinstance(rows, list) and len(rows) >= 2 and all(isinstance(r, list) and len(r) == 2
                                                               for r in rows)):
        raise _err(src, key, "expected at least two rows [t, X]")
    out = tuple((_number(src, f"{key}[{i}][0]", r[0]), _number(src, f"{key}[{i}][1]", r[1]))
                for i, r in enumerate(rows))
    for i in range(1, len(out)):
        if not out[i][0] > out[i - 1][0]:
            raise _err(src, key, f"time is not increasing at row {i}")
    return out


def _depth(src, fluid, position):
    """The still water depth: the top of the water at the paddle, which must stand on the floor."""
    at = [b for b in fluid if abs(b.min[0] - position) < 1e-9 and abs(b.min[-1]) < 1e-9]
    if not at:
        raise _err(src, "position", f"no [[fluid]] block stands on the floor against the paddle's "
                   f"face (min = [{position}, ..., 0]): the still water depth is that block's top")
    return at[0].max[-1]


def parse_waves(src, table, *, tank_size, fluid, dp, wall_layers, t_end, gravity, base) -> WavesConfig:
    """A WavesConfig from the [waves] table, checked against the tank, the water and dp."""
    if not isinstance(table, dict):
        raise SceneError(f"{src}: waves: expected a table ([waves])")
    for k in table:
        if k not in KEYS:
            raise _err(src, k, f"unknown key (known: {', '.join(sorted(KEYS))})")
    g = -gravity[-1]
    if any(abs(c) > 1e-12 for c in gravity[:-1]) or not g > 0:
        raise SceneError(f"{src}: waves: waves need gravity down the vertical axis (the last), got "
                         f"gravity = {list(gravity)}")
    maker = table.get("maker", "piston")
    if maker not in wv.MAKERS:
        raise _err(src, "maker", f"{maker!r} is not one of {', '.join(wv.MAKERS)}")
    forms = [f for f in ("height", "sea_state", "file", "stroke") if f in table]
    if len(forms) != 1:
        raise _err(src, forms[1] if len(forms) > 1 else "height",
                   "give the wave one way: height with period or length; sea_state (with scale, "
                   "steepness); or the paddle's stroke as rows t, X (file, or stroke = [[t, X], ...])")
    left = min(b.min[0] for b in fluid)
    position = _number(src, "position", table.get("position", left))
    behind = [i for i, b in enumerate(fluid) if b.min[0] < position - 1e-9]
    if behind:
        raise _err(src, "position", f"fluid[{behind[0]}] starts at x = {fluid[behind[0]].min[0]}, "
                   f"behind the paddle's face at {position}: start the water at the paddle")
    depth = _depth(src, fluid, position)
    values = dict(maker=maker, position=position, depth=depth, g=g)
    if "height" in table:
        values["height"] = _number(src, "height", table["height"], positive=True)
        given = [k for k in ("period", "length") if k in table]
        if len(given) != 1:
            raise _err(src, "period", "give the period or the wavelength (one of them) with height")
        values[given[0]] = _number(src, given[0], table[given[0]], positive=True)
        for k in ("sea_state", "scale", "steepness"):
            if k in table:
                raise _err(src, k, "only with sea_state (this wave is given by its height)")
    elif "sea_state" in table:
        s = table["sea_state"]
        if isinstance(s, bool) or not isinstance(s, int):
            raise _err(src, "sea_state", f"expected a WMO sea state code (a whole number), got {s!r}")
        if s not in wv.WMO_HS or s == 0:
            raise _err(src, "sea_state", f"WMO sea state {s} has no wave here: give 1 to "
                       f"{max(wv.WMO_HS)} (0 is calm water: leave out [waves])")
        values["sea_state"] = s
        values["scale"] = _number(src, "scale", table.get("scale", 1.0), positive=True)
        values["steepness"] = _number(src, "steepness", table.get("steepness", wv.DEFAULT_STEEPNESS),
                                      positive=True)
        for k in ("period", "length"):
            if k in table:
                raise _err(src, k, "a sea state's wave has its own period (give steepness)")
    else:
        if "stroke" in table:  # inline (how a resolved scene is written: it needs no file)
            values["series"] = _rows(src, "stroke", table["stroke"])
        else:
            if not isinstance(table["file"], str):
                raise _err(src, "file", f"expected a file name, got {table['file']!r}")
            values["file"], values["series"] = _series(src, table["file"], base)
        for k in ("period", "length", "scale", "steepness", "ramp", "phase", "crest", "order"):
            if k in table:
                raise _err(src, k, f"not with {forms[0]} (the time series is the whole motion)")
    regular = "file" not in values
    values["ramp"] = _number(src, "ramp", table.get("ramp", 2.0), non_negative=True)
    order = table.get("order", 1)
    if order not in (1, 2) or isinstance(order, bool):
        raise _err(src, "order", f"expected 1 or 2, got {order!r}")
    if order == 2 and maker != "piston":
        raise _err(src, "order", "the second-order correction (Madsen 1971) is for the piston; "
                   "the flap makes first-order motion only here")
    values["order"] = order
    if "phase" in table and "crest" in table:
        raise _err(src, "crest", "give phase or crest, not both")
    if "phase" in table:
        values["phase"] = _number(src, "phase", table["phase"])
    if "crest" in table:
        c = table["crest"]
        if not (isinstance(c, list) and len(c) == 2):
            raise _err(src, "crest", f"expected [x, t]: a crest at x [m] at time t [s], got {c!r}")
        values["crest"] = (_number(src, "crest[0]", c[0]), _number(src, "crest[1]", c[1]))
    start = table.get("start", "still")
    if start not in STARTS:
        raise _err(src, "start", f"{start!r} is not one of {', '.join(STARTS)}")
    if start == "waves" and not regular:
        raise _err(src, "start", "a tank started with waves needs a regular wave (not a file)")
    values["start"] = start
    cfg = WavesConfig(**values)
    try:
        wave = cfg.wave
        if wave is not None:
            wv.check_wave(wave, dp)
            if not math.isfinite(cfg.ramp * wave.period):
                raise wv.WaveError("ramp", f"a ramp of {cfg.ramp!r} periods never ends")
        cfg = _check_stroke(src, cfg, tank_size, dp, wall_layers, t_end)
    except wv.WaveError as e:
        key = "length" if e.key == "period" and "length" in table else e.key
        raise _err(src, key if key in table else forms[0], str(e)) from None
    return _absorber(src, table, cfg, tank_size, wave)


def forms_of(cfg) -> str:
    return "stroke" if cfg.series and not cfg.file else "file" if cfg.series else \
        "sea_state" if cfg.sea_state else "height"


def paddle_thickness(dp, wall_layers) -> float:
    """The plate is as thick as the walls: the fluid in front sees a full kernel support."""
    return wall_layers * dp


def _check_stroke(src, cfg, tank_size, dp, wall_layers, t_end):
    stroke = cfg.stroke()
    x0 = stroke.at(0.0)[0]
    if cfg.maker == "flap" and abs(x0) > 0.25 * dp:
        raise _err(src, "phase" if cfg.regular else forms_of(cfg), f"the flap would start tilted "
                   f"(X(0) = {x0:.4g} m at the still water level) against water laid upright: "
                   f"start it upright (a ramp, a phase with sin(phase) = 0, or a stroke from X = 0)")
    # a piston that starts off its rest position is placed with its face on the water at t = 0
    # (assemble/waves.py): its stroke is taken about that start
    lo, hi = (v - x0 for v in wv.stroke_extent(stroke, t_end))
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise _err(src, forms_of(cfg), f"the stroke is not finite ({lo}, {hi})")
    thick = paddle_thickness(dp, wall_layers)
    back = cfg.position - thick
    if cfg.maker == "piston":
        reach = back + lo
        what = f"its back reaches x = {reach:.4g} m"
    else:
        beta = math.atan2(lo, cfg.depth)
        top = tank_size[-1]
        reach = cfg.position - thick * math.cos(beta) + top * math.sin(beta)
        what = f"the top of its back turns to x = {reach:.4g} m"
    if reach < 0.0:
        raise _err(src, "position", f"the {cfg.maker}'s stroke ({lo:.4g} to {hi:.4g} m at the still "
                   f"water level) is larger than the tank allows behind the paddle: {what}, "
                   f"through the tank's wall at x = 0; start the water (and the paddle) at x >= "
                   f"{cfg.position - reach:.4g} m")
    if cfg.position + hi >= tank_size[0]:
        raise _err(src, "position", f"the paddle's stroke reaches x = {cfg.position + hi:.4g} m, "
                   f"beyond the tank's end {tank_size[0]}")
    return cfg


def _absorber(src, table, cfg, tank_size, wave):
    import dataclasses
    kind = table.get("absorber", "damping")
    if kind not in ABSORBERS:
        raise _err(src, "absorber", f"{kind!r} is not one of {', '.join(ABSORBERS)}")
    end = tank_size[0]
    for other in ("damping", "beach"):
        if other in table and other != kind:
            raise _err(src, other, f"only with absorber = \"{other}\" (it is {kind!r})")
    if kind == "damping":
        t = _table(src, "damping", table.get("damping", {}), {"start", "end", "strength"})
        if "start" not in t and wave is None:
            raise _err(src, "damping.start", "missing (required with a time series: no wavelength "
                       "to size the zone by)")
        z1 = _number(src, "damping.end", t.get("end", end))
        z0 = _number(src, "damping.start", t.get("start", z1 - (wave.length if wave else 0.0)))
        # sigma_max = 2 omega: strong enough to take a wave's energy over about a wavelength
        default = 2.0 * wave.omega if wave else None
        if "strength" not in t and default is None:
            raise _err(src, "damping.strength", "missing (required with a time series)")
        sigma = _number(src, "damping.strength", t.get("strength", default), positive=True)
        if not cfg.position < z0 < z1 <= end + 1e-9:
            raise _err(src, "damping", f"the zone [{z0:.4g}, {z1:.4g}] m must lie between the "
                       f"paddle (x = {cfg.position}) and the tank's end ({end}), start before end"
                       + ("; the tank is shorter than paddle + one wavelength: give start"
                          if "start" not in t else ""))
        return dataclasses.replace(cfg, absorber=kind, damping=(z0, z1, sigma))
    if kind == "beach":
        t = _table(src, "beach", table.get("beach", {}), {"start", "slope"})
        if "start" not in t:
            raise _err(src, "beach.start", "missing (required): x where the beach leaves the floor")
        x0 = _number(src, "beach.start", t["start"])
        slope = _number(src, "beach.slope", t.get("slope", 0.25), positive=True)
        if not cfg.position < x0 < end:
            raise _err(src, "beach.start", f"{x0} must lie between the paddle ({cfg.position}) "
                       f"and the tank's end ({end})")
        crest = cfg.depth + (0.5 * wave.height if wave else 0.0)
        rise = slope * (end - x0)
        if rise < crest:
            raise _err(src, "beach", f"the beach rises to z = {rise:.4g} m at the tank's end, below "
                       f"the crests (z = {crest:.4g} m): waves would reflect from the end wall; "
                       f"start it at x <= {end - crest / slope:.4g} m or make it steeper")
        return dataclasses.replace(cfg, absorber=kind, beach=(x0, slope))
    return dataclasses.replace(cfg, absorber=kind)
