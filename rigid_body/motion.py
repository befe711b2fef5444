"""Prescribed motion: a body whose CG translation (and pitch) follow given functions of time
instead of the loads. The fluid still pushes on it; that wrench is logged (the force it takes to
hold the motion is m a - F_fluid - m g).

A *signal* is a function of time with a known integral:

    constant(value)          value for all t
    table(times, values)     piecewise linear through the rows (times strictly increasing),
                             held at the end values outside them
    callable(f)              f(t) -> value (numbers), e.g. a user's `module:function`

A `Prescribed` motion takes one translation signal, either the CG `velocity` [m/s] (integrated
exactly for constants and tables, by Simpson's rule over a step for callables) or the CG
`displacement` from the initial position [m], and optionally the `pitch` change from the initial
pitch [deg] (nose-up about +y, the convention of sph_engine.shapes.pitch_quaternion). Vectors
have the SPH dimension's entries (2D: x, z). `fixed()` is the body held where it starts.
"""
import math
from typing import Callable, NamedTuple, Optional

import numpy as np

from .dynamics import BodyState
from .quaternion import pitch_quaternion


class Signal(NamedTuple):
    """value(t) -> (n,) array; integral(t0, t1) -> (n,) array; slope(t) -> (n,) array."""
    value: Callable
    integral: Callable
    slope: Callable
    n: int


def constant(value) -> Signal:
    v = np.atleast_1d(np.asarray(value, float))
    return Signal(lambda t: v.copy(), lambda t0, t1: v * (t1 - t0), lambda t: np.zeros_like(v),
                  v.size)


def table(times, values) -> Signal:
    """Piecewise-linear signal through (times[k], values[k]); times strictly increasing."""
    t = np.asarray(times, float)
    y = np.asarray(values, float).reshape(len(t), -1)
    if t.size < 2 or np.any(np.diff(t) <= 0):
        raise ValueError("times must be strictly increasing (at least two rows)")
    # cumulative integral at the rows (trapezoids are exact for a piecewise-linear signal)
    cum = np.concatenate([np.zeros((1, y.shape[1])),
                          np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t)[:, None], axis=0)])
    slopes = np.diff(y, axis=0) / np.diff(t)[:, None]

    def value(s):
        return np.array([np.interp(s, t, y[:, j]) for j in range(y.shape[1])])

    def antiderivative(s):  # integral from t[0] to s, the end values held outside
        if s <= t[0]:
            return (s - t[0]) * y[0]
        if s >= t[-1]:
            return cum[-1] + (s - t[-1]) * y[-1]
        k = int(np.searchsorted(t, s, side="right") - 1)
        return cum[k] + (s - t[k]) * (y[k] + 0.5 * (s - t[k]) * slopes[k])

    def slope(s):
        if s < t[0] or s >= t[-1]:
            return np.zeros(y.shape[1])
        return slopes[int(np.searchsorted(t, s, side="right") - 1)].copy()

    return Signal(value, lambda t0, t1: antiderivative(t1) - antiderivative(t0), slope, y.shape[1])


def from_callable(f: Callable, n: int) -> Signal:
    """A user's f(t) -> n numbers (checked at each call: a wrong length or a NaN stops the run
    with the function named)."""
    name = getattr(f, "__qualname__", repr(f))

    def value(t):
        v = np.atleast_1d(np.asarray(f(float(t)), float))
        if v.shape != (n,) or not np.all(np.isfinite(v)):
            raise ValueError(f"{name}({t!r}) returned {v!r}; expected {n} finite numbers")
        return v

    def integral(t0, t1):  # Simpson's rule: exact for cubics over the step
        return (t1 - t0) / 6.0 * (value(t0) + 4.0 * value(0.5 * (t0 + t1)) + value(t1))

    def slope(t):
        eps = 1e-6 * max(1.0, abs(t))
        if t < eps:  # one-sided at the start: f need not exist before t = 0
            return (value(t + eps) - value(t)) / eps
        return (value(t + eps) - value(t - eps)) / (2.0 * eps)

    return Signal(value, integral, slope, n)


class Prescribed(NamedTuple):
    """The motion of a body: translation `velocity` or `displacement` signal (SPH dimension
    entries), optional `pitch` change signal [deg]; `dim` the SPH dimension."""
    dim: int
    velocity: Optional[Signal] = None
    displacement: Optional[Signal] = None
    pitch: Optional[Signal] = None

    @property
    def name(self) -> str:
        return "fixed" if self.velocity is None and self.displacement is None and self.pitch is None \
            else "prescribed"


def fixed(dim: int) -> Prescribed:
    """Held at its initial pose: an obstacle in the flow."""
    return Prescribed(dim)


def _to3(v, dim):
    v = np.asarray(v, float)
    return np.array([v[0], 0.0, v[1]]) if dim == 2 else v


def translation(motion: Prescribed, x0, t: float, previous=None, dt: float = 0.0):
    """(position (3,), velocity (3,), acceleration (3,)) of the CG at time t, world. A velocity
    signal is integrated over the last step from the previous position when there is one (a
    callable's Simpson rule is then accurate to O(dt^5) per step), else from 0."""
    d = motion.dim
    if motion.velocity is not None:
        s = motion.velocity
        x = (previous.x + _to3(s.integral(t - dt, t), d) if previous is not None and dt > 0
             else np.asarray(x0, float) + _to3(s.integral(0.0, t), d))
        return x, _to3(s.value(t), d), _to3(s.slope(t), d)
    if motion.displacement is not None:
        s = motion.displacement
        return (np.asarray(x0, float) + _to3(s.value(t), d), _to3(s.slope(t), d),
                np.zeros(3))
    return np.asarray(x0, float).copy(), np.zeros(3), np.zeros(3)


def state_at(motion: Prescribed, x0, pitch0: float, t: float, previous: Optional[BodyState] = None,
             dt: float = 0.0) -> BodyState:
    """The body state at t. x0: initial CG (3,); pitch0 [deg]. Accelerations: the signal's
    slope, or with `previous` the change of velocity over the step dt (what an accelerometer on
    the moving body would read)."""
    x, v, a = translation(motion, x0, t, previous, dt)
    deg = pitch0 + (float(motion.pitch.value(t)[0]) if motion.pitch is not None else 0.0)
    rate = float(motion.pitch.slope(t)[0]) if motion.pitch is not None else 0.0
    q = pitch_quaternion(deg, motion.dim)
    omega = np.array([0.0, math.radians(rate if motion.dim == 3 else -rate), 0.0])  # about y
    alpha = np.zeros(3)
    if previous is not None and dt > 0:
        a = (v - previous.v) / dt
        alpha = (omega - previous.omega) / dt
    return BodyState(x, q, v, omega, a, alpha)
