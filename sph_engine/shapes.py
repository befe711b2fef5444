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
# key): "vector" (dim numbers), "vector3", "positive", "number", "points" (a list of 2D points),
# "flag" (true or false), "string", "file", "units"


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
    """Attitude (w, x, y, z) of an initial nose-up pitch (rigid_body.rotation.pitch_quaternion:
    nose-up is a positive rotation about +y; a 2D angle is minus that)."""
    from rigid_body.rotation import pitch_quaternion as q  # numpy: no numba here
    return q(deg, dim)


def pitch_rotation(deg: float, dim: int) -> np.ndarray:
    """The (dim, dim) rotation of that pitch (2D: the (x, z) block)."""
    # numpy, not scipy's Rotation: scipy.spatial takes 0.5 s to import, and every process of
    # a run reads the scene
    from rigid_body.rotation import matrix
    r = matrix(pitch_quaternion(deg, dim))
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

    def distance(self, pts) -> np.ndarray:
        """Unsigned distance of points (dim, n), body axes, to the surface [m]."""
        return np.abs(self.surface(np.asarray(pts, float))[0])

    def inside(self, pts, depth: float = 0.0):
        """Points more than `depth` inside; the signed distance only for points within the
        bounding box (the stability guard asks this of every fluid particle each step)."""
        pts = np.asarray(pts, float).reshape(self.dim, -1)
        lo, hi = (np.asarray(b, float)[:, None] for b in self.bounds)
        near = np.flatnonzero(np.all((pts > lo + depth) & (pts < hi - depth), axis=0))
        mask = np.zeros(pts.shape[1], bool)
        if near.size:
            mask[near] = self.surface(pts[:, near])[0] < -depth
        return mask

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


def ball_surface(r: float, pts):
    """Signed distance and outward normal of a ball (disc in 2D) of radius r at the origin."""
    pts = np.asarray(pts, float)
    dist = np.linalg.norm(pts, axis=0)
    n = np.zeros_like(pts)
    n[-1] = 1.0  # the centre: any direction
    nz = dist > 0
    n[:, nz] = pts[:, nz] / dist[nz]
    return dist - r, n


class _Ball(Shape):
    keys = {"radius": ("positive", REQUIRED, "radius [m]")}

    def __init__(self, dim, radius):
        if not radius > 0:
            raise ShapeError("radius", f"must be positive, got {radius}")
        super().__init__(dim, radius=float(radius))
        self.r = float(radius)

    bounds = property(lambda self: (np.full(self.dim, -self.r), np.full(self.dim, self.r)))

    def surface(self, pts):
        return ball_surface(self.r, pts)


@register
class Circle(_Ball):
    """A circular cylinder (2D: a disc in the x-z plane, unit depth along y)."""
    name = "circle"
    dims = (2,)
    volume = property(lambda self: math.pi * self.r ** 2)

    def particles(self, dp, layers=1, fill="exact", center=None, rot=None):
        """Rings at the layer depths, ~dp apart along them (as the extrusions: no staircase)."""
        rings = [r for r in (disc_layer(self.r, d, dp) for d in layer_depths(dp, layers, fill))
                 if r is not None]
        if not rings:
            return super().particles(dp, layers, fill, center, rot)
        pts = np.concatenate(rings, axis=1)
        return np.ascontiguousarray(pts), np.ascontiguousarray(self.surface(pts)[1])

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
            "cg": ("vector3", (), "CG in mesh coordinates [m]"),
            "repair": ("flag", False, "let trimesh fill holes that are not flat")}

    def __init__(self, dim, file, units="m", cg=(), repair=False):
        from .mesh_cache import checked_mesh
        from .mesh_particles import MeshError
        try:  # the check from the mesh cache when it holds this file's: no trimesh to import
            self.checked, mesh = checked_mesh(file, units, repair=repair)
        except MeshError as e:
            raise ShapeError("file", str(e)) from None
        self.repaired = self.checked.repaired
        super().__init__(dim, file=str(file), units=units, cg=tuple(cg), repair=bool(repair))
        self._origin = np.asarray(cg, float) if cg else self.checked.center_mass.copy()
        if mesh is not None:
            mesh.apply_translation(-self._origin)
        self._mesh = mesh

    @property
    def mesh(self):
        """The trimesh.Trimesh in body axes (CG at the origin), built when first asked for."""
        if self._mesh is None:
            from .mesh_cache import to_trimesh
            self._mesh = to_trimesh(self.checked, -self._origin)
        return self._mesh

    origin = property(lambda self: self._origin.copy())
    vertices = property(lambda self: self.checked.vertices - self._origin)  # body axes
    faces = property(lambda self: self.checked.faces)
    volume = property(lambda self: self.checked.volume)

    @property
    def bounds(self):
        v = self.checked.vertices[self.checked.faces.ravel()] - self._origin
        return v.min(axis=0), v.max(axis=0)

    def surface(self, pts):
        from .mesh_particles import signed_distance
        d, _, tri = signed_distance(self.mesh, np.asarray(pts, float).T)
        return d, np.ascontiguousarray(self.mesh.face_normals[tri].T)

    def distance(self, pts):
        from .mesh_cache import distance  # numpy: no trimesh for the scene's probe checks
        return distance(np.asarray(pts, float).reshape(3, -1), self.vertices, self.faces)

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
        # the uniform solid's tensor about its centre of mass, moved to the CG (the origin) by
        # the parallel-axis theorem (rigid_body.from_mesh, from the check's numbers)
        m = self.checked
        d = self._origin - m.center_mass
        return m.moment_inertia * (mass / m.volume) + mass * (d @ d * np.eye(3) - np.outer(d, d))


# --- sections and extrusions: polygons, wedges, cylinders, prisms ---------------------------
def polygon_check(vertices, key="vertices"):
    """A closed, simple polygon ring (first vertex repeated last, as GeoJSON rings): returns the
    vertices (2, K) counter-clockwise without the repeat. Raises ShapeError naming what is wrong."""
    v = np.asarray(vertices, float)
    if v.ndim != 2 or v.shape[1] != 2:
        raise ShapeError(key, "expected a list of [x, z] points")
    if not np.all(np.isfinite(v)):
        raise ShapeError(key, "must be finite numbers")
    if len(v) < 4 or not np.array_equal(v[0], v[-1]):
        raise ShapeError(key, "the polygon is open: give at least 3 corners and repeat the first "
                              "point last to close the ring")
    v = v[:-1]
    edges = np.roll(v, -1, axis=0) - v
    scale = float(np.ptp(v, axis=0).max())
    if np.any(np.linalg.norm(edges, axis=1) <= 1e-12 * max(scale, 1e-300)):
        i = int(np.flatnonzero(np.linalg.norm(edges, axis=1) <= 1e-12 * max(scale, 1e-300))[0])
        raise ShapeError(key, f"corners {i} and {i + 1} coincide")
    k = len(v)
    for i in range(k):  # every pair of edges that do not share a corner must not meet
        for j in range(i + 2, k):
            if i == 0 and j == k - 1:
                continue
            if _segments_meet(v[i], v[(i + 1) % k], v[j], v[(j + 1) % k]):
                raise ShapeError(key, f"the polygon intersects itself (edge {i}-{i + 1} meets "
                                      f"edge {j}-{(j + 1) % k})")
    area = 0.5 * float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
    if abs(area) <= 1e-12 * scale * scale:
        raise ShapeError(key, "the polygon has no area")
    # clockwise rings are reversed keeping their first corner (particles are laid out
    # symmetrically about it)
    return np.ascontiguousarray((v if area > 0 else np.roll(v[::-1], 1, axis=0)).T)


def _segments_meet(a, b, c, d) -> bool:
    def orient(p, q, r):
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    def on(p, q, r):  # r on segment pq, given collinear
        return min(p[0], q[0]) <= r[0] <= max(p[0], q[0]) and min(p[1], q[1]) <= r[1] <= max(p[1], q[1])
    o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
    if o1 * o2 < 0 and o3 * o4 < 0:
        return True
    return ((o1 == 0 and on(a, b, c)) or (o2 == 0 and on(a, b, d)) or (o3 == 0 and on(c, d, a))
            or (o4 == 0 and on(c, d, b)))


def polygon_moments(v):
    """(area, centroid (2,), second moments about the centroid [Suu, Suv, Svv] / area) of a
    counter-clockwise polygon (2, K) (Green's theorem over its edges)."""
    x, z = v
    x1, z1 = np.roll(x, -1), np.roll(z, -1)
    cross = x * z1 - x1 * z
    area = 0.5 * cross.sum()
    c = np.array([((x + x1) * cross).sum(), ((z + z1) * cross).sum()]) / (6.0 * area)
    x, z, x1, z1 = x - c[0], z - c[1], x1 - c[0], z1 - c[1]
    cross = x * z1 - x1 * z
    suu = (cross * (x * x + x * x1 + x1 * x1)).sum() / 12.0
    svv = (cross * (z * z + z * z1 + z1 * z1)).sum() / 12.0
    suv = (cross * (x * z1 + 2 * x * z + 2 * x1 * z1 + x1 * z)).sum() / 24.0
    return float(area), c, np.array([suu, suv, svv]) / area


def polygon_surface(v, pts, chunk: int = 8192):
    """Signed distance (> 0 outside) and outward normal of the nearest surface point, for a
    counter-clockwise polygon v (2, K) and points (2, M); in chunks of points (the work arrays
    are (2, K, chunk))."""
    pts = np.asarray(pts, float)
    if pts.shape[1] > chunk:
        parts = [_polygon_surface(v, pts[:, i:i + chunk]) for i in range(0, pts.shape[1], chunk)]
        return np.concatenate([d for d, _ in parts]), np.concatenate([n for _, n in parts], axis=1)
    return _polygon_surface(v, pts)


def _polygon_surface(v, pts):
    a = v[:, :, None]                        # (2, K, 1) edge starts
    e = (np.roll(v, -1, axis=1) - v)[:, :, None]
    rel = pts[:, None, :] - a                # (2, K, M)
    s = np.clip((rel * e).sum(0) / (e * e).sum(0), 0.0, 1.0)
    near = a + s * e                         # nearest point of each edge
    dist = np.linalg.norm(pts[:, None, :] - near, axis=0)
    k = np.argmin(dist, axis=0)
    m = np.arange(pts.shape[1])
    d = dist[k, m]
    # inside: even-odd rule, a horizontal ray to +x crossing the edges
    x0, z0 = v
    x1, z1 = np.roll(v, -1, axis=1)
    px, pz = pts[0][None, :], pts[1][None, :]
    straddle = (z0[:, None] > pz) != (z1[:, None] > pz)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = x0[:, None] + (pz - z0[:, None]) * (x1 - x0)[:, None] / (z1 - z0)[:, None]
    inside = (np.count_nonzero(straddle & (xc > px), axis=0) % 2) == 1
    # normal: the edge's outward normal (dz, -dx) where the nearest point is on an edge's
    # interior or the point is inside; from the nearest point towards an outside point
    edge_n = np.stack([e[1, :, 0], -e[0, :, 0]])
    edge_n /= np.linalg.norm(edge_n, axis=0)
    n = edge_n[:, k].copy()
    toward = pts - near[:, k, m]
    far = (~inside) & (d > 0)
    n[:, far] = toward[:, far] / d[far]
    return np.where(inside, -d, d), n


def ring_offset(ring, depth: float):
    """A counter-clockwise ring (2, K) moved `depth` inward: every edge shifted along its inward
    normal, corners where the shifted neighbours meet (the miter). None when the ring collapses
    there (an edge reverses or the ring crosses itself: the shape is thinner than 2 depth)."""
    if depth == 0.0:
        return ring
    e = np.roll(ring, -1, axis=1) - ring
    t = e / np.linalg.norm(e, axis=0)
    n = np.stack([-t[1], t[0]])                 # inward (left) normals of a CCW ring
    n_prev = np.roll(n, 1, axis=1)
    denom = 1.0 + (n * n_prev).sum(axis=0)
    if np.any(denom < 1e-6):                     # a spike: the neighbours fold back
        return None
    out = ring + depth * (n + n_prev) / denom
    e2 = np.roll(out, -1, axis=1) - out
    if np.any((e2 * e).sum(axis=0) <= 0.0):      # an edge shrank past zero and reversed
        return None
    try:
        return polygon_check(np.concatenate([out, out[:, :1]], axis=1).T)
    except ShapeError:
        return None


def ear_clip(ring) -> list:
    """Triangles (i, j, k), counter-clockwise, covering a simple counter-clockwise ring (2, K)."""
    idx = list(range(ring.shape[1]))
    tris = []

    def cross(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    guard = 0
    while len(idx) > 3 and guard < 10 * ring.shape[1] ** 2:
        guard += 1
        for n in range(len(idx)):
            i, j, k = idx[n - 1], idx[n], idx[(n + 1) % len(idx)]
            a, b, c = ring[:, i], ring[:, j], ring[:, k]
            if cross(a, b, c) <= 0:  # a reflex (or flat) corner is not an ear
                continue
            others = [m for m in idx if m not in (i, j, k)]
            if any(cross(a, b, ring[:, m]) >= 0 and cross(b, c, ring[:, m]) >= 0
                   and cross(c, a, ring[:, m]) >= 0 for m in others):
                continue
            tris.append((i, j, k))
            idx.pop(n)
            break
    tris.append(tuple(idx))
    return tris


def ring_samples(ring, dp: float) -> np.ndarray:
    """Points (2, N) along a closed ring at arc-length spacing ~dp, at the centres of N equal
    arcs from vertex 0 (a ring symmetric about vertex 0 gives symmetric points)."""
    closed = np.concatenate([ring, ring[:, :1]], axis=1)
    seg = np.linalg.norm(np.diff(closed, axis=1), axis=0)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(3, int(round(cum[-1] / dp)))
    s = (np.arange(n) + 0.5) * cum[-1] / n
    return np.stack([np.interp(s, cum, closed[0]), np.interp(s, cum, closed[1])])


def disc_samples(r: float, dp: float) -> np.ndarray:
    n = max(3, int(round(2 * math.pi * r / dp)))
    a = (np.arange(n) + 0.5) * 2 * math.pi / n
    return np.stack([r * np.cos(a), r * np.sin(a)])


def disc_layer(r: float, depth: float, dp: float):
    """The ring `depth` inside a disc of radius r, ~dp apart; None past its middle."""
    return disc_samples(r - depth, dp) if r - depth > 0.25 * dp else None


def layer_depths(dp: float, layers: int, fill: str) -> list:
    """Depths below the surface of the body's particle layers: cell centres (k + 1/2) dp for the
    `exact` fill, k dp (the first on the surface) for `paper`."""
    return [(k + 0.5) * dp if fill == "exact" else k * dp for k in range(layers)]


class Extrusion(Shape):
    """A 2D section extruded along one axis: `section_surface(uv)` gives the section's signed
    distance and normal in its plane, `section_moments` its area and second moments. 2D shapes
    are the section alone (a prism of unit depth along y for their mass properties)."""
    axis = 1              # extrusion axis (3D); the section is in the other two, in order
    length = 1.0          # extruded length (3D) [m]

    def _section_axes(self):
        return [a for a in range(3) if a != self.axis]

    def section_bounds(self):
        raise NotImplementedError

    def section_surface(self, uv):
        raise NotImplementedError

    def section_moments(self):
        """(area, second moments [Suu, Suv, Svv] / area about the centroid at the origin)."""
        raise NotImplementedError

    @property
    def bounds(self):
        lo, hi = self.section_bounds()
        if self.dim == 2:
            return lo, hi
        blo, bhi = np.zeros(3), np.zeros(3)
        blo[self._section_axes()], bhi[self._section_axes()] = lo, hi
        blo[self.axis], bhi[self.axis] = -0.5 * self.length, 0.5 * self.length
        return blo, bhi

    @property
    def volume(self) -> float:
        return self.section_moments()[0] * (self.length if self.dim == 3 else 1.0)

    def surface(self, pts):
        pts = np.asarray(pts, float)
        if self.dim == 2:
            return self.section_surface(pts)
        uv = pts[self._section_axes()]
        ds, ns = self.section_surface(uv)
        da = np.abs(pts[self.axis]) - 0.5 * self.length
        sa = np.where(pts[self.axis] >= 0, 1.0, -1.0)
        # capped extrusion: the larger of the two inside; the corner distance outside both
        d = np.where((ds > 0) & (da > 0), np.hypot(ds, da), np.maximum(ds, da))
        n = np.zeros_like(pts)
        cap = da > ds
        sec = ~cap
        n[np.ix_(self._section_axes(), np.flatnonzero(sec))] = ns[:, sec]
        n[self.axis, cap] = sa[cap]
        both = (ds > 0) & (da > 0)
        if both.any():
            g = np.zeros((3, int(both.sum())))
            g[self._section_axes()] = ns[:, both] * ds[both]
            g[self.axis] = sa[both] * da[both]
            n[:, both] = g / np.linalg.norm(g, axis=0)
        return d, n

    def section_layer(self, depth: float, dp: float):
        """Points (2, N) of the section's layer `depth` inside its boundary, ~dp apart; None
        when the section is thinner than that."""
        raise NotImplementedError

    def section_ring(self) -> np.ndarray:
        """The section's boundary as a counter-clockwise ring (2, K) (curves as polygons)."""
        raise NotImplementedError

    def surface_mesh(self, depth_2d: float = 1.0):
        """A closed triangle mesh of the surface, 3D body axes: (vertices (V, 3), faces (F, 3)),
        outward-wound; 2D shapes extruded over depth_2d along y (for viewers)."""
        ring = self.section_ring()
        k = ring.shape[1]
        axis, length = (self.axis, self.length) if self.dim == 3 else (1, depth_2d)
        u, v = [a for a in range(3) if a != axis]
        verts = np.zeros((2 * k, 3))
        for side, a in enumerate((-0.5 * length, 0.5 * length)):
            verts[side * k:(side + 1) * k, u] = ring[0]
            verts[side * k:(side + 1) * k, v] = ring[1]
            verts[side * k:(side + 1) * k, axis] = a
        faces = []
        for i in range(k):
            j = (i + 1) % k
            faces += [(i, j, k + j), (i, k + j, k + i)]
        cap = ear_clip(ring)
        faces += [(c, b, a) for a, b, c in cap] + [(k + a, k + b, k + c) for a, b, c in cap]
        faces = np.array(faces, np.int64)
        # wind outward: (u, v, axis) may be a left-handed order of the axes
        if np.linalg.det(np.eye(3)[[u, v, axis]]) < 0:
            faces = faces[:, ::-1]
        return verts, faces

    def particles(self, dp, layers=1, fill="exact", center=None, rot=None):
        """Body particles that follow the surface (no lattice staircase on slanted or curved
        faces, which would make the slamming load ring as each step is wetted): 2D, `layers`
        rings at the layer depths, ~dp apart along them; 3D, those rings repeated along the
        extrusion every ~dp, and the end caps filled with rings down to the section's middle.
        Pose-independent (body axes). The fluid displaced is still the lattice points inside."""
        depths = layer_depths(dp, layers, fill)
        rings = []
        for d in depths:
            ring = self.section_layer(d, dp)
            if ring is None:
                break
            rings.append(ring)
        if not rings:  # thinner than a particle: the lattice points inside, as any shape
            return super().particles(dp, layers, fill, center, rot)
        extra = None
        if len(rings) < len(depths):
            # the section is thinner than the layers somewhere (a ring collapsed): the lattice
            # points deeper than the last ring fill the rest, so the wall keeps its thickness
            lat, _ = super().particles(dp, layers, fill, center, rot)
            deep = -self.surface(lat)[0] > depths[len(rings) - 1] + 0.5 * dp
            extra = lat[:, deep]
        if self.dim == 2:
            pts = np.concatenate(rings + ([extra] if extra is not None else []), axis=1)
        else:
            cap = list(rings)
            d = depths[-1] + dp
            while True:  # the caps are solid: rings down to the middle of the section
                ring = self.section_layer(d, dp)
                if ring is None:
                    break
                cap.append(ring)
                d += dp
            cap_pts = np.concatenate(cap, axis=1)
            side_pts = np.concatenate(rings, axis=1)
            na = max(1, int(round(self.length / dp)))
            step = self.length / na
            along = (-0.5 * self.length + (np.arange(na) + 0.5) * step if fill == "exact"
                     else -0.5 * self.length + np.arange(na + 1) * step)
            end = 0.5 * self.length - np.abs(along)  # depth below the nearer cap
            blocks = []
            for a, e in zip(along, end):
                sec = cap_pts if e < depths[-1] + 0.5 * dp else side_pts
                b = np.zeros((3, sec.shape[1]))
                b[self._section_axes()] = sec
                b[self.axis] = a
                blocks.append(b)
            if extra is not None:
                blocks.append(extra[:, np.abs(extra[self.axis]) < 0.5 * self.length - depths[-1] - 0.5 * dp])
            pts = np.concatenate(blocks, axis=1)
        _, n = self.surface(pts)
        return np.ascontiguousarray(pts), np.ascontiguousarray(n)

    def uniform_inertia(self, mass):
        """I = m (tr C - C), C the mass-normalised second moments: the section's in its plane,
        L^2/12 along the extrusion (2D: unit depth along y)."""
        _, s = self.section_moments()
        axis, length = (self.axis, self.length) if self.dim == 3 else (1, 1.0)
        u, v = [a for a in range(3) if a != axis]
        c = np.zeros((3, 3))
        c[u, u], c[v, v], c[u, v], c[v, u] = s[0], s[2], s[1], s[1]
        c[axis, axis] = length ** 2 / 12.0
        return mass * (np.trace(c) * np.eye(3) - c)


@register
class Polygon(Extrusion):
    """A polygon in the x-z plane (2D): `vertices` = [[x, z], ...], a closed ring (the first
    point repeated last), not self-intersecting, in the shape's own coordinates; the CG is the
    area centroid (`origin`, in those coordinates)."""
    name = "polygon"
    dims = (2,)
    keys = {"vertices": ("points", REQUIRED, "corners [[x, z], ...], the first repeated last")}

    def __init__(self, dim, vertices):
        ring = polygon_check(vertices)
        super().__init__(dim, vertices=tuple(tuple(float(c) for c in p) for p in vertices))
        self._area, self._origin, self._moments = polygon_moments(ring)
        self.ring = np.ascontiguousarray(ring - self._origin[:, None])  # CG at the origin

    origin = property(lambda self: self._origin.copy())

    def section_bounds(self):
        return self.ring.min(axis=1), self.ring.max(axis=1)

    def section_surface(self, uv):
        return polygon_surface(self.ring, np.asarray(uv, float))

    def section_moments(self):
        return self._area, self._moments

    def section_layer(self, depth, dp):
        ring = ring_offset(self.ring, depth)
        return None if ring is None else ring_samples(ring, dp)

    def section_ring(self):
        return self.ring


def wedge_vertices(deadrise: float, breadth: float, height: float = 0.0):
    """The ring of a symmetric wedge, keel at the origin pointing down (-z): chines at
    (+-breadth/2, breadth/2 tan(deadrise)), closed by a flat deck `height` above the keel (at
    least the chine height; default: at the chines, a triangle)."""
    if not 0.0 < deadrise < 90.0:
        raise ShapeError("deadrise", f"must be between 0 and 90 degrees (exclusive), got {deadrise}")
    if not breadth > 0:
        raise ShapeError("breadth", f"must be positive, got {breadth}")
    b = 0.5 * breadth
    zc = b * math.tan(math.radians(deadrise))
    top = max(float(height), zc)
    if height and height < zc:
        raise ShapeError("height", f"must be at least the chine height {zc:.6g} m "
                                   f"(breadth/2 tan(deadrise)), got {height}")
    ring = [(0.0, 0.0), (b, zc)] + ([(b, top), (-b, top)] if top > zc else []) + [(-b, zc), (0.0, 0.0)]
    return ring


_WEDGE_KEYS = {"deadrise": ("number", REQUIRED, "deadrise angle [deg], in (0, 90)"),
               "breadth": ("positive", REQUIRED, "chine-to-chine breadth [m]"),
               "height": ("number", 0.0, "deck height above the keel [m] (default: the chines)")}


@register
class Wedge(Polygon):
    """A 2D wedge by deadrise angle and breadth (keel down), a polygon from `wedge_vertices`.
    The CG is the area centroid; `center` places it."""
    name = "wedge"
    keys = _WEDGE_KEYS

    def __init__(self, dim, deadrise, breadth, height=0.0):
        try:
            super().__init__(dim, wedge_vertices(deadrise, breadth, height))
        except ShapeError as e:
            if e.key != "vertices":
                raise
            raise ShapeError("deadrise", f"{deadrise} deg with breadth {breadth} makes no wedge: "
                                         f"{e}") from None
        self.values = {"deadrise": float(deadrise), "breadth": float(breadth), "height": float(height)}

    @property
    def keel(self) -> np.ndarray:
        """The keel point in body axes (about the CG)."""
        return -self._origin


AXES = {"x": 0, "y": 1, "z": 2}


@register
class Cylinder(Extrusion):
    """A circular cylinder (3D): `radius`, `length`, `axis` = "x", "y" or "z" (default "y"),
    centred on its CG."""
    name = "cylinder"
    dims = (3,)
    keys = {"radius": ("positive", REQUIRED, "radius [m]"),
            "length": ("positive", REQUIRED, "length along the axis [m]"),
            "axis": ("string", "y", "axis direction: x, y or z")}

    def __init__(self, dim, radius, length, axis="y"):
        if axis not in AXES:
            raise ShapeError("axis", f"{axis!r} is not one of x, y, z")
        for key, v in (("radius", radius), ("length", length)):
            if not v > 0:
                raise ShapeError(key, f"must be positive, got {v}")
        super().__init__(dim, radius=float(radius), length=float(length), axis=axis)
        self.axis, self.length, self.r = AXES[axis], float(length), float(radius)

    def section_bounds(self):
        return np.full(2, -self.r), np.full(2, self.r)

    def section_surface(self, uv):
        return ball_surface(self.r, uv)

    def section_moments(self):
        return math.pi * self.r ** 2, np.array([0.25 * self.r ** 2, 0.0, 0.25 * self.r ** 2])

    def section_layer(self, depth, dp):
        return disc_layer(self.r, depth, dp)

    def section_ring(self):
        return disc_samples(self.r, 2 * math.pi * self.r / 48)


@register
class WedgePrism(Extrusion):
    """A wedge section (deadrise, breadth, deck height; keel down) extruded along y by `length`
    (3D): the 2D wedge-entry body as a finite model."""
    name = "wedge_prism"
    dims = (3,)
    keys = {**_WEDGE_KEYS, "length": ("positive", REQUIRED, "length along y [m]")}

    def __init__(self, dim, deadrise, breadth, length, height=0.0):
        if not length > 0:
            raise ShapeError("length", f"must be positive, got {length}")
        self.section = Wedge(2, deadrise, breadth, height)
        super().__init__(dim, deadrise=float(deadrise), breadth=float(breadth),
                         length=float(length), height=float(height))
        self.length = float(length)

    @property
    def origin(self):
        o = self.section.origin
        return np.array([o[0], 0.0, o[1]])

    @property
    def keel(self) -> np.ndarray:
        """The keel line's middle in body axes (about the CG)."""
        k = self.section.keel
        return np.array([k[0], 0.0, k[1]])

    def section_bounds(self):
        return self.section.section_bounds()

    def section_surface(self, uv):
        return self.section.section_surface(uv)

    def section_moments(self):
        return self.section.section_moments()

    def section_layer(self, depth, dp):
        return self.section.section_layer(depth, dp)

    def section_ring(self):
        return self.section.ring
