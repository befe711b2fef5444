"""Wave gauge records -> what the wave train is: harmonic amplitudes at each gauge, the incident
and reflected waves (with the wavenumber and the decay along the flume fitted), the free second
harmonic, the mean level. The method of Goda & Suzuki (1976), least squares over a row of gauges
as in Mansard & Funke (1980), with k and the decay rate as unknowns too.

Conventions (sph_engine/waves.py): eta(x, t) = Re(C(x) e^{-i omega t}) for each harmonic, x
measured from the paddle's face, the incident wave ~ e^{+ikx}, the reflected ~ e^{-ikx}."""
import math
from typing import NamedTuple

import numpy as np
from scipy.optimize import minimize

from sph_engine import waves as wv


def window(end: float, start: float, period: float):
    """(t0, t1): the last whole number of periods between start and end; None if under two."""
    n = int(math.floor((end - start) / period + 1e-9))
    if n < 2:
        return None
    return end - n * period, end


def harmonics(t, eta, omega: float, n: int = 2):
    """Least-squares fit eta ~ m + sum_j Re(C_j e^{-i j omega t}) over the samples.
    eta (S,) or (S, G). Returns (mean (G,), C (n, G) complex)."""
    t = np.asarray(t, float)
    eta = np.asarray(eta, float).reshape(t.size, -1)
    cols = [np.ones_like(t)]
    for j in range(1, n + 1):
        cols += [np.cos(j * omega * t), np.sin(j * omega * t)]
    a = np.stack(cols, axis=1)
    coef, *_ = np.linalg.lstsq(a, eta, rcond=None)
    c = np.array([coef[2 * j - 1] + 1j * coef[2 * j] for j in range(1, n + 1)])
    return coef[0], c


class Split(NamedTuple):
    incident: complex     # I: incident amplitude at x = 0 (complex)
    reflected: complex    # R: at x = 0
    k: float              # fitted wavenumber [rad/m]
    decay: float          # fitted decay rate mu [1/m]: amplitude ~ e^{-mu x} along the travel
    residual: float       # rms misfit over the gauges / rms amplitude

    def incident_at(self, x) -> np.ndarray:
        return np.abs(self.incident) * np.exp(-self.decay * np.asarray(x, float))

    def reflection(self, x) -> float:
        """|reflected| / |incident| at x (each decays the way it travels)."""
        return float(np.abs(self.reflected) * np.exp(self.decay * x) / self.incident_at(x))


def _solve(x, c, kc):
    e = np.exp(1j * kc * x)
    a = np.stack([e, 1.0 / e], axis=1)
    coef, *_ = np.linalg.lstsq(a, c, rcond=None)
    return coef, a @ coef - c


def split(x, c, k0: float, fit_k: bool = True) -> Split:
    """Incident and reflected waves from the first-harmonic amplitudes c (G,) at x (G,): with
    fit_k, the complex wavenumber k + i mu minimising the misfit from k0 (at least 3 gauges),
    else k0 with no decay (Goda & Suzuki with two gauges)."""
    x, c = np.asarray(x, float), np.asarray(c, complex)
    scale = float(np.sqrt(np.mean(np.abs(c) ** 2)))

    def misfit(p):
        _, r = _solve(x, c, complex(p[0] * k0, p[1] * k0))
        return float(np.sum(np.abs(r) ** 2))
    p = np.array([1.0, 0.0])
    if fit_k and x.size >= 3:
        best = min((misfit([s, 0.0]), s) for s in np.linspace(0.8, 1.2, 81))[1]
        p = minimize(misfit, [best, 0.0], method="Nelder-Mead",
                     options={"xatol": 1e-7, "fatol": 1e-14 * scale ** 2, "maxiter": 2000}).x
    kc = complex(p[0] * k0, p[1] * k0)
    coef, r = _solve(x, c, kc)
    return Split(complex(coef[0]), complex(coef[1]), float(kc.real), float(kc.imag),
                 float(np.sqrt(np.mean(np.abs(r) ** 2)) / scale))


def second_harmonic(x, c2, k: float, k_free: float):
    """(|bound|, |free|, phase of the free part relative to the bound one [rad, -pi..pi]) of the
    2 omega amplitudes c2 (G,) at x (from the paddle): the bound wave travels with 2k, the free
    one (made by the paddle) with its own k(2 omega). The phase tells a paddle's spurious free
    wave (pi for first-order generation, Madsen 1971) from one made otherwise."""
    x = np.asarray(x, float)
    a = np.stack([np.exp(2j * k * x), np.exp(1j * k_free * x)], axis=1)
    coef, *_ = np.linalg.lstsq(a, np.asarray(c2, complex), rcond=None)
    phase = (np.angle(coef[1]) - np.angle(coef[0]) + math.pi) % (2 * math.pi) - math.pi
    return float(abs(coef[0])), float(abs(coef[1])), float(phase)


def zero_crossing_heights(t, eta):
    """Mean crest-to-trough height over the zero-upcrossing and zero-downcrossing waves of one
    record (both: a window of two periods may hold only one complete wave of either kind)."""
    eta = np.asarray(eta, float) - np.mean(eta)
    up = np.flatnonzero((eta[:-1] < 0) & (eta[1:] >= 0))
    down = np.flatnonzero((eta[:-1] >= 0) & (eta[1:] < 0))
    hs = [eta[a:b].max() - eta[a:b].min() for c in (up, down) for a, b in zip(c[:-1], c[1:])]
    return float(np.mean(hs)) if hs else float("nan")


def group_velocity(omega: float, depth: float, g: float) -> float:
    k = wv.wavenumber(omega, depth, g)
    kd = k * depth
    return 0.5 * omega / k * (1.0 + (2 * kd / math.sinh(2 * kd) if kd < 300 else 0.0))


def analyse(t, level, xs, wave: wv.RegularWave, t0: float, t1: float, xs2=None,
            level2=None) -> dict:
    """The wave train at gauges xs (from the paddle) over [t0, t1]: level (S, G) above the still
    water level. The second harmonic's bound and free parts are split over the gauges xs2
    (level2) where given (those the free second harmonic has reached by t0), else over xs;
    fewer than three: NaN."""
    sel = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    ts, eta = t[sel], level[sel]
    mean, c = harmonics(ts, eta, wave.omega, 2)
    s = split(xs, c[0], wave.k)
    xc = 0.5 * (xs[0] + xs[-1])
    k2 = wv.wavenumber(2 * wave.omega, wave.depth, wave.g)
    if xs2 is None:
        xs2, c2 = xs, c[1]
    else:
        c2 = harmonics(ts, level2[sel], wave.omega, 2)[1][1] if len(xs2) else np.zeros(0)
    bound, free, free_phase = (second_harmonic(xs2, c2, s.k, k2) if len(xs2) >= 3
                               else (math.nan, math.nan, math.nan))
    length = 2 * math.pi / s.k
    height = 2 * float(s.incident_at(xc))
    return {
        "wavelength": length, "wavelength_theory": wave.length,
        "wavelength_error": length / wave.length - 1.0,
        "height": height, "height_theory": wave.height, "height_error": height / wave.height - 1.0,
        "height_first": 2 * float(s.incident_at(xs[0])), "height_last": 2 * float(s.incident_at(xs[-1])),
        "zero_crossing_height": float(np.mean([zero_crossing_heights(ts, eta[:, g])
                                               for g in range(eta.shape[1])])),
        "reflection": s.reflection(xc), "fit_residual": s.residual,
        "decay_per_wavelength": 1.0 - math.exp(-s.decay * wave.length),
        "second_bound": bound, "second_bound_theory": wv.bound_second_harmonic(wave.height, wave.k, wave.depth),
        "second_free": free, "second_free_phase": free_phase,
        "second_free_madsen": wv.first_order_free_harmonic(wave.height, wave.k, wave.depth, wave.g),
        "second_gauges": int(len(xs2)), "mean_level": float(np.mean(mean)),
        "window": (float(t0), float(t1)),
    }
