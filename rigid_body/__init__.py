"""6-DOF rigid-body library: state, Newton-Euler integrator, mass properties. No processes."""
from .dynamics import (DOF_NAMES, Body, BodyState, angular_momentum_world, initial_state,
                       kinetic_energy, make_body, point_acceleration, step)
from .mass import MassProperties, box, from_mesh

__all__ = ["DOF_NAMES", "Body", "BodyState", "MassProperties", "angular_momentum_world", "box",
           "from_mesh", "initial_state", "kinetic_energy", "make_body", "point_acceleration", "step"]
