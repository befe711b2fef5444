"""Regular waves: linear theory, the wave maker's transfer functions and motion, sea states, the
limits of what can be made, and the linear wave field (to start a tank with waves in it).
Numba-free: scenes are checked with it before any solver work starts.

Conventions: x along the tank (waves travel towards +x), z up, the still water depth d over a
flat floor, the still water level at z = d. A regular wave of height H and wavenumber k at a
paddle whose face rests at x_p, with phase phi, has the surface

    eta(x, t) = H/2 cos(theta),   theta = k (x - x_p) - omega t + phi

(first order, Airy). Its paddle moves as X(t) = S/2 sin(omega t - phi) (the face's stroke at the
still water level), so the paddle velocity is in phase with the wave's horizontal velocity at
the face (Dean & Dalrymple 1991, ch. 6).

Sources: the dispersion relation and Biesel's transfer functions (piston, bottom-hinged flap) as
in ../shared/reference/README.md section 5; Madsen (1971) for the second-order piston motion that
suppresses the free second harmonic; Miche (1944) for the breaking limit H/L = 0.142 tanh(kd);
Stokes' second-order bound harmonic for the analysis of the generated train.
"""
import math
from typing import NamedTuple, Optional

import numpy as np

MAKERS = ("piston", "flap")
MICHE = 0.142          # deep-water breaking steepness H/L (Miche 1944)
PER_HEIGHT = 10        # particles per wave height below which a wave is not resolved
PER_LENGTH = 40        # particles per wavelength, likewise
# WMO sea state code -> significant wave height range [m] (WMO code table 3700). The regular wave
# representing a sea state is MAX_OVER_HS times the top of its range: the most probable highest
# wave of a few hundred (Rayleigh, ~1.6 Hs). Sea state 4 gives 4.0 m, the paper's ditching wave.
WMO_HS = {0: (0.0, 0.0), 1: (0.0, 0.1), 2: (0.1, 0.5), 3: (0.5, 1.25), 4: (1.25, 2.5),
          5: (2.5, 4.0), 6: (4.0, 6.0), 7: (6.0, 9.0), 8: (9.0, 14.0)}
MAX_OVER_HS = 1.6
DEFAULT_STEEPNESS = 0.1  # H/L of the paper's sea-state-4 case


class WaveError(ValueError):
    """A wave that cannot be made; `key` names the scene key at fault."""

    def __init__(self, key: str, msg: str):
        super().__init__(msg)
        self.key = key


def wavenumber(omega: float, depth: float, g: float) -> float:
    """k from omega^2 = g k tanh(k d) (Newton's method from Eckart's approximation)."""
    if not (omega > 0 and depth > 0 and g > 0):
        raise ValueError(f"omega, depth and g must be positive, got {omega}, {depth}, {g}")
    k0 = omega * omega / g
    k = k0 / math.sqrt(math.tanh(k0 * depth))  # Eckart (1952), within 5 %
    for _ in range(50):
        th = math.tanh(k * depth)
        f = g * k * th - omega * omega
        df = g * th + g * k * depth * (1.0 - th * th)
        dk = f / df
        k -= dk
        if abs(dk) < 1e-14 * k:
            break
    return k


def angular_frequency(k: float, depth: float, g: float) -> float:
    return math.sqrt(g * k * math.tanh(k * depth))


def piston_ratio(kd: float) -> float:
    """Biesel: wave height over piston stroke, H/S = 2 (cosh 2kd - 1) / (sinh 2kd + 2kd)."""
    if kd > 20.0:  # deep water: the ratio tends to 2
        return 2.0
    # = 2 (cosh 2kd - 1) / (sinh 2kd + 2kd), written without the cancellation at small kd
    s = math.sinh(kd)
    return 2.0 * s * s / (s * math.cosh(kd) + kd)


def flap_ratio(kd: float) -> float:
    """Biesel, bottom-hinged flap, stroke at the still water level:
    H/S = 4 (sinh kd / kd) (kd sinh kd - cosh kd + 1) / (sinh 2kd + 2kd)."""
    if kd > 20.0:  # deep water: 2 (1 - 1/kd) to double precision
        return 2.0 * (1.0 - 1.0 / kd)
    if kd < 1e-3:  # the series: kd sinh kd - cosh kd + 1 = kd^2 / 2 + kd^4 / 8 + ... cancels
        return kd / 2.0 * (1.0 + 5.0 * kd * kd / 12.0) / (1.0 + kd * kd / 3.0)
    return (4.0 * (math.sinh(kd) / kd) * (kd * math.sinh(kd) - math.cosh(kd) + 1.0)
            / (math.sinh(2 * kd) + 2 * kd))


def transfer(maker: str, kd: float) -> float:
    return piston_ratio(kd) if maker == "piston" else flap_ratio(kd)


def breaking_steepness(kd: float) -> float:
    """Miche's limit on H/L at relative depth kd."""
    return MICHE * math.tanh(kd)


def bound_second_harmonic(height: float, k: float, depth: float) -> float:
    """Amplitude of Stokes' second-order bound harmonic of a wave of height H:
    a2 = k a^2 / 4 cosh(kd) (2 + cosh 2kd) / sinh^3(kd), a = H/2."""
    a, kd = 0.5 * height, k * depth
    return k * a * a / 4.0 * math.cosh(kd) * (2.0 + math.cosh(2 * kd)) / math.sinh(kd) ** 3


def madsen_second_order(height: float, k: float, depth: float) -> float:
    """Madsen (1971): amplitude of the piston's sin(2 omega t) term that cancels the free second
    harmonic of first-order generation, (H^2 / 32 d) (3 cosh kd / sinh^3 kd - 2 / m1), with
    m1 = H/S the Biesel piston ratio."""
    kd = k * depth
    return height ** 2 / (32.0 * depth) * (3.0 * math.cosh(kd) / math.sinh(kd) ** 3
                                           - 2.0 / piston_ratio(kd))


def first_order_free_harmonic(height: float, k: float, depth: float, g: float) -> float:
    """Amplitude of the free second harmonic a first-order piston makes (Madsen 1971): the wave
    his second-order term radiates, with the opposite sign, i.e. the 2 omega piston ratio times
    that term (the progressive part; the evanescent modes decay within a few depths)."""
    k2 = wavenumber(2.0 * angular_frequency(k, depth, g), depth, g)
    return abs(madsen_second_order(height, k, depth)) * piston_ratio(k2 * depth)


class RegularWave(NamedTuple):
    """A regular wave in water of depth `depth`: height H [m], period T [s], wavelength L [m]."""
    height: float
    period: float
    length: float
    depth: float
    g: float

    @property
    def omega(self) -> float:
        return 2.0 * math.pi / self.period

    @property
    def k(self) -> float:
        return 2.0 * math.pi / self.length

    @property
    def kd(self) -> float:
        return self.k * self.depth

    @property
    def steepness(self) -> float:
        return self.height / self.length

    @property
    def celerity(self) -> float:
        return self.length / self.period

    @property
    def group_velocity(self) -> float:
        kd = self.kd
        return 0.5 * self.celerity * (1.0 + (2 * kd / math.sinh(2 * kd) if kd < 300 else 0.0))

    def stroke(self, maker: str) -> float:
        """Peak-to-peak stroke at the still water level that makes this wave (first order)."""
        return self.height / transfer(maker, self.kd)


def regular_wave(height: float, depth: float, g: float, period: Optional[float] = None,
                 length: Optional[float] = None) -> RegularWave:
    """The wave of height H at depth d from its period T or its wavelength L (one of them)."""
    if (period is None) == (length is None):
        raise WaveError("period", "give the wave's period or its wavelength (one of them)")
    key = "period" if period is not None else "length"
    given = period if period is not None else length
    try:
        if period is not None:
            k = wavenumber(2 * math.pi / period, depth, g)
            length = 2 * math.pi / k
        else:
            period = 2 * math.pi / angular_frequency(2 * math.pi / length, depth, g)
        wave = RegularWave(float(height), float(period), float(length), float(depth), float(g))
        ok = all(math.isfinite(v) and v > 0 for v in wave) and math.isfinite(wave.stroke("piston"))
    except (ArithmeticError, ValueError):
        ok = False
    if not ok:
        raise WaveError(key, f"{key} = {given!r} gives no wave that can be made at depth {depth:g} m "
                        f"(the dispersion relation or the transfer function has no finite value)")
    return wave


def sea_state_wave(state: int, scale: float, depth: float, g: float,
                   steepness: float = DEFAULT_STEEPNESS) -> RegularWave:
    """The regular wave representing WMO sea state `state` at Froude model scale 1:`scale` in a
    tank of (model) depth d: H = 1.6 x the top of the state's significant-height range, divided
    by the scale; L = H / steepness; T from the dispersion relation at depth d."""
    if state not in WMO_HS or state == 0:
        raise WaveError("sea_state", f"WMO sea state {state!r} has no regular wave here: give "
                        f"1 to {max(WMO_HS)} (0 is calm water: no [waves])")
    h = MAX_OVER_HS * WMO_HS[state][1] / scale
    try:
        length = h / steepness
    except ArithmeticError:
        length = math.inf
    if not (math.isfinite(h) and h > 0 and math.isfinite(length)):
        raise WaveError("scale", f"sea state {state} at scale {scale!r}, steepness {steepness!r} "
                        f"gives no finite wave (H = {h!r} m, L = {length!r} m)")
    wave = regular_wave(h, depth, g, length=length)
    return wave


def check_wave(wave: RegularWave, dp: float) -> None:
    """Refuse a wave that the particle spacing cannot resolve, or that breaks."""
    per_h, per_l = wave.height / dp, wave.length / dp
    if per_h < PER_HEIGHT:
        raise WaveError("height", f"the wave height {wave.height:.4g} m spans {per_h:.1f} "
                        f"particles (dp = {dp:g} m); at least {PER_HEIGHT} are needed: use dp <= "
                        f"{wave.height / PER_HEIGHT:.4g} m")
    if per_l < PER_LENGTH:
        raise WaveError("period", f"the wavelength {wave.length:.4g} m spans {per_l:.1f} "
                        f"particles (dp = {dp:g} m); at least {PER_LENGTH} are needed: use dp <= "
                        f"{wave.length / PER_LENGTH:.4g} m or a longer period")
    limit = breaking_steepness(wave.kd)
    if wave.steepness > limit:
        raise WaveError("height", f"H/L = {wave.steepness:.4g} is above the breaking limit "
                        f"{limit:.4g} at this depth (Miche: 0.142 tanh(kd), kd = {wave.kd:.3g}); "
                        f"lower the height or lengthen the wave")
    if wave.height > 0.78 * wave.depth:
        raise WaveError("height", f"H = {wave.height:.4g} m is above 0.78 of the depth "
                        f"{wave.depth:.4g} m: the wave breaks in this water (depth-limited)")


# --- the paddle's motion ------------------------------------------------------------------

def ramp(t: float, duration: float):
    """(r, dr/dt) of the smooth start 1/2 (1 - cos(pi t / duration)), 1 after it."""
    if duration <= 0.0 or t >= duration:
        return 1.0, 0.0
    if t <= 0.0:
        return 0.0, 0.0
    a = math.pi / duration
    return 0.5 * (1.0 - math.cos(a * t)), 0.5 * a * math.sin(a * t)


class Stroke(NamedTuple):
    """X(t), the paddle face's displacement at the still water level [m]: a regular wave's
    S/2 sin(w t - phi) (+ Madsen's second-order term) under a ramp, or a time series."""
    amplitude: float = 0.0      # S/2 [m]
    omega: float = 0.0          # [rad/s]
    phase: float = 0.0          # phi [rad]
    second: float = 0.0         # amplitude of the sin 2(w t - phi) term [m]
    ramp_s: float = 0.0         # duration of the ramp [s]
    times: Optional[np.ndarray] = None   # a time series instead: rows (t, X)
    values: Optional[np.ndarray] = None

    def at(self, t: float):
        """(X, dX/dt) at time t."""
        if self.times is not None:
            x = float(np.interp(t, self.times, self.values))
            k = int(np.clip(np.searchsorted(self.times, t, side="right") - 1, 0,
                            self.times.size - 2))
            inside = self.times[0] <= t < self.times[-1]
            v = ((self.values[k + 1] - self.values[k]) / (self.times[k + 1] - self.times[k])
                 if inside else 0.0)
            return x, float(v)
        r, dr = ramp(t, self.ramp_s)
        th = self.omega * t - self.phase
        x = self.amplitude * math.sin(th) + self.second * math.sin(2 * th)
        v = self.omega * (self.amplitude * math.cos(th) + 2 * self.second * math.cos(2 * th))
        return r * x, r * v + dr * x


def regular_stroke(wave: RegularWave, maker: str, phase: float = 0.0, ramp_periods: float = 2.0,
                   order: int = 1) -> Stroke:
    second = madsen_second_order(wave.height, wave.k, wave.depth) if order == 2 else 0.0
    return Stroke(0.5 * wave.stroke(maker), wave.omega, phase, second,
                  ramp_periods * wave.period)


def series_stroke(times, values) -> Stroke:
    t, x = np.asarray(times, float), np.asarray(values, float)
    if t.size < 2 or np.any(np.diff(t) <= 0) or t.shape != x.shape:
        raise WaveError("file", "the paddle time series needs rows (t, X) with t strictly "
                        "increasing, at least two")
    return Stroke(times=t, values=x)


def stroke_extent(stroke: Stroke, t_end: float) -> tuple:
    """(min X, max X) over [0, t_end]."""
    if stroke.times is not None:
        inside = stroke.values[(stroke.times >= 0) & (stroke.times <= t_end)]
        ends = [float(np.interp(s, stroke.times, stroke.values)) for s in (0.0, t_end)]
        vals = np.concatenate([inside, ends])
        return float(vals.min()), float(vals.max())
    a = abs(stroke.amplitude) + abs(stroke.second)
    return -a, a


def crest_phase(wave: RegularWave, x_paddle: float, x: float, t: float) -> float:
    """The phase phi that puts a crest at x at time t: theta(x, t) = 0."""
    return (wave.omega * t - wave.k * (x - x_paddle)) % (2 * math.pi)


# --- the linear wave field (a tank started with waves in it) --------------------------------

def surface(wave: RegularWave, x, t: float, x_paddle: float, phase: float):
    """eta(x, t) [m] above the still water level, first order."""
    th = wave.k * (np.asarray(x, float) - x_paddle) - wave.omega * t + phase
    return 0.5 * wave.height * np.cos(th)


def field(wave: RegularWave, x, z, t: float, x_paddle: float, phase: float, floor: float = 0.0):
    """(u, w, p_dynamic / rho) of the linear wave at points (x, z): orbital velocities and the
    dynamic pressure head times g, from the floor at z = floor. Above the still water level the
    values at the still water level are used (the linear field's usual stretching)."""
    k, w, a, d = wave.k, wave.omega, 0.5 * wave.height, wave.depth
    th = k * (np.asarray(x, float) - x_paddle) - w * t + phase
    s = np.minimum(np.asarray(z, float) - floor, d)  # height above the floor, capped at the SWL
    kd = k * d
    u = a * w * np.cosh(k * s) / math.sinh(kd) * np.cos(th)
    v = a * w * np.sinh(k * s) / math.sinh(kd) * np.sin(th)
    pd = wave.g * a * np.cosh(k * s) / math.cosh(kd) * np.cos(th)
    return u, v, pd
