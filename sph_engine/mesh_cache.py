"""Checked meshes kept on disk, so that reading a scene with a mesh body does not import trimesh.

A run reads its scene in every process (launcher, SPH, body, rotor, recorder) and `import
trimesh` alone costs 0.7 s of CPU here (it loads scipy.spatial, networkx and more), ~3 s of a
two-core machine's start for the helicopter scene. Only the SPH needs the mesh's geometry (its
particles); the others need what the check found (vertices and faces in metres, volume, centre
of mass, inertia). So the first process to check a mesh (`mesh_particles.load_mesh`, trimesh)
keeps that here, and the next ones read it back with numpy.

Content-addressed: the key is the sha256 of the file's bytes, the units, the repair flag, this
module's FORMAT and trimesh's version, so an edited mesh, other options or another trimesh is a
new entry; nothing goes stale. An entry is written whole (a temporary file, then a rename), so
processes that check the same mesh at once never read half of one; an entry that cannot be read
back (a truncated or foreign file) is checked afresh and rewritten. A mesh that fails its check
is not kept (its error is raised again, from the file). Where the cache folder cannot be
written, every read checks the mesh, as before.

Folder: $DITCH_CACHE_DIR/meshes, else $XDG_CACHE_HOME/ditchsim/meshes, else
~/.cache/ditchsim/meshes. Deleting it is always safe.
"""
import hashlib
import os
import tempfile
from importlib import metadata
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .mesh_particles import load_mesh

FORMAT = 1  # raise when what an entry holds or means changes
# formats whose file is the whole mesh (a .gltf may read buffers from other files, which the key
# would not cover: such meshes are checked every time)
WHOLE = (".stl", ".ply", ".obj", ".off", ".glb")


class CheckedMesh(NamedTuple):
    """A closed, outward-oriented triangle mesh in metres, in the file's coordinates."""
    vertices: np.ndarray        # (V, 3) float64 [m]
    faces: np.ndarray           # (F, 3) int64, counter-clockwise seen from outside
    volume: float               # [m^3], > 0
    center_mass: np.ndarray     # (3,) [m], of the uniform solid
    moment_inertia: np.ndarray  # (3, 3) [m^5]: unit density, about center_mass, file axes
    repaired: str               # what the check repaired ("" for nothing)


def cache_dir():
    """The cache folder, or None (no home directory to be found: no cache)."""
    root = os.environ.get("DITCH_CACHE_DIR")
    if root:
        return Path(root) / "meshes"
    try:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    except RuntimeError:
        return None
    return base / "ditchsim" / "meshes"


_CHECK = []  # what checks (its code's digest, trimesh's version), found once per process


def _key(data: bytes, suffix: str, units: str, repair: bool) -> str:
    """What decides a check's result: the file's bytes and kind (trimesh reads by the suffix),
    the options, the code that checks (mesh_particles.py, as jit_cache does for numba's) and
    the trimesh that reads."""
    if not _CHECK:
        from . import mesh_particles
        try:
            version = metadata.version("trimesh")
        except metadata.PackageNotFoundError:
            version = "?"
        code = hashlib.sha256(Path(mesh_particles.__file__).read_bytes()).hexdigest()
        _CHECK.append(f"{code}\0{version}")
    h = hashlib.sha256(data)
    h.update(f"\0{suffix}\0{units}\0{int(bool(repair))}\0{FORMAT}\0{_CHECK[0]}".encode())
    return h.hexdigest()


def _of(mesh, repaired: str) -> CheckedMesh:
    return CheckedMesh(np.array(mesh.vertices, float), np.array(mesh.faces, np.int64),
                       float(mesh.volume), np.array(mesh.center_mass, float),
                       np.array(mesh.moment_inertia, float), str(repaired))


def _read(path: Path):
    """The entry at `path`, or None when there is none or it is not one of ours."""
    try:
        with np.load(path, allow_pickle=False) as z:
            m = CheckedMesh(np.array(z["vertices"], float), np.array(z["faces"], np.int64),
                            float(z["volume"]), np.array(z["center_mass"], float),
                            np.array(z["moment_inertia"], float), str(z["repaired"]))
    except Exception:  # whatever is wrong with the file (zip, npy, fields), it is no entry
        return None
    v, f = m.vertices, m.faces
    if (v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0
            or not np.all(np.isfinite(v)) or f.min() < 0 or f.max() >= len(v)
            or not m.volume > 0 or m.center_mass.shape != (3,)
            or m.moment_inertia.shape != (3, 3)):
        return None
    return m


def _write(path: Path, m: CheckedMesh) -> None:
    """Best effort: a cache we cannot write costs the next reader a check, nothing else."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                np.savez(f, vertices=m.vertices, faces=m.faces, volume=m.volume,
                         center_mass=m.center_mass, moment_inertia=m.moment_inertia,
                         repaired=np.array(m.repaired))
            os.replace(tmp, path)
        except BaseException:
            os.unlink(tmp)
            raise
    except OSError:
        pass


def checked_mesh(path, units: str = "m", name: str = "", repair: bool = False):
    """(CheckedMesh, trimesh.Trimesh or None) of a mesh file: from the cache when it holds this
    file's check (then no trimesh object: build one with `to_trimesh` if the geometry is needed),
    else checked by `load_mesh` (the same MeshError for a mesh that cannot be a body) and kept."""
    p = Path(path)
    entry = None  # where this check is kept: none for a file we cannot read (load_mesh says
    # why), a format in several files or no cache folder
    folder, suffix = cache_dir(), p.suffix.lower()
    if folder is not None and suffix in WHOLE:
        try:
            entry = folder / f"{_key(p.read_bytes(), suffix, units, repair)}.npz"
        except OSError:
            pass
    m = _read(entry) if entry is not None else None
    if m is not None:
        return m, None
    mesh, repaired = load_mesh(p, units, name=name or str(path), repair=repair)
    m = _of(mesh, repaired)
    if entry is not None:
        _write(entry, m)
    return m, mesh


def distance(points, vertices, faces) -> np.ndarray:
    """Distance [m] from each point (3, n) to the nearest of the triangles (numpy: the scene
    checks of body probes ask this of a few points, without importing trimesh). Per point over
    all faces: closest point on a triangle by its Voronoi regions (Ericson, Real-Time Collision
    Detection, 2005, sec. 5.1.5). A degenerate triangle is skipped (its edges are its
    neighbours' in a closed mesh)."""
    a, b, c = (np.asarray(vertices, float)[np.asarray(faces)[:, i]] for i in range(3))
    ab, ac, bc = b - a, c - a, c - b
    out = np.empty(np.shape(points)[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        for i, p in enumerate(np.asarray(points, float).T):
            ap, bp, cp = p - a, p - b, p - c
            d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
            d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
            d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
            va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
            # the face's interior, then each region that wins over it, last one first
            denom = va + vb + vc
            q = a + ab * (vb / denom)[:, None] + ac * (vc / denom)[:, None]
            on_bc = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)
            q = np.where(on_bc[:, None], b + bc * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))[:, None], q)
            on_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
            q = np.where(on_ac[:, None], a + ac * (d2 / (d2 - d6))[:, None], q)
            q = np.where(((d6 >= 0) & (d5 <= d6))[:, None], c, q)
            on_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
            q = np.where(on_ab[:, None], a + ab * (d1 / (d1 - d3))[:, None], q)
            q = np.where(((d3 >= 0) & (d4 <= d3))[:, None], b, q)
            q = np.where(((d1 <= 0) & (d2 <= 0))[:, None], a, q)
            dist = np.linalg.norm(q - p, axis=1)
            out[i] = np.min(np.where(np.isfinite(dist), dist, np.inf))
    return out


def to_trimesh(m: CheckedMesh, shift=None):
    """The checked mesh as a trimesh.Trimesh (already processed: not processed again), its
    vertices moved by `shift` [m]."""
    import trimesh
    v = m.vertices if shift is None else m.vertices + np.asarray(shift, float)
    return trimesh.Trimesh(vertices=v, faces=m.faces, process=False)
