"""Unit quaternions q = (w, x, y, z) for attitude: body-to-world rotation. The per-step
operations are numba (the integrator calls them); `matrix`, `from_matrix` and `pitch_quaternion`
are plain numpy, from rigid_body.rotation (set-up code; `to_matrix` is `matrix` compiled)."""
import numpy as np
from numba import njit

from .rotation import from_matrix, matrix, pitch_quaternion  # numpy, for set-up code

__all__ = ["about_axis", "from_matrix", "matrix", "multiply", "pitch_quaternion", "to_matrix"]


@njit(cache=True)
def multiply(a, b):
    """Hamilton product a (x) b."""
    out = np.empty(4)
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]
    return out


to_matrix = njit(cache=True)(matrix)


@njit(cache=True)
def about_axis(axis, angle):
    """Rotation by `angle` about body axis 0, 1 or 2."""
    q = np.zeros(4)
    q[0] = np.cos(0.5 * angle)
    q[1 + axis] = np.sin(0.5 * angle)
    return q


