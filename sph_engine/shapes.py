"""Body shapes behind one interface: a new shape is one class here (and its tests).

Every shape lives in its own body axes with the centre of gravity at the origin and answers:

    shape.surface(pts)          -> (signed distance (M,) [m], > 0 outside; outward unit normal
                                   of the nearest surface point (dim, M)), pts (dim, M)
    shape.inside(pts, depth)    -> mask of points more than `depth` inside
    shape.particles(dp, layers, fill, center, rot)
                                -> body particles (offsets (dim, M), normals (dim, M)), body axes
    shape.depth(offsets, normals)  depth of body particles below the surface (mDBC ghosts)
    shape.mass_properties(mass, inertia=None)
                                -> rigid_body.MassProperties (3D tensor; a 2D shape is a prism of
                                   unit depth along y, its mass per metre)
    shape.volume, shape.bounds, shape.extents, shape.origin (the CG in the shape's own input
    coordinates, e.g. mesh coordinates)

and declares its scene keys (`keys`: name -> (kind, default or REQUIRED, help)) so the scene
parser checks them without knowing the shape. `analytic` shapes have a test cheap enough for the
stability guard to run on every step.

Particle placement (paper section 3.1.3/3.1.5): body particles sit on the fluid lattice
(cell centres (k + 1/2) dp for the `exact` fill, k dp for `paper`) at the body's initial pose, so
the fluid displaced is exactly the lattice points inside the shape; `exact` keeps the points
inside within `layers` dp of the surface, `paper` those within dp/2 of it on either side. The box
keeps its own body-centred lattice (`box_surface`), which the paper's Tables 2-3 count.

This module imports no numba and no solver: the body and rotor services use the mass
properties without loading the engine.
"""
import math
from typing import ClassVar

import numpy as np

REQUIRED = object()
# kinds of scene values a shape may declare (services/scene/parse.py checks them, naming the
# key): "vector" (dim numbers), "vector3", "positive", "string", "file", "units"


class ShapeError(ValueError):
    """A shape parameter that cannot make a body; `key` is the scene key at fault."""

    def __init__(self, key: str, message: str):
        super().__init__(message)
        self.key = key


SHAPES = {}


def register(cls):
    """Add a shape class to the registry under its scene name (`shape = "<name>"`)."""
    SHAPES[cls.name] = cls
    return cls


def _positive_definite(inertia, key="inertia"):
    i = np.asarray(inertia, float)
    if i.shape == (3,):
        i = np.diag(i)
    if i.shape != (3, 3) or not np.allclose(i, i.T):
        raise ShapeError(key, "must be 3 principal moments or a symmetric 3 x 3 tensor")
    if np.any(np.linalg.eigvalsh(i) <= 0):
        raise ShapeError(key, "must be positive definite")
    return i


def pitch_quaternion(deg: float, dim: int = 3) -> np.ndarray:
    """Attitude (w, x, y, z) of an initial nose-up pitch: x runs forward to aft, so nose-up is a
    positive rotation about +y. In 2D the body turns the (x, z) plane the other way (a 2D angle
    is minus the pitch about +y). The one place this convention lives."""
    from scipy.spatial.transform import Rotation
    return Rotation.from_euler("y", deg if dim == 3 else -deg, degrees=True).as_quat(scalar_first=True)


def pitch_rotation(deg: float, dim: int) -> np.ndarray:
    """The (dim, dim) rotation of that pitch (2D: the (x, z) block)."""
    from scipy.spatial.transform import Rotation
    r = Rotation.from_quat(pitch_quaternion(deg, dim), scalar_first=True).as_matrix()
    return r if dim == 3 else np.ascontiguousarray(r[np.ix_([0, 2], [0, 2])])


def to_3d(v, dim: int, depth: float = 1.0) -> tuple:
    """A 2D (x, z) body-axes vector as 3D (x, depth, z); 3D as it is."""
    v = [float(c) for c in v]
    return (v[0], depth, v[1]) if dim == 2 else tuple(v)


def lattice(lo, hi, dp, fill):
    """Fluid-lattice points (dim, M) covering the world box [lo, hi]."""
    shift = 0.5 if fill == "exact" else 0.0
    axes = [(np.arange(math.floor(a / dp - shift) - 1, math.ceil(b / dp - shift) + 2) + shift) * dp
            for a, b in zip(lo, hi)]
    return np.stack([m.ravel() for m in np.meshgrid(*axes, indexing="ij")])


class Shape:
    name: ClassVar[str] = ""
    dims: ClassVar[tuple] = (2, 3)
    keys: ClassVar[dict] = {}
    analytic: ClassVar[bool] = True

    def __init__(self, dim: int, **values):
        self.dim = dim
        self.values = values

    # --- construction from and back to scene keys -------------------------------------
    @classmethod
    def from_keys(cls, dim: int, values: dict) -> "Shape":
        """The shape from its parsed scene keys (defaults filled in); raises ShapeError."""
        if dim not in cls.dims:
            raise ShapeError("shape", f"{cls.name!r} is a {' or '.join(f'{d}D' for d in cls.dims)} "
                                      f"shape; the tank is {dim}D")
        full = {k: (values[k] if k in values else spec[1]) for k, spec in cls.keys.items()}
        missing = [k for k, v in full.items() if v is REQUIRED]
        if missing:
            raise ShapeError(missing[0], f"missing (required for shape = \"{cls.name}\")")
        return cls(dim, **full)

    def to_keys(self) -> dict:
        """The scene keys that make this shape again (defaults left out)."""
        return {k: v for k, v in self.values.items() if v != self.keys[k][1]}

    def __eq__(self, other):
        return type(self) is type(other) and self.dim == other.dim and self.values == other.values

    def __hash__(self):
        return hash((self.name, self.dim, repr(sorted(self.values.items()))))

    def __repr__(self):
        return f"{type(self).__name__}({self.dim}D, {self.values})"

    # --- geometry ----------------------------------------------------------------------
    origin = property(lambda self: np.zeros(self.dim))

    @property
    def bounds(self):
        raise NotImplementedError

    def corners(self) -> np.ndarray:
        """The 2^dim corners of the bounding box (dim, 2^dim), body axes."""
        lo, hi = (np.asarray(b, float) for b in self.bounds)
        return np.stack([m.ravel() for m in np.meshgrid(*zip(lo, hi), indexing="ij")])

    def bounds_at(self, rot):
        """(lo, hi) of the box around the bounding box turned by rot (e.g. the initial pitch)."""
        c = np.asarray(rot, float) @ self.corners()
        return c.min(axis=1), c.max(axis=1)

    @property
    def extents(self) -> tuple:
        lo, hi = self.bounds
        return tuple(float(v) for v in np.asarray(hi) - np.asarray(lo))

    @property
    def volume(self) -> float:
        raise NotImplementedError

    def surface(self, pts):
        raise NotImplementedError

    def inside(self, pts, depth: float = 0.0):
        pts = np.asarray(pts, float).reshape(self.dim, -1)
        return self.surface(pts)[0] < -depth

    def deep_inside_test(self, dp: float):
        """The guard's test (fluid past the outer layer's centres), or None when too costly."""
        return (lambda local: self.inside(local, 0.5 * dp)) if self.analytic else None

    def particles(self, dp, layers=1, fill="exact", center=None, rot=None):
        """Body particles on the fluid lattice at the initial pose (center, rot: world), in body
        axes: points inside within `layers` dp of the surface (exact) or within dp/2 (paper)."""
        center = np.zeros(self.dim) if center is None else np.asarray(center, float)
        rot = np.eye(self.dim) if rot is None else np.asarray(rot, float)
        lo, hi = self.bounds_at(rot)
        pts = lattice(center + lo - 2 * dp, center + hi + 2 * dp, dp, fill)
        local = rot.T @ (pts - center[:, None])
        d, n = self.surface(local)
        keep = ((d < 0) & (d >= -layers * dp)) if fill == "exact" else (np.abs(d) <= 0.5 * dp)
        return np.ascontiguousarray(local[:, keep]), np.ascontiguousarray(n[:, keep])

    def depth(self, offsets, normals):
        """Depth of body particles below the surface [m] (mDBC mirrors them through it)."""
        return np.maximum(-self.surface(np.asarray(offsets, float))[0], 0.0)

    # --- mass properties ---------------------------------------------------------------
    def uniform_inertia(self, mass: float) -> np.ndarray:
        """Inertia (3, 3) about the CG of the uniform solid (2D: prism of unit depth in y)."""
        raise NotImplementedError

    def mass_properties(self, mass: float, inertia=None):
        import rigid_body
        if not mass > 0:
            raise ShapeError("mass", f"must be positive, got {mass}")
        i = self.uniform_inertia(mass) if inertia is None or len(inertia) == 0 \
            else _positive_definite(np.reshape(inertia, (3, 3)) if len(inertia) == 9 else inertia)
        return rigid_body.MassProperties(float(mass), np.zeros(3), np.asarray(i, float))


@register
class Box(Shape):
    """A box centred on its CG: `size` = [Lx, Lz] (2D) or [Lx, Ly, Lz] (3D)."""
    name = "box"
    keys = {"size": ("vector", REQUIRED, "edge lengths [m]")}

    def __init__(self, dim, size):
        size = tuple(float(s) for s in size)
        for i, s in enumerate(size):
            if not s > 0:
                raise ShapeError(f"size[{i}]", f"must be positive, got {s}")
        super().__init__(dim, size=size)
        self.half = 0.5 * np.asarray(size)

    bounds = property(lambda self: (-self.half, self.half))
    volume = property(lambda self: float(np.prod(self.values["size"])))

    def surface(self, pts):
        q = np.abs(pts) - self.half[:, None]
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=0)
        d = np.where(np.all(q <= 0, axis=0), q.max(axis=0), outside)
        # nearest face outward (inside), or towards the point (outside)
        face = np.argmax(q, axis=0)
        n = np.zeros_like(pts)
        n[face, np.arange(pts.shape[1])] = np.where(pts[face, np.arange(pts.shape[1])] >= 0, 1.0, -1.0)
        out = np.any(q > 0, axis=0)
        if out.any():
            g = np.maximum(q[:, out], 0.0) * np.sign(pts[:, out])
            n[:, out] = g / np.linalg.norm(g, axis=0)
        return d, n

    def inside(self, pts, depth=0.0):  # exact and one pass: the stability guard calls it
        return np.all(np.abs(pts) < (self.half - depth)[:, None], axis=0)

    def particles(self, dp, layers=1, fill="exact", center=None, rot=None):
        from .bodies import box_surface  # its own body-centred lattice (paper Tables 2-3)
        return box_surface(self.values["size"], dp, layers, fill)

    def depth(self, offsets, normals):
        from .mdbc import box_depth
        return box_depth(offsets, normals, self.values["size"])

    def uniform_inertia(self, mass):
        import rigid_body
        return rigid_body.box(to_3d(self.values["size"], self.dim), mass).inertia


class _Ball(Shape):
    keys = {"radius": ("positive", REQUIRED, "radius [m]")}

    def __init__(self, dim, radius):
        if not radius > 0:
            raise ShapeError("radius", f"must be positive, got {radius}")
        super().__init__(dim, radius=float(radius))
        self.r = float(radius)

    bounds = property(lambda self: (np.full(self.dim, -self.r), np.full(self.dim, self.r)))

    def surface(self, pts):
        dist = np.linalg.norm(pts, axis=0)
        n = np.zeros_like(pts)
        n[-1] = 1.0  # the centre: any direction
        nz = dist > 0
        n[:, nz] = pts[:, nz] / dist[nz]
        return dist - self.r, n


@register
class Circle(_Ball):
    """A circular cylinder (2D: a disc in the x-z plane, unit depth along y)."""
    name = "circle"
    dims = (2,)
    volume = property(lambda self: math.pi * self.r ** 2)

    def uniform_inertia(self, mass):
        ixz = mass * (3 * self.r ** 2 + 1.0) / 12.0  # the unit-depth prism about x and z
        return np.diag([ixz, 0.5 * mass * self.r ** 2, ixz])


@register
class Sphere(_Ball):
    name = "sphere"
    dims = (3,)
    volume = property(lambda self: 4.0 / 3.0 * math.pi * self.r ** 3)

    def uniform_inertia(self, mass):
        return np.eye(3) * 0.4 * mass * self.r ** 2


@register
class Mesh(Shape):
    """A closed triangle mesh (STL, OBJ, PLY: what trimesh reads), 3D. `file` (absolute, or
    relative to the scene file), `units` of the file, `cg` in mesh coordinates (default: the
    uniform solid's centre of mass)."""
    name = "stl"
    dims = (3,)
    analytic = False
    keys = {"file": ("file", REQUIRED, "mesh file"), "units": ("units", "m", "units of the file"),
            "cg": ("vector3", (), "CG in mesh coordinates [m]")}

    def __init__(self, dim, file, units="m", cg=()):
        from .mesh_particles import MeshError, load_mesh
        try:
            mesh, self.repaired = load_mesh(file, units)
        except MeshError as e:
            raise ShapeError("file", str(e)) from None
        super().__init__(dim, file=str(file), units=units, cg=tuple(cg))
        self._origin = np.asarray(cg, float) if cg else np.asarray(mesh.center_mass, float)
        mesh.apply_translation(-self._origin)
        self.mesh = mesh  # body axes: CG at the origin

    origin = property(lambda self: self._origin.copy())
    bounds = property(lambda self: (self.mesh.bounds[0], self.mesh.bounds[1]))
    volume = property(lambda self: float(self.mesh.volume))

    def surface(self, pts):
        from .mesh_particles import signed_distance
        d, _, tri = signed_distance(self.mesh, np.asarray(pts, float).T)
        return d, np.ascontiguousarray(self.mesh.face_normals[tri].T)

    def inside(self, pts, depth=0.0):
        from .mesh_particles import inside_mesh
        pts = np.asarray(pts, float).reshape(3, -1)
        lo, hi = self.mesh.bounds
        near = np.all((pts >= lo[:, None]) & (pts <= hi[:, None]), axis=0)
        mask = np.zeros(pts.shape[1], bool)
        if near.any():  # closest points only within the mesh's bounds (they cost)
            mask[np.flatnonzero(near)] = inside_mesh(self.mesh, pts[:, near].T, depth)
        return mask

    def particles(self, dp, layers=1, fill="exact", center=None, rot=None):
        from .mesh_particles import mesh_particles
        center = np.zeros(3) if center is None else np.asarray(center, float)
        rot = np.eye(3) if rot is None else np.asarray(rot, float)
        world = self.mesh.copy()
        tf = np.eye(4)
        tf[:3, :3], tf[:3, 3] = rot, center
        world.apply_transform(tf)
        pts, nrm, self.report = mesh_particles(world, dp, layers, fill)
        c = center[:, None]
        return np.ascontiguousarray(rot.T @ (pts - c)), np.ascontiguousarray(rot.T @ nrm)

    def uniform_inertia(self, mass):
        import rigid_body
        return rigid_body.from_mesh(self.mesh, mass=mass, cg=np.zeros(3),
                                    name=self.values["file"]).inertia
