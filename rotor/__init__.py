"""Rotor models: map (t, body state, environment) to a wrench on the body.

See rotor/interface.py for the contract. Built-in: constant-fraction, momentum-ground-effect,
spool-down (on either), shaft-rotor (blade element and Glauert inflow, along the shaft, at the hub). Third-party models: entry-point group `ditchsim.rotor_models`, or a
`module:Class` path.
"""
from .interface import Environment, state_arrays
from .shaft import ShaftRotor
from .models import ConstantFraction, MomentumGroundEffect, SpoolDown, ground_effect_factor, spool_factor
from .registry import BUILTIN, ENTRY_POINT_GROUP, RotorModelError, available, make_model

__all__ = ["BUILTIN", "ENTRY_POINT_GROUP", "ConstantFraction", "Environment", "MomentumGroundEffect",
           "RotorModelError", "ShaftRotor", "SpoolDown", "available", "ground_effect_factor", "make_model",
           "spool_factor", "state_arrays"]
