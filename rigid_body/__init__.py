"""6-DOF rigid-body library: state, Newton-Euler integrator, mass properties. No processes.

Its names load on first use (PEP 562): `import rigid_body.rotation` (what a scene's checks use)
does not import numba, which the integrator needs and a process that only reads scenes does not."""
_EXPORTS = {"DOF_NAMES": "dynamics", "Body": "dynamics", "BodyState": "dynamics",
            "angular_momentum_world": "dynamics", "initial_state": "dynamics",
            "kinetic_energy": "dynamics", "make_body": "dynamics",
            "point_acceleration": "dynamics", "step": "dynamics",
            "MassProperties": "mass", "box": "mass", "from_mesh": "mass"}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'rigid_body' has no attribute {name!r}")
    import importlib
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
