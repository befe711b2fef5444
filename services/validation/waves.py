"""Wave validation: the regular wave train of `waves-2d` against linear theory (dispersion and
Biesel's transfer function, ../shared/reference/README.md section 5), and the wave makers side
by side (piston, flap, piston with Madsen's second-order motion).

How the cases read a run: a row of gauges every L/8 from one to two wavelengths from the paddle
(L from theory) samples the surface; over the last whole periods after the fully ramped train
has passed the far gauge, each record's first and second harmonics are fitted, then the first
harmonics split into incident and reflected waves with the wavenumber and the decay along the
flume as unknowns (wave_analysis.py). Wavelength = 2 pi / fitted k; height = twice the incident
amplitude at 1.5 L; reflection = |reflected| / |incident| there; the mean water level is the
records' mean over the window. A denser row of gauges gives the space-time picture.
"""
import math

import numpy as np

from ..assemble.probes import probed_run
from ..scene import SceneError
from .common import case_scene, row
from .registry import case
from .wave_analysis import analyse, window

SCENE = "waves-2d"
LENGTH_GATE, HEIGHT_GATE, REFLECTION_GATE = 0.02, 0.05, 0.10
PER_HEIGHT = (10, 12, 14)  # the resolutions: particles per wave height
GAUGES_PER_L = 8


def _resolutions():
    from ..scene import load_scene
    h = load_scene(SCENE).waves.wave.height
    return tuple(math.floor(h / n * 1e6) / 1e6 for n in PER_HEIGHT)  # at least n per H


DPS = _resolutions()


def gauge_rows(scene):
    """(analysis gauge x (from the tank origin), picture gauge x): every L/8 over [L, 2L] from
    the paddle; every L/16 from L/4 to the absorber."""
    w = scene.waves
    wave = w.wave
    xs = w.position + wave.length * (1.0 + np.arange(GAUGES_PER_L + 1) / GAUGES_PER_L)
    end = w.damping[0] if w.damping else w.beach[0] if w.beach else scene.tank_size[0]
    pic = np.arange(w.position + 0.25 * wave.length, end, wave.length / 16)
    return xs, pic


def wave_run(dp, quiet=False, overrides=None):
    """waves-2d at spacing dp with the analysis and picture gauges; returns
    (scene, run, compile_s, t (S,), level (S, G) above the still level, gauge xs, picture xs)."""
    base = case_scene(SCENE, dp, overrides)
    if base.waves is None or not base.waves.regular:
        raise SceneError(f"{SCENE}: the case needs a regular wave ([waves] height and period)")
    xs, pic = gauge_rows(base)
    gauges = [{"name": f"a{i}", "position": [float(x)]} for i, x in enumerate(xs)]
    gauges += [{"name": f"s{i}", "position": [float(x)]} for i, x in enumerate(pic)]
    scene = case_scene(SCENE, dp, {**(overrides or {}), "probes.gauge": gauges,
                                   "probes.every": _every(base)})
    run, compile_s, log = probed_run(scene, quiet)
    level = log.array("level") - scene.waves.depth
    return scene, run, compile_s, log.array("t"), level, xs, pic


def _every(scene):
    """Gauge samples about 60 per period (steps from the acoustic time step)."""
    dt = scene.sph.courant * scene.sph.h / scene.sph.c0
    return max(1, int(scene.waves.wave.period / 60 / dt))


def timing(scene, xs):
    """(start, end, free second harmonic's group velocity) of the steady window at gauges xs
    (from the tank origin). It starts when the fully ramped train has passed the far gauge (plus
    a period) and the reflection from the absorber has reached the near one; it ends before that
    reflection, reflected again by the paddle, comes back to the near gauge (or at time.end)."""
    from .wave_analysis import group_velocity
    w = scene.waves
    wave = w.wave
    cg = wave.group_velocity
    ramp = 0.0 if w.start == "waves" else w.ramp * wave.period
    near, far = xs[0] - w.position, xs[-1] - w.position
    absorber = (w.damping[0] if w.damping else w.beach[0] if w.beach else scene.tank_size[0]) - w.position
    start = max(ramp + far / cg + wave.period, ramp + (2 * absorber - near) / cg)
    end = min(scene.time.end, ramp + (2 * absorber + near) / cg)
    return start, end, group_velocity(2 * wave.omega, wave.depth, wave.g)


def train(scene, t, level, xs, pic=()):
    """The analysis of one run (wave_analysis.analyse) over its steady window; the second
    harmonic over the gauges (analysis and picture rows) its free part has reached."""
    w = scene.waves
    wave = w.wave
    start, end, cg2 = timing(scene, xs)
    last = float(t[-1]) if len(t) else 0.0
    win = window(min(last, end), start, wave.period)
    if win is None:
        raise SceneError(f"{scene.name}: between t = {start:.3g} s (the ramped train past the far "
                         f"gauge, the absorber's reflection back at the near one) and t = "
                         f"{min(last, end):.3g} s (time.end, or the paddle's re-reflection) "
                         f"there are under two periods: lengthen time.end or the flume")
    x_all = np.concatenate([xs, np.asarray(pic, float)])
    ramp = 0.0 if w.start == "waves" else w.ramp * wave.period
    reached = ramp + (x_all - w.position) / cg2 + wave.period <= win[0]
    return analyse(t, level[:, :xs.size], xs - w.position, wave, *win,
                   xs2=x_all[reached] - w.position, level2=level[:, :x_all.size][:, reached])


def measured(dp, quiet, overrides, reflection_gate=REFLECTION_GATE, **extra):
    """One run of waves-2d, judged: (result row, (scene, t, level, xs, picture xs))."""
    scene, run, compile_s, t, level, xs, pic = wave_run(dp, quiet, overrides)
    a = train(scene, t, level, xs, pic)
    ok = (abs(a["wavelength_error"]) <= LENGTH_GATE and abs(a["height_error"]) <= HEIGHT_GATE
          and a["reflection"] <= reflection_gate)
    r = row(scene, run, compile_s, abs(a["height_error"]), ok, **extra,
            per_height=round(scene.waves.wave.height / scene.sph.dp, 2),
            **{k: (round(v, 6) if isinstance(v, float) else v) for k, v in a.items()})
    return r, (scene, t, level, xs, pic)


@case(name="waves-2d", scene=SCENE,
      reference="linear theory: dispersion omega^2 = g k tanh(kd) and Biesel's piston transfer "
                "function H/S (reference section 5); Stokes' bound second harmonic",
      gate=f"at the finest resolution: wavelength within {LENGTH_GATE:.0%}, height within "
           f"{HEIGHT_GATE:.0%} of theory at 1-2 L from the paddle; reflection below "
           f"{REFLECTION_GATE:.0%}",
      dps=DPS, ladder=DPS, dim=2, plots=True,
      summary="regular waves from a piston: wavelength, height, reflection, mean level")
def waves_2d(dps, quiet=False, overrides=None, plot=None) -> dict:
    runs, records = [], []
    for dp in dps:
        r, record = measured(dp, quiet, overrides)
        runs.append(r)
        records.append(record)
    finest = runs[int(np.argmin([r["dp"] for r in runs]))]
    if plot:
        draw(plot, runs, records)
        save_records(plot, records)
    return {"runs": runs, "passed": finest["passed"],
            "columns": (("wavelength_error", "L err", "9.4f"), ("reflection", "refl", "9.4f"),
                        ("mean_level", "mwl [m]", "9.5f")),
            "notes": ["error = |height / theory - 1| at 1.5 L; L err = wavelength / theory - 1; "
                      "refl = reflection coefficient; mwl = mean water level change over the "
                      "window"] + [_note(r) for r in runs]}


def _note(r):
    return (f"dp {r['dp']:.4g} ({r['per_height']:g}/H): L = {r['wavelength']:.4f} m "
            f"(theory {r['wavelength_theory']:.4f}), H = {r['height']:.4f} m at 1.5 L "
            f"({r['height_first']:.4f} at 1 L, {r['height_last']:.4f} at 2 L; zero-crossing "
            f"{r['zero_crossing_height']:.4f}; theory {r['height_theory']:.4f}), decay "
            f"{100 * r['decay_per_wavelength']:.2f} %/L, reflection {100 * r['reflection']:.1f} %, "
            f"2nd harmonic bound {1e3 * r['second_bound']:.2f} mm (Stokes "
            f"{1e3 * r['second_bound_theory']:.2f}), free {1e3 * r['second_free']:.2f} mm "
            f"at {r['second_free_phase']:+.2f} rad from the bound one (a first-order piston's, "
            f"Madsen: {1e3 * r['second_free_madsen']:.2f} mm at pi; over the "
            f"{r['second_gauges']} gauges it has reached), "
            f"window t = {r['window'][0]:.2f}-{r['window'][1]:.2f} s, wall {r['wall_s']:.0f} s")


MAKERS = {"piston": {"waves.maker": "piston"}, "flap": {"waves.maker": "flap"},
          "piston, 2nd order": {"waves.maker": "piston", "waves.order": 2}}


@case(name="wave-makers", scene=SCENE,
      reference="Biesel's transfer functions (piston and flap) and Madsen's (1971) second-order "
                "piston motion; Stokes' bound second harmonic",
      gate=f"each maker's height within {HEIGHT_GATE:.0%} of theory and wavelength within "
           f"{LENGTH_GATE:.0%} at 1-2 L; the second-order piston's free second harmonic no larger "
           f"than the first-order piston's",
      dps=(DPS[0],), dim=2, plots=True,
      summary="the same wave from a piston, a flap and a second-order piston")
def wave_makers(dps, quiet=False, overrides=None, plot=None) -> dict:
    runs, records = [], []
    for dp in dps:
        for label, keys in MAKERS.items():  # the reflection is the absorber's, not judged here
            r, record = measured(dp, quiet, {**(overrides or {}), **keys}, math.inf, maker=label)
            runs.append(r)
            records.append(record)
    if plot:
        draw_makers(plot, runs, records)
        for (label, _), record in zip(MAKERS.items(), records):
            save_records(str(plot).replace(".png", f"-{label.replace(', ', '-').replace(' ', '')}.png"),
                         [record])
    free = {r["maker"]: r["second_free"] for r in runs}
    second_ok = not free.get("piston, 2nd order", 0.0) > free.get("piston", math.inf) + 1e-12
    return {"runs": runs, "passed": all(r["passed"] for r in runs) and second_ok,
            "columns": (("wavelength_error", "L err", "9.4f"), ("second_free", "free2 [m]", "9.5f")),
            "notes": [f"{r['maker']}: " + _note(r) for r in runs]}


STANDING_PERIODS = 3
DAMPING_GATE = 0.05  # amplitude lost per period: at most 5 %


def standing_tank(scene):
    """The standing wave of waves-2d's wavelength (mode 1 of a closed tank L/2 long, depth d,
    surface a cos(kx) at rest, a = H/2), hydrostatic under the local surface, with the scene's
    [sph] options; returns (run, wave, tank length)."""
    from sph_engine.eos import tait_b, tait_density
    from sph_engine.kinds import FLUID
    from sph_engine.particles import Particles, make_particles
    from sph_engine.solver import prepare
    import dataclasses
    w = scene.waves
    o = dataclasses.replace(scene.sph, body_boundary="none")  # no paddle: a closed tank
    wave = w.wave
    length, d, dp = 0.5 * wave.length, w.depth, o.dp
    g = float(np.linalg.norm(o.gravity))
    a = 0.5 * wave.height
    top = d + a + dp
    p = make_particles([length, top + 2 * dp], [([0.0, 0.0], [length, top])], dp,
                       scene.wall_layers, o.rho0, o.c0, o.gamma, g)
    fl = p.kind == FLUID
    keep = ~fl | (p.pos[-1] < d + a * np.cos(wave.k * p.pos[0]))
    p = Particles(*(x[..., keep] for x in p))
    fl = p.kind == FLUID
    head = np.maximum(d + a * np.cos(wave.k * p.pos[0, fl]) - p.pos[-1, fl], 0.0)
    p.rho[fl] = tait_density(o.rho0 * g * head, o.rho0, tait_b(o.rho0, o.c0, o.gamma), o.gamma)
    pad = (scene.wall_layers + 1) * dp
    ghosts = None
    if o.ghost_boundary:
        from sph_engine.mdbc import wall_geometry
        ghosts = wall_geometry(p.pos, p.kind, [length, top + 2 * dp])
    run = prepare(p, o, [-pad, -pad], [length + pad, 2.0 * top + pad],
                  fluid_box=([-0.5 * dp] * 2, [length + 0.5 * dp, 2.0 * top + pad]),
                  boundary_geometry=ghosts)
    return run, wave, length


def standing_decay(t, mode, omega, period, periods):
    """(amplitude per period of the first harmonic of the mode-1 signal, decay per period,
    period of the signal from its zero crossings)."""
    amps = []
    for j in range(periods):
        sel = (t >= j * period - 1e-9) & (t <= (j + 1) * period + 1e-9)
        cols = [np.ones(sel.sum())] + [f(m * omega * t[sel]) for m in (1, 2) for f in (np.cos, np.sin)]
        c = np.linalg.lstsq(np.stack(cols, 1), mode[sel], rcond=None)[0]
        amps.append(float(np.hypot(c[1], c[2])))
    rate = -np.polyfit(np.arange(periods) * period, np.log(amps), 1)[0]
    # up-crossings only: a second harmonic shifts up- and down-crossings opposite ways
    up = np.flatnonzero((mode[:-1] < 0) & (mode[1:] >= 0))
    zc = t[up] - mode[up] * (t[up + 1] - t[up]) / (mode[up + 1] - mode[up])
    measured = float(np.mean(np.diff(zc))) if zc.size >= 2 else float("nan")
    return amps, 1.0 - math.exp(-rate * period), measured


@case(name="standing-wave", scene=SCENE,
      reference="linear theory: a standing wave (mode 1 of a closed tank L/2 long) keeps its "
                "amplitude (real water loses under 1 % per period at this scale, in its boundary "
                "layers) and its period T",
      gate=f"amplitude lost per period at most {DAMPING_GATE:.0%}, period within 2 % of T, at the "
           f"finest resolution",
      dps=DPS, ladder=DPS, dim=2,
      summary="numerical damping of a standing wave: what a resolution and options cost a wave")
def standing_wave(dps, quiet=False, overrides=None, plot=None) -> dict:
    """The numerical damping that waves meet, cheaply: waves-2d's wavelength as a standing wave
    in a closed tank, its first-harmonic amplitude fitted period by period (the two end gauges'
    antisymmetric part: mode 1 alone)."""
    import time
    from sph_engine.probes import surface_at
    from sph_engine.solver import advance, restart_wall_clock
    runs = []
    for dp in dps:
        scene = case_scene(SCENE, dp, overrides)
        run, wave, length = standing_tank(scene)
        reach = 2.0 * scene.sph.h * 1.5
        xs = np.array([[reach, length - reach]])
        t, lv = [], []

        def sample(r):
            t.append(r.t)
            lv.append(surface_at(xs, r.p.pos, r.p.rho, r.p.mass, r.p.kind, scene.sph) - scene.waves.depth)
        t0 = time.perf_counter()
        advance(run, 1e-12, max_steps=1)  # compile (or load the cache) apart from the stepping
        compile_s = time.perf_counter() - t0
        restart_wall_clock(run)
        advance(run, STANDING_PERIODS * wave.period, output_dt=wave.period / 40, on_output=sample)
        t, lv = np.array(t), np.array(lv)
        amps, decay, measured = standing_decay(t, 0.5 * (lv[:, 0] - lv[:, 1]), wave.omega,
                                               wave.period, STANDING_PERIODS)
        period_error = measured / wave.period - 1.0
        runs.append(row(scene, run, compile_s, decay, decay <= DAMPING_GATE and abs(period_error) <= 0.02,
                        per_height=round(wave.height / scene.sph.dp, 2), period_error=round(period_error, 5),
                        amplitudes=[round(x, 5) for x in amps]))
    finest = runs[int(np.argmin([r["dp"] for r in runs]))]
    return {"runs": runs, "passed": finest["passed"],
            "columns": (("period_error", "T err", "9.4f"),),
            "notes": ["error = amplitude lost per period (first harmonic of mode 1); T err = "
                      "measured period / T - 1"]}


def save_records(plot, records):
    """The gauge records beside the figure, PLOT-dpDP.npz (t, level above the still water level,
    analysis and picture gauge x), so a run can be analysed again without running it again:
    `python -m services.validation.waves PLOT-dpDP.npz` (with the scene's --set keys)."""
    from pathlib import Path
    base = Path(plot)
    for scene, t, level, xs, pic in records:
        np.savez_compressed(base.with_name(f"{base.stem}-dp{scene.sph.dp:g}.npz"), t=t,
                            level=level, xs=xs, pic=pic, dp=scene.sph.dp)


def reanalyse(path, overrides=None) -> dict:
    """The analysis of saved gauge records (save_records) with the current code."""
    d = np.load(path)
    scene = case_scene(SCENE, float(d["dp"]), overrides)
    return train(scene, d["t"], d["level"], d["xs"], d["pic"])


def draw_makers(path, runs, records):
    """The makers side by side: the record at 1.5 L (last periods) and the surface along the
    flume at the end."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(2, 1, figsize=(9, 7))
    for r, (scene, t, level, xs, pic) in zip(runs, records):
        w = scene.waves
        j = GAUGES_PER_L // 2
        last = t >= t[-1] - 3 * w.wave.period
        ax[0].plot(t[last], level[last, j], lw=1, label=f"{r['maker']}: H = {r['height']:.4f} m")
        x_all = np.concatenate([xs, pic])
        order = np.argsort(x_all)
        ax[1].plot(x_all[order] - w.position, level[-1][order], lw=1, label=r["maker"])
    ax[0].set_title(f"gauge at 1.5 L (theory H = {records[0][0].waves.wave.height:.4f} m)")
    ax[0].set_xlabel("t [s]")
    ax[0].set_ylabel("eta [m]")
    ax[0].legend(fontsize=8)
    ax[1].set_title("surface along the flume at the end")
    ax[1].set_xlabel("x - x_paddle [m]")
    ax[1].set_ylabel("eta [m]")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def draw(path, runs, records):
    """Gauge records at 1, 1.5 and 2 L with the theory line (finest run), the space-time picture
    of the surface, and error against wall time."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sph_engine import waves as wv
    k = int(np.argmin([r["dp"] for r in runs]))
    scene, t, level, xs, pic = records[k]
    w = scene.waves
    wave = w.wave
    fig, ax = plt.subplots(2, 2, figsize=(12, 8))
    a0 = ax[0, 0]
    for j, c in zip((0, GAUGES_PER_L // 2, GAUGES_PER_L), ("C0", "C1", "C2")):
        a0.plot(t, level[:, j], c, lw=1, label=f"SPH x - x_p = {(xs[j] - w.position) / wave.length:.2f} L")
        theta = wave.k * (xs[j] - w.position) - wave.omega * t + w.paddle_phase
        a2 = wv.bound_second_harmonic(wave.height, wave.k, wave.depth)
        th = 0.5 * wave.height * np.cos(theta) + a2 * np.cos(2 * theta)
        lo, hi = runs[k]["window"]
        on = t >= lo
        a0.plot(t[on], th[on], c + "--", lw=0.8)
    a0.set_xlabel("t [s]")
    a0.set_ylabel("eta [m]")
    a0.set_title("gauges (dashed: Stokes II theory, phase of linear wave-maker theory)")
    a0.legend(fontsize=7)
    a1 = ax[0, 1]
    npic = pic.size
    img = level[:, xs.size:xs.size + npic]
    m = a1.pcolormesh(pic - w.position, t, img, shading="nearest", cmap="RdBu_r",
                      vmin=-0.6 * wave.height, vmax=0.6 * wave.height)
    fig.colorbar(m, ax=a1, label="eta [m]")
    a1.set_xlabel("x - x_paddle [m]")
    a1.set_ylabel("t [s]")
    a1.set_title("surface elevation, space-time")
    a2_ = ax[1, 0]
    walls = [r["wall_s"] for r in runs]
    a2_.loglog(walls, [abs(r["height_error"]) for r in runs], "o-", label="height")
    a2_.loglog(walls, [abs(r["wavelength_error"]) for r in runs], "s-", label="wavelength")
    a2_.loglog(walls, [r["reflection"] for r in runs], "^-", label="reflection")
    a2_.set_xlabel("wall time [s]")
    a2_.set_ylabel("relative error")
    a2_.legend()
    a2_.set_title("error against run time")
    a3 = ax[1, 1]
    last = t >= t[-1] - wave.period
    x_all = np.concatenate([xs, pic])
    order = np.argsort(x_all)
    a3.plot(x_all[order] - w.position, level[last][-1][order], "k.", ms=3, label=f"t = {t[-1]:.2f} s")
    a3.set_xlabel("x - x_paddle [m]")
    a3.set_ylabel("eta [m]")
    a3.set_title("surface along the flume at the end")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    import json
    import sys
    import tomllib
    sets = {k: tomllib.loads(f"v = {v}")["v"] for k, v in (a.split("=", 1) for a in sys.argv[2:])}
    print(json.dumps(reanalyse(sys.argv[1], sets or None), indent=1))
