"""Weakly-compressible SPH: particles, kernels, neighbour search, pair terms, boundaries, bodies,
integrator and the stability guard. Plain library: no processes, no network, no schemas."""
from pathlib import Path as _Path

from .jit_cache import refresh as _refresh

# before any compiled function runs: numba's cache must not outlive a change in another file
# of the package (jit_cache.py); rigid_body, the other compiled package, goes with it
_refresh([_Path(__file__).parent, _Path(__file__).parent.parent / "rigid_body"])
