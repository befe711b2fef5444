"""Finding rotor models: built-ins, the entry-point group `ditchsim.rotor_models`, or a
`module:Class` path given in the scene, or an FMU (`fmu:PATH`). Nothing of this project needs editing to add one."""
import importlib
from importlib import metadata

from . import models
from .shaft import ShaftRotor

BUILTIN = {**models.BUILTIN, ShaftRotor.name: ShaftRotor}

ENTRY_POINT_GROUP = "ditchsim.rotor_models"


class RotorModelError(ValueError):
    """A rotor model that cannot be found, imported or initialised; names the model."""


def available() -> dict:
    """name -> (where it comes from, loader) for every model this environment offers."""
    out = {name: ("built-in", cls) for name, cls in BUILTIN.items()}
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        dist = ep.dist.name if ep.dist is not None else "?"
        out.setdefault(ep.name, (f"entry point {ep.value} ({dist})", ep))
    return out


def load_class(name: str):
    """The class of model `name` (built-in, entry point, module:Class, or fmu:PATH)."""
    if name.startswith("fmu:"):  # an FMI co-simulation unit (rotor/fmu.py)
        import functools
        from .fmu import FmuRotor
        return functools.partial(FmuRotor, name[4:])
    models = available()
    if name in models:
        where, obj = models[name]
        if isinstance(obj, metadata.EntryPoint):
            try:
                return obj.load()
            except Exception as e:
                raise RotorModelError(f"rotor model {name!r} ({where}) failed to import: "
                                      f"{type(e).__name__}: {e}") from None
        return obj
    if ":" in name:
        module, _, attr = name.partition(":")
        try:
            return getattr(importlib.import_module(module), attr)
        except Exception as e:
            raise RotorModelError(f"rotor model {name!r} failed to import: {type(e).__name__}: {e}") from None
    raise RotorModelError(f"unknown rotor model {name!r} (available: {', '.join(sorted(models))}; "
                          f"or give module:Class)")


def make_model(name: str, params: dict):
    """An initialised model instance; any failure is a RotorModelError naming the model."""
    cls = load_class(name)
    try:
        model = cls()
        model.initialise(dict(params))
    except RotorModelError:
        raise
    except Exception as e:
        raise RotorModelError(f"rotor model {name!r}: {e}") from None
    for attr in ("initialise", "step"):
        if not callable(getattr(model, attr, None)):
            raise RotorModelError(f"rotor model {name!r} has no {attr}() method")
    return model
