"""Rotations in plain numpy for set-up code: no numba, no scipy (a scene is read by every process
of a run, the launcher and the recorder too, which need neither; numba costs 0.2-0.3 s to
import, scipy.spatial 0.3-0.5 s). Quaternions q = (w, x, y, z), body to world;
rigid_body.quaternion holds the compiled per-step operations and `to_matrix`, `matrix` compiled."""
import numpy as np


def matrix(q):
    """Rotation matrix R with x_world = R x_body (plain numpy, for setup code; `to_matrix` is
    this compiled)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    r = np.empty((3, 3))
    r[0, 0], r[0, 1], r[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    r[1, 0], r[1, 1], r[1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    r[2, 0], r[2, 1], r[2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    return r


def from_matrix(r):
    """Quaternion (w, x, y, z), w >= 0, of a proper rotation matrix, stable for any angle:
    from the largest of the trace and the diagonal (Shepperd 1978, J. Guidance Control 1(3);
    the choice scipy's Rotation.from_matrix makes), normalised. Outside numba: used when a
    body is made, not per step."""
    m = np.asarray(r, float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    big = int(np.argmax([m[0, 0], m[1, 1], m[2, 2], tr]))
    q = np.empty(4)
    if big == 3:
        q[:] = (1.0 + tr, m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1])
    else:
        i, j, k = big, (big + 1) % 3, (big + 2) % 3
        q[0] = m[k, j] - m[j, k]
        q[1 + i] = 1.0 - tr + 2.0 * m[i, i]
        q[1 + j] = m[j, i] + m[i, j]
        q[1 + k] = m[k, i] + m[i, k]
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def pitch_quaternion(deg: float, dim: int = 3) -> np.ndarray:
    """Attitude (w, x, y, z) of a nose-up pitch of `deg`: x runs forward to aft, so nose-up is a
    positive rotation about +y; in 2D the body turns the (x, z) plane the other way (a 2D angle
    is minus the pitch about +y). The one place this convention lives (sph_engine.shapes and
    rigid_body.motion use it)."""
    half = 0.5 * np.radians(deg if dim == 3 else -deg)
    return np.array([np.cos(half), 0.0, np.sin(half), 0.0])
