"""The rotor-model contract (in the spirit of FMI co-simulation).

A rotor model is a class with

    initialise(params: dict) -> None
        validate and store parameters; raise ValueError naming the bad parameter.
    step(t, dt, body_state, environment) -> (force, moment)
        the wrench of the rotor on the body for the step starting at t: force [N] and moment
        about the CG [N m], both in WORLD coordinates. body_state has position (3,), q (4,),
        v (3,), omega (3,) as rigid_body.BodyState (or the BodyState message: use
        `state_arrays`). environment is an `Environment`.
    save_state() -> object, restore_state(object)      (optional, for models with memory)

A model that acts along its shaft (rotor/shaft.py) turns the body's attitude and the hub offset
`environment.hub` into a force at the hub and returns that force with its moment r_hub x F
(plus any torque) about the CG. The Environment only grows fields with defaults, so a model
written against an older one keeps working.

Models are stateless between calls unless they implement save/restore. The same class serves
live runs (the rotor service, or in-process) and replays of recorded body states.
"""
from dataclasses import dataclass
from typing import Optional

import numpy as np


@dataclass(frozen=True)
class Environment:
    """What a rotor model knows of its surroundings at a step."""
    hub_height: float        # [m] hub above the local water surface (still-water level for now)
    weight: float            # [N] the body's weight m g
    rho_air: float = 1.225   # [kg/m^3]
    up: tuple = (0.0, 0.0, 1.0)
    hub: tuple = (0.0, 0.0, 0.0)   # [m] the hub's offset from the CG, body axes (scene [rotor] hub)
    wind: tuple = (0.0, 0.0, 0.0)  # [m/s] the air's velocity, world axes
    # a flight controller's commands, increments on the model's own settings [deg]:
    # {"collective": .., "cyclic_long": .., "cyclic_lat": ..}; None without a controller
    controls: Optional[dict] = None
    contact_time: Optional[float] = None  # [s] when the fuselage first touched the water


def state_arrays(s):
    """(x, q, v, omega_world) of a rigid_body.BodyState or a ditch.v1.BodyState message."""
    if hasattr(s, "position"):
        p, o, v, w = s.position, s.orientation, s.velocity, s.angular_velocity
        return (np.array([p.x, p.y, p.z]), np.array([o.w, o.x, o.y, o.z]),
                np.array([v.x, v.y, v.z]), np.array([w.x, w.y, w.z]))
    from rigid_body.rotation import matrix  # numpy: no numba in a rotor's process
    return s.x, s.q, s.v, matrix(s.q) @ s.omega


def check_params(model: str, params: dict, known: set) -> None:
    unknown = set(params) - known
    if unknown:
        raise ValueError(f"rotor {model}: unknown parameter(s) {', '.join(sorted(unknown))} "
                         f"(known: {', '.join(sorted(known))})")


def number(model: str, params: dict, name: str, default=None) -> float:
    """A finite real number (not a bool, not a string that looks like one)."""
    v = params.get(name, default)
    if v is None:
        raise ValueError(f"rotor {model}: parameter {name} is required")
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"rotor {model}: parameter {name} must be a number, got {v!r}")
    if not np.isfinite(v):
        raise ValueError(f"rotor {model}: parameter {name} must be finite, got {v!r}")
    return float(v)


def positive(model: str, params: dict, name: str, default=None) -> float:
    v = number(model, params, name, default)
    if not v > 0:
        raise ValueError(f"rotor {model}: parameter {name} must be positive, got {v}")
    return v


def flag(model: str, params: dict, name: str, default: bool = False) -> bool:
    """true or false (TOML booleans only: the string "false" is not false)."""
    v = params.get(name, default)
    if not isinstance(v, bool):
        raise ValueError(f"rotor {model}: parameter {name} must be true or false, got {v!r}")
    return v
