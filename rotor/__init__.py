"""Rotor models: map (t, body state, environment) to a wrench at the hub.

Contract (after FMI co-simulation): `initialise(params)`, `step(t, dt, state, environment) ->
(force, moment)` in world coordinates [N, N m about the CG]. Only `constant-fraction` exists yet;
the rotor issue adds momentum theory with ground effect, spool-down and plugins.
"""
from .models import MODELS, ConstantFraction, make_model

__all__ = ["MODELS", "ConstantFraction", "make_model"]
