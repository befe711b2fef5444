"""A simple flight controller: holds a pitch and a roll attitude with the cyclic and a descent
rate with the collective (PID on each), from the body state, until the fuselage touches the
water; then the collective holds its last value and the cyclic keeps the attitude
(after_contact = "hold-attitude", default) or holds as well ("freeze"). Its outputs are
increments on the rotor's own collective and cyclic [deg], passed to the rotor model in
Environment.controls.

Sign conventions (forward f, up u in body axes; right = f x u): pitch is nose-up positive,
roll right-wing-down positive; positive longitudinal cyclic tilts the thrust forward (a
nose-down moment for a hub above the CG), positive lateral cyclic tilts it right (right wing
down). So
    cyclic_long = -(kp e + ki int e) + kd q          e = pitch target - pitch, q = pitch rate
    cyclic_lat  =  (kp e + ki int e) - kd p          e = roll target - roll,   p = roll rate
    collective  =   kp e + ki int e                  e = -descent_rate - v_z
with the integrals started at the trim the stack solves before the first step (trim_controls).
"""
import math

import numpy as np

from .interface import check_params, number, state_arrays

DEG = math.pi / 180.0

GAINS = {  # defaults for a 1:10 medium helicopter (6 kg, hub ~0.3 m above the CG); deg per unit
    "kp_pitch": 0.8, "ki_pitch": 0.5, "kd_pitch": 0.15,   # deg cyclic per deg, deg s, deg/s
    "kp_roll": 0.8, "ki_roll": 0.5, "kd_roll": 0.15,
    "kp_descent": 3.0, "ki_descent": 6.0,                 # deg collective per m/s, per m
}
LIMITS = {"collective_range": 15.0, "cyclic_range": 12.0}  # |increment| [deg]


def attitude(q, omega_world, forward=(1.0, 0.0, 0.0), up=(0.0, 0.0, 1.0)):
    """(pitch, roll, pitch rate, roll rate) [rad, rad/s] of a body-to-world quaternion."""
    from rigid_body.rotation import matrix  # numpy: no numba in a rotor's process
    rot = matrix(np.asarray(q, float))
    f, u = rot @ np.asarray(forward, float), rot @ np.asarray(up, float)
    right = np.cross(f, u)
    pitch = math.asin(max(-1.0, min(1.0, f[2])))
    roll = math.asin(max(-1.0, min(1.0, -right[2])))
    w = np.asarray(omega_world, float)
    return pitch, roll, float(w @ right), float(w @ f)


class Controller:
    """params: pitch, roll [deg] (targets, default: the attitude at the start), descent_rate
    [m/s] (positive down; default: the start's), the gains of GAINS, collective_range and
    cyclic_range (limits of the increments [deg]), forward and up (body axes, default +x, +z),
    trim (default true: start from the controls that balance the start's forces and moments)."""

    params = {"pitch", "roll", "descent_rate", "forward", "up", "trim", "after_contact", *GAINS, *LIMITS}

    def initialise(self, params: dict) -> None:
        n = "controller"
        check_params(n, params, self.params)
        self.targets = {k: (number(n, params, k) if k in params else None)
                        for k in ("pitch", "roll", "descent_rate")}
        self.gains = {k: number(n, params, k, v) for k, v in GAINS.items()}
        for k, v in self.gains.items():
            if v < 0:
                raise ValueError(f"{n}: gain {k} must be >= 0, got {v}")
        self.limits = {k: number(n, params, k, v) for k, v in LIMITS.items()}
        for k, v in self.limits.items():
            if not v > 0:
                raise ValueError(f"{n}: {k} must be positive, got {v}")
        self.forward = _axis(n, params, "forward", (1.0, 0.0, 0.0))
        self.up = _axis(n, params, "up", (0.0, 0.0, 1.0))
        if abs(float(np.dot(self.forward, self.up))) > 1e-6:
            raise ValueError(f"{n}: forward {list(self.forward)} and up {list(self.up)} must be perpendicular")
        self.after_contact = params.get("after_contact", "hold-attitude")
        if self.after_contact not in ("hold-attitude", "freeze"):
            raise ValueError(f"{n}: after_contact must be \"hold-attitude\" or \"freeze\", got "
                             f"{self.after_contact!r}")
        self.trim = params.get("trim", True)
        if not isinstance(self.trim, bool):
            raise ValueError(f"{n}: trim must be true or false, got {self.trim!r}")
        self.integral = None   # (pitch, roll, descent) integrators, with the trim folded in
        self.last_t, self.frozen = None, None

    def start(self, state, trim=(0.0, 0.0, 0.0)):
        """Take the missing targets from the starting state; integrators at the trim."""
        _, q, v, w = state_arrays(state)
        pitch, roll, _, _ = attitude(q, w, self.forward, self.up)
        t = self.targets
        self.target = (t["pitch"] * DEG if t["pitch"] is not None else pitch,
                       t["roll"] * DEG if t["roll"] is not None else roll,
                       t["descent_rate"] if t["descent_rate"] is not None else -float(v[2]))
        g = self.gains
        c0, long0, lat0 = trim
        # integrator values that give the trim with zero error: u = +-ki I
        self.integral = [-long0 / g["ki_pitch"] if g["ki_pitch"] else 0.0,
                         lat0 / g["ki_roll"] if g["ki_roll"] else 0.0,
                         c0 / g["ki_descent"] if g["ki_descent"] else 0.0]
        self.bias = (0.0 if g["ki_pitch"] else long0, 0.0 if g["ki_roll"] else lat0,
                     0.0 if g["ki_descent"] else c0)

    def controls(self, t, state, contact=False) -> dict:
        """{collective, cyclic_long, cyclic_lat} increments [deg] at this state. From the
        contact on, the collective holds its last value (no descent rate to keep on the water);
        the cyclic keeps the attitude (after_contact = "hold-attitude") or holds too ("freeze")."""
        if self.frozen is not None and self.after_contact == "freeze":
            return self.frozen
        if self.integral is None:
            self.start(state)
        _, q, v, w = state_arrays(state)
        pitch, roll, q_rate, p_rate = attitude(q, w, self.forward, self.up)
        e = ((self.target[0] - pitch) / DEG, (self.target[1] - roll) / DEG,
             -self.target[2] - float(v[2]))
        dt = 0.0 if self.last_t is None else max(t - self.last_t, 0.0)
        self.last_t = t
        g, lim = self.gains, self.limits
        kp = (g["kp_pitch"], g["kp_roll"], g["kp_descent"])
        ki = (g["ki_pitch"], g["ki_roll"], g["ki_descent"])
        sign = (-1.0, 1.0, 1.0)   # how each error moves its control (module docstring)
        damp = (g["kd_pitch"] * q_rate / DEG, -g["kd_roll"] * p_rate / DEG, 0.0)
        limit = (lim["cyclic_range"], lim["cyclic_range"], lim["collective_range"])
        u = []
        for i in range(3):
            trial = self.integral[i] + e[i] * dt
            raw = sign[i] * (kp[i] * e[i] + ki[i] * trial) + damp[i] + self.bias[i]
            # anti-windup: no integration while the control is held at its limit by this error
            if abs(raw) <= limit[i] or raw * sign[i] * e[i] < 0:
                self.integral[i] = trial
            u.append(_clip(sign[i] * (kp[i] * e[i] + ki[i] * self.integral[i]) + damp[i] + self.bias[i],
                           limit[i]))
        if contact and self.frozen is None:
            self.frozen = {"collective": u[2], "cyclic_long": u[0], "cyclic_lat": u[1]}
        if self.frozen is not None:
            u[2] = self.frozen["collective"]
            if self.after_contact == "freeze":
                return self.frozen
        return {"collective": u[2], "cyclic_long": u[0], "cyclic_lat": u[1]}

    def save_state(self):
        return {"integral": list(self.integral) if self.integral is not None else None,
                "last_t": self.last_t, "frozen": dict(self.frozen) if self.frozen else None,
                "target": getattr(self, "target", None), "bias": getattr(self, "bias", None)}

    def restore_state(self, s):
        self.integral, self.last_t, self.frozen = s["integral"], s["last_t"], s["frozen"]
        if s["target"] is not None:
            self.target, self.bias = tuple(s["target"]), tuple(s["bias"])


def _clip(x, limit):
    return max(-limit, min(limit, x))


def _axis(model, params, name, default):
    """A unit 3-vector parameter (normalised), or a ValueError naming it."""
    v = params.get(name, default)
    ok = isinstance(v, (list, tuple)) and len(v) == 3 and all(
        isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in v)
    if not ok or not any(v):
        raise ValueError(f"{model}: {name} must be a non-zero 3-vector, got {v!r}")
    a = np.asarray(v, float)
    return tuple(float(c) for c in a / np.linalg.norm(a))


def hold_errors(params: dict, ts, states, window=1.0) -> dict:
    """Max |error| of pitch, roll [deg] and descent rate [m/s] against the targets a controller
    of these params takes (from the first state where not given) over the last `window` seconds
    of (ts, states) (rigid_body.BodyState), and their means."""
    from rigid_body.rotation import matrix  # numpy: no numba in a rotor's process
    ctl = Controller()
    ctl.initialise(dict(params))
    ctl.start(states[0])
    ts = np.asarray(ts, float)
    sel = ts >= ts[-1] - window - 1e-12
    if not sel.any():
        raise ValueError("no body states in the window")
    rows = []
    for s in (st for st, keep in zip(states, sel) if keep):
        w = matrix(s.q) @ s.omega
        pitch, roll, _, _ = attitude(s.q, w, ctl.forward, ctl.up)
        rows.append((math.degrees(pitch - ctl.target[0]), math.degrees(roll - ctl.target[1]),
                     -s.v[2] - ctl.target[2]))
    e = np.array(rows)
    return {"pitch_deg": float(np.abs(e[:, 0]).max()), "roll_deg": float(np.abs(e[:, 1]).max()),
            "descent_mps": float(np.abs(e[:, 2]).max()), "pitch_mean_deg": float(e[:, 0].mean()),
            "roll_mean_deg": float(e[:, 1].mean()), "descent_mean_mps": float(e[:, 2].mean()),
            "targets": [math.degrees(ctl.target[0]), math.degrees(ctl.target[1]), ctl.target[2]]}
