"""Floating bodies in the fluid: body particles, their rigid placement, and the fluid wrench.

Body particles sit on the body surface (lattice type 1: one layer; type 2: two layers, paper
section 3.1.3) and carry outward normals in the body frame. Each step the engine places them by
the exact rigid transform of the body pose, x = X + R r, v = V + w x (R r), and sums the fluid
force and moment about the CG over them, serially in generation order so that the same inputs
give bit-identical sums.

Conventions, as for tanks (particles.py):
- `exact`: particles at the centres of the body's dp-cells, the outer layer dp/2 inside the
  surface, so the fluid lattice outside is displaced by exactly the body volume;
- `paper`: lattice points k*dp on the surface of the closed box (6(n-1)^2 + 12(n-1) + 8 of them
  for an n x n x n cube, n = side/dp).
"""
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from .eos import pressure_field
from .particles import FILLS, _grid_points, cells_per_axis



class BodyParticles(NamedTuple):
    """Body-frame geometry of one body's particles: offsets from the CG (dim, M) [m] and outward
    unit normals (dim, M). Particle k has pid = first_pid + k in the particle arrays."""
    offsets: np.ndarray
    normals: np.ndarray
    first_pid: int = 0

    @property
    def n(self) -> int:
        return self.offsets.shape[1]


def box_surface(size, dp, layers=1, fill="exact"):
    """Particles of a box of `size` centred on the origin: (offsets (dim, M), normals (dim, M))."""
    size = np.asarray(size, float)
    half = 0.5 * size
    dim = size.size
    tol = 1e-9 * dp
    if fill == "exact":
        n = cells_per_axis(size, dp)
        step = size / n
        pts = _grid_points([-half[d] + (np.arange(n[d]) + 0.5) * step[d] for d in range(dim)])
        depth = np.min(half[:, None] - np.abs(pts), axis=0)  # distance inside the surface
        keep = depth < layers * dp - tol
    elif fill == "paper":
        n = np.rint(size / dp).astype(np.int64)
        pts = _grid_points([-half[d] + np.arange(n[d] + 1) * dp for d in range(dim)])
        depth = np.min(half[:, None] - np.abs(pts), axis=0)
        keep = depth < (layers - 1) * dp + tol
    else:
        raise ValueError(f"unknown fill convention {fill!r}; expected one of {FILLS}")
    pts = pts[:, keep]
    depth = depth[keep]
    # outward normal: the sum of the normals of the faces nearest the particle (corners: diagonal)
    gap = half[:, None] - np.abs(pts)
    nearest = gap <= depth[None, :] + tol
    normals = np.where(nearest, np.where(pts >= 0.0, 1.0, -1.0), 0.0)  # centre: any diagonal
    normals /= np.linalg.norm(normals, axis=0)
    return np.ascontiguousarray(pts), np.ascontiguousarray(normals)


def displaced_count(axes_points, lo, hi) -> int:
    """Fluid lattice points inside the closed box [lo, hi], counted axis by axis
    (axes_points: one 1D array of lattice coordinates per axis)."""
    tol = 1e-9
    return int(np.prod([np.count_nonzero((a >= l - tol) & (a <= h + tol))
                        for a, l, h in zip(axes_points, lo, hi)]))


def rotation_2d(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


@njit(parallel=True, cache=True)
def place_body(pos, vel, pid, first_pid, offsets, x_cg, rot, v_cg, omega, normals_world,
               normals):
    """Set body particles (pid in [first_pid, first_pid + M)) to x = X + R r, v = V + w x (R r).
    In 2D omega has one entry (about the out-of-plane axis). Also rotates the normals. Every
    particle is looked at (the body's are spread through the cell order), each on its own:
    in parallel."""
    dim, n = pos.shape
    m = offsets.shape[1]
    for i in prange(n):
        k = pid[i] - first_pid
        if k < 0 or k >= m:
            continue
        for a in range(dim):
            ra = 0.0
            na = 0.0
            for b in range(dim):
                ra += rot[a, b] * offsets[b, k]
                na += rot[a, b] * normals[b, k]
            pos[a, i] = x_cg[a] + ra
            normals_world[a, i] = na
        # w x r
        if dim == 2:
            rx = pos[0, i] - x_cg[0]
            ry = pos[1, i] - x_cg[1]
            vel[0, i] = v_cg[0] - omega[0] * ry
            vel[1, i] = v_cg[1] + omega[0] * rx
        else:
            rx = pos[0, i] - x_cg[0]
            ry = pos[1, i] - x_cg[1]
            rz = pos[2, i] - x_cg[2]
            vel[0, i] = v_cg[0] + omega[1] * rz - omega[2] * ry
            vel[1, i] = v_cg[1] + omega[2] * rx - omega[0] * rz
            vel[2, i] = v_cg[2] + omega[0] * ry - omega[1] * rx


@njit(parallel=True, cache=True)
def fluid_in_box(pos, kind, fluid_kind, x_cg, rot, lo, hi, mask):
    """mask[i] = 1 where particle i is fluid and lies in the box [lo, hi] of body axes
    (R^T (x_i - X), the body at X, R), else 0; returns how many. The tunnelling guard's first
    pass: of the whole fluid only the few particles in a body's bounding box go on to its
    exact, per-shape test (in numpy that test over every fluid particle took 8 % of a step
    at 20k particles)."""
    dim, n = pos.shape
    count = 0
    for i in prange(n):
        inside = 0
        if kind[i] == fluid_kind:
            inside = 1
            for a in range(dim):
                la = 0.0
                for b in range(dim):
                    la += rot[b, a] * (pos[b, i] - x_cg[b])
                if la < lo[a] or la > hi[a]:
                    inside = 0
        mask[i] = inside
        count += inside
    return count


@njit(parallel=True, cache=True)
def body_wrench(pos, acc, mass, pid, first_pid, m_body, x_cg, scratch):
    """Fluid force and moment about x_cg on the body: sum over its particles of m_k a_k and
    (x_k - X) x m_k a_k, added in generation order (pid), so the sum does not depend on how
    the particles happen to be sorted (nor on the threads: each particle's share goes to its
    own column of scratch in parallel, the sum is one thread's). scratch: (dim, M)
    per-particle m_k a_k."""
    dim, n = pos.shape
    for i in prange(n):
        k = pid[i] - first_pid
        if 0 <= k < m_body:
            for a in range(dim):
                scratch[a, k] = mass[i] * acc[a, i]
            if dim == 2:
                scratch[2, k] = (pos[0, i] - x_cg[0]) * scratch[1, k] - (pos[1, i] - x_cg[1]) * scratch[0, k]
            else:
                rx, ry, rz = pos[0, i] - x_cg[0], pos[1, i] - x_cg[1], pos[2, i] - x_cg[2]
                fx, fy, fz = scratch[0, k], scratch[1, k], scratch[2, k]
                scratch[3, k] = ry * fz - rz * fy
                scratch[4, k] = rz * fx - rx * fz
                scratch[5, k] = rx * fy - ry * fx
    out = np.zeros(scratch.shape[0])
    for k in range(m_body):
        for a in range(scratch.shape[0]):
            out[a] += scratch[a, k]
    return out


def skin_patches(offsets, patch: float):
    """Group body particles into patches: body-frame cubes of side `patch`. Returns (patch id
    per particle, patch centres (3 or 2, P))."""
    keys = np.floor(offsets / patch).astype(np.int64)
    uniq, idx = np.unique(keys, axis=1, return_inverse=True)
    idx = idx.ravel()
    counts = np.bincount(idx)
    centres = np.stack([np.bincount(idx, weights=offsets[d]) / counts for d in range(offsets.shape[0])])
    return idx, centres


def skin_pressure(rho, pid, first_pid, patch_idx, n_patches, rho0, b, gamma):
    """Mean gauge pressure [Pa] per patch from the body particles' densities (Tait, paper
    eq. 36; DBC body particles carry the fluid pressure at the wall)."""
    k = pid - first_pid
    sel = (k >= 0) & (k < patch_idx.size)
    p = pressure_field(rho[sel], rho0, b, gamma)
    ids = patch_idx[k[sel]]
    return np.bincount(ids, weights=p, minlength=n_patches) / np.maximum(
        np.bincount(ids, minlength=n_patches), 1)
