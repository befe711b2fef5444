"""Built-in rotor models: constant fraction of the weight (the paper's 67 %, capped at 2/3 after
14 CFR 29.563), momentum theory with the ground effect of Cheeseman & Bennett (1955), and spool-down
(thrust ~ Omega^2 with Omega(t) for quadratic or constant torque)."""
import math

import numpy as np

from .interface import check_params, flag, number, positive

CFR_29_563_CAP = 2.0 / 3.0  # rotor lift through the CG at most 2/3 of the weight (14 CFR 29.563)


def _thrust_vector(thrust, env):
    return thrust * np.asarray(env.up, float), np.zeros(3)


class ConstantFraction:
    """Thrust = fraction x weight, straight up through the CG (the paper's 67 % case).
    params: fraction (default 2/3; above 2/3 only with allow_above_cap = true)."""

    name = "constant-fraction"
    params = {"fraction", "allow_above_cap"}

    def initialise(self, params: dict) -> None:
        check_params(self.name, params, self.params)
        self.fraction = number(self.name, params, "fraction", CFR_29_563_CAP)
        if self.fraction < 0:
            raise ValueError(f"rotor {self.name}: parameter fraction must be >= 0, got {self.fraction}")
        if self.fraction > CFR_29_563_CAP + 1e-12 and not flag(self.name, params, "allow_above_cap"):
            raise ValueError(f"rotor {self.name}: fraction {self.fraction} exceeds the 2/3 of "
                             f"14 CFR 29.563; set allow_above_cap = true to override")

    def thrust(self, t, env) -> float:
        return self.fraction * env.weight

    def step(self, t, dt, state, env):
        return _thrust_vector(self.thrust(t, env), env)


def ground_effect_factor(z_over_r: float, z_min_over_r: float) -> float:
    """Cheeseman & Bennett (1955), hover at constant power: T_IGE / T_inf = 1 / (1 - (R/4z)^2),
    with z/R clipped at z_min_over_r (the formula is singular at z/R = 1/4)."""
    zr = max(z_over_r, z_min_over_r)
    return 1.0 / (1.0 - (1.0 / (4.0 * zr)) ** 2)


class MomentumGroundEffect:
    """Momentum theory with the Cheeseman-Bennett ground (water) effect.
    params: radius [m] (required), fraction of the weight out of ground effect (default 2/3,
    capped as constant-fraction), z_min_over_R (clip, default 0.5, must exceed 0.25)."""

    name = "momentum-ground-effect"
    params = {"radius", "fraction", "allow_above_cap", "z_min_over_R"}

    def initialise(self, params: dict) -> None:
        check_params(self.name, params, self.params)
        self.radius = positive(self.name, params, "radius")
        self.base = ConstantFraction()
        self.base.initialise({k: params[k] for k in ("fraction", "allow_above_cap") if k in params})
        self.z_min = number(self.name, params, "z_min_over_R", 0.5)
        if not self.z_min > 0.25:
            raise ValueError(f"rotor {self.name}: z_min_over_R must be above 0.25 (the "
                             f"singularity), got {self.z_min}")

    def thrust(self, t, env) -> float:
        return self.base.thrust(t, env) * ground_effect_factor(env.hub_height / self.radius, self.z_min)

    def induced_velocity(self, thrust, env) -> float:
        """Hover induced velocity v_h = sqrt(T / (2 rho A)) [m/s]."""
        return math.sqrt(thrust / (2.0 * env.rho_air * math.pi * self.radius ** 2))

    def step(self, t, dt, state, env):
        return _thrust_vector(self.thrust(t, env), env)


def spool_factor(t: float, tau: float, torque: str) -> float:
    """Thrust over its initial value as the rotor slows: torque ~ Omega^2 gives
    Omega = Omega0/(1 + t/tau), thrust (1 + t/tau)^-2; constant torque gives Omega = Omega0 (1 - t/tau),
    thrust (1 - t/tau)^2 until the rotor stops at t = tau."""
    if t <= 0.0:
        return 1.0
    if torque == "quadratic":
        return 1.0 / (1.0 + t / tau) ** 2
    return max(0.0, 1.0 - t / tau) ** 2


class SpoolDown:
    """Thrust decaying as the rotor slows, from t_start [s], over tau [s], torque "quadratic"
    (default) or "constant", applied to a base model (default constant-fraction) whose
    parameters sit beside these."""

    name = "spool-down"
    own = {"tau", "torque", "t_start", "base"}

    def initialise(self, params: dict) -> None:
        base_name = params.get("base", "constant-fraction")
        if base_name not in (ConstantFraction.name, MomentumGroundEffect.name):
            raise ValueError(f"rotor {self.name}: base must be constant-fraction or "
                             f"momentum-ground-effect, got {base_name!r}")
        base_cls = BUILTIN[base_name]
        check_params(self.name, params, self.own | base_cls.params)
        self.tau = positive(self.name, params, "tau")
        self.torque = params.get("torque", "quadratic")
        if self.torque not in ("quadratic", "constant"):
            raise ValueError(f"rotor {self.name}: torque must be quadratic or constant, got {self.torque!r}")
        self.t_start = number(self.name, params, "t_start", 0.0)
        self.base = base_cls()
        self.base.initialise({k: v for k, v in params.items() if k in base_cls.params})

    def thrust(self, t, env) -> float:
        return self.base.thrust(t, env) * spool_factor(t - self.t_start, self.tau, self.torque)

    def step(self, t, dt, state, env):
        return _thrust_vector(self.thrust(t, env), env)


BUILTIN = {c.name: c for c in (ConstantFraction, MomentumGroundEffect, SpoolDown)}  # + registry's

