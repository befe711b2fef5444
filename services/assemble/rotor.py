"""The scene's rotor as a wrench function of (t, body state, water level), the same in-process,
in the rotor service and in replay; and where the rotor looks for the water under its hub."""
import numpy as np

from rigid_body import quaternion as quat


def rotor_of(scene, body):
    """The scene's rotor as a callable (t, state, water_level=None) -> (force, moment) [world],
    or None. Without a measured level the hub height is taken above the still-water level."""
    if scene.rotor is None:
        return None
    from rotor import Environment, make_model, state_arrays
    g = float(np.linalg.norm(scene.sph.gravity))
    model = make_model(scene.rotor.model, scene.rotor.param_dict)
    weight = body.props.mass * g
    hub = np.asarray(scene.rotor.hub, float)
    water = scene.sph.still_water_level
    vertical = 2  # rigid-body (3D) frame: z up

    name = scene.rotor.model

    def wrench(t, state, water_level=None):
        x, q, _, _ = state_arrays(state)
        hub_z = x[vertical] + (quat.to_matrix(q) @ hub)[vertical]
        level = water if water_level is None else water_level
        return checked_step(model, name, t, state, Environment(hub_height=hub_z - level, weight=weight,
                                                             hub=tuple(hub)))
    wrench.model = model
    return wrench


def save_rotor(model):
    """The model's memory for a checkpoint (None for a stateless model: no save_state)."""
    save = getattr(model, "save_state", None)
    return None if save is None else save()


def check_rotor_state(model, name: str) -> None:
    """A model's save_state() must give what a checkpoint can hold (JSON, numpy arrays):
    said at the start of a run, not at its first checkpoint minutes later."""
    from rotor import RotorModelError
    from .checkpoint import _encode
    import json
    try:
        json.dumps(save_rotor(model), default=_encode)
    except (TypeError, ValueError) as e:
        raise RotorModelError(f"rotor model {name!r}: save_state() returned what a checkpoint "
                              f"cannot hold ({e}); return numbers, strings, lists, dicts or numpy "
                              f"arrays, or turn checkpoints off ([checkpoint] every_minutes = 0)") from None


def restore_rotor(model, state, name: str) -> None:
    """Give a model back its saved memory; a saved memory the model cannot take is an error."""
    if state is None:
        return
    restore = getattr(model, "restore_state", None)
    if restore is None:
        from rotor import RotorModelError
        raise RotorModelError(f"rotor model {name!r} has saved state in the checkpoint but no "
                              f"restore_state()")
    restore(state)


def checked_step(model, name: str, t: float, state, env):
    """model.step, with a plugin's exception or a result that is not two finite 3-vectors
    reported as a RotorModelError naming the model and the time (never blamed on the fluid)."""
    from rotor import RotorModelError
    try:
        out = model.step(t, 0.0, state, env)
    except Exception as e:
        raise RotorModelError(f"rotor model {name!r} failed at t = {t:.6g} s: "
                              f"{type(e).__name__}: {e}") from None
    try:
        force, moment = (np.asarray(v, float).reshape(3) for v in out)
    except (TypeError, ValueError):
        raise RotorModelError(f"rotor model {name!r} at t = {t:.6g} s returned {out!r}; expected "
                              f"(force, moment), two 3-vectors [N, N m]") from None
    if not (np.all(np.isfinite(force)) and np.all(np.isfinite(moment))):
        raise RotorModelError(f"rotor model {name!r} at t = {t:.6g} s returned a non-finite "
                              f"wrench: force {force.tolist()}, moment {moment.tolist()}")
    return force, moment


def rotor_probe(scene):
    """(hub offset [body axes, 3D], probe radius, body half size [horizontal]) for the water
    level under the rotor: columns within the rotor radius (or the body size), outside the
    body's footprint."""
    cfg = scene.bodies[0]
    half = np.asarray(cfg.size[:-1], float) / 2 + scene.sph.dp
    radius = float(scene.rotor.param_dict.get("radius", 0.0)) or 2.0 * float(max(cfg.size))
    return np.asarray(scene.rotor.hub, float), max(radius, float(half.max()) + 4 * scene.sph.h), half
