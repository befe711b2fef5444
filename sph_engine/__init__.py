"""Weakly-compressible SPH: particles, kernels, neighbour search, pair terms, boundaries, bodies,
integrator and the stability guard. Plain library: no processes, no network, no schemas."""
