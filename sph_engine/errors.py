"""The engine's error for a run gone unphysical, numba-free: the CLI catches it without loading
the engine (numba and the kernels, ~0.25 s of every `ditch` command's start)."""


class StabilityError(RuntimeError):
    """The run became unphysical; the message names step, time, particle and likely cause."""
