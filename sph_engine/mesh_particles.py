"""Body particles from a closed triangle mesh (STL), paper section 3.1.5.

Lattice points at spacing dp (the fluid lattice: cell centres of a grid anchored at `origin`)
are classified by their signed distance to the mesh surface (trimesh closest point; the sign
from the face normal there). `exact` fill keeps the points inside the mesh within `layers` dp
of its surface (so fluid lattice points outside and body points inside never coincide, and the
fluid displaced is the lattice points inside the mesh); `paper` keeps those within dp/2 of the
surface on either side. Each particle carries the outward normal of its nearest surface point.
"""
from dataclasses import dataclass
from pathlib import Path

import numpy as np

UNITS = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "in": 0.0254, "ft": 0.3048}


class MeshError(ValueError):
    """A mesh that cannot become a body; names the file and the reason."""


@dataclass
class MeshReport:
    particles: int
    mesh_volume: float          # [m^3]
    effective_volume: float     # [m^3] lattice cells inside the mesh x dp^3 (displaced fluid)
    volume_error: float         # relative
    normal_error_deg: float     # mean angle between particle normals and the smooth surface normal
    repaired: str = ""


def open_holes(mesh):
    """(count, planar) of the mesh's holes: loops of edges used by one face only; planar when
    every loop's points lie on a plane (to 1e-6 of its size or of the mesh's extent from the
    origin), so filling it is exact."""
    import trimesh
    edges = mesh.edges_sorted[trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)]
    if len(edges) == 0:
        return 0, True
    loops = trimesh.graph.connected_components(edges, min_len=1)
    planar = True
    # STL stores float32: rounding grows with the distance from the origin, not the hole's size
    reach = float(np.abs(mesh.vertices).max())
    for loop in loops:
        pts = mesh.vertices[loop]
        sv = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
        planar &= bool(len(sv) < 3 or sv[-1] <= 1e-6 * max(sv[0], reach, 1e-300))
    return len(loops), planar


def load_mesh(path, units: str = "m", name: str = "", repair: bool = False):
    """A closed, consistently oriented trimesh in metres; repairs what trimesh can, and says so.
    Fixing the winding or turning an inside-out mesh changes no geometry and is always done;
    holes are filled when their edges are planar (the fill is then exact) and otherwise only
    with repair = True (trimesh's fill then decides part of the body's shape and volume)."""
    import trimesh
    name = name or str(path)
    if units not in UNITS:
        raise MeshError(f"{name}: unknown units {units!r} (use {', '.join(UNITS)})")
    p = Path(path)
    if not p.is_file():
        raise MeshError(f"{name}: no such mesh file")
    try:  # unprocessed first: trimesh's processing would quietly drop non-finite vertices
        raw = trimesh.load(p, force="mesh", process=False)
    except Exception as e:
        raise MeshError(f"{name}: not a readable mesh: {e}") from None
    if len(getattr(raw, "faces", ())) == 0:
        raise MeshError(f"{name}: the mesh has no triangles")
    bad = ~np.all(np.isfinite(raw.vertices), axis=1)
    if bad.any():
        raise MeshError(f"{name}: {int(bad.sum())} vertex(es) with a coordinate that is not a "
                        f"finite number (NaN or infinity), first {int(np.flatnonzero(bad)[0])}")
    mesh = trimesh.Trimesh(vertices=raw.vertices, faces=raw.faces, process=True)
    if len(mesh.faces) == 0:
        raise MeshError(f"{name}: every triangle is degenerate (no area)")
    repaired = []
    if not mesh.is_winding_consistent:
        trimesh.repair.fix_winding(mesh)
        repaired.append("fixed inconsistent face winding")
    if not mesh.is_watertight:
        holes, planar = open_holes(mesh)
        if not planar and not repair:
            raise MeshError(f"{name}: the mesh is not closed: {holes} hole(s), not all flat, so "
                            f"filling them would change the body by an amount nobody chose; close "
                            f"the mesh, or set repair = true on the body to accept trimesh's fill")
        area = float(mesh.area)
        trimesh.repair.fill_holes(mesh)
        if not mesh.is_watertight:
            raise MeshError(f"{name}: the mesh is not closed (watertight) and could not be repaired; "
                            f"{len(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1))} "
                            f"open edges")
        added = float(mesh.area) - area
        repaired.append(f"filled {holes} {'flat ' if planar else ''}hole(s) "
                        f"({added:.4g} m^2 of surface added in file units, "
                        f"{100 * added / max(float(mesh.area), 1e-300):.2g} % of it)")
    extent = float(np.ptp(mesh.vertices, axis=0).max())
    if not abs(mesh.volume) > 1e-9 * extent ** 3:
        raise MeshError(f"{name}: the mesh encloses no volume ({mesh.volume:.3g} in file units, "
                        f"extent {extent:.3g}): flat or degenerate")
    if mesh.volume < 0:
        mesh.invert()
        repaired.append("flipped inward-facing normals")
    mesh.apply_scale(UNITS[units])
    return mesh, "; ".join(repaired)


def signed_distance(mesh, pts):
    """(distance, closest point, face): distance > 0 outside (along the face normal)."""
    import trimesh
    closest, dist, tri = trimesh.proximity.closest_point(mesh, pts)
    side = np.einsum("ij,ij->i", pts - closest, mesh.face_normals[tri])
    return np.where(side >= 0.0, dist, -dist), closest, tri


def lattice_in_box(lo, hi, dp, origin):
    """Cell-centre lattice points (origin + (k + 1/2) dp) inside [lo, hi]: (M, 3)."""
    k0 = np.floor((np.asarray(lo) - origin) / dp - 0.5).astype(int)
    k1 = np.ceil((np.asarray(hi) - origin) / dp - 0.5).astype(int)
    axes = [origin[d] + (np.arange(k0[d], k1[d] + 1) + 0.5) * dp for d in range(3)]
    return np.stack([m.ravel() for m in np.meshgrid(*axes, indexing="ij")], axis=1)


def mesh_particles(mesh, dp, layers=1, fill="exact", origin=(0.0, 0.0, 0.0)):
    """Body particles of a mesh (world coordinates): (points (3, M), normals (3, M), report).
    Also returns the lattice points inside the mesh (the fluid it displaces)."""
    origin = np.asarray(origin, float)
    lo, hi = mesh.bounds[0] - 2 * dp, mesh.bounds[1] + 2 * dp
    pts = lattice_in_box(lo, hi, dp, origin)
    # only points near the surface need an exact distance: a KD-tree on surface samples first
    from scipy.spatial import cKDTree
    import trimesh
    samples, _ = trimesh.sample.sample_surface_even(mesh, max(2000, int(mesh.area / (0.25 * dp) ** 2)))
    near = cKDTree(samples).query(pts, distance_upper_bound=(layers + 1) * dp)[0] < np.inf
    d, closest, tri = signed_distance(mesh, pts[near])
    band = (d < 0) & (d >= -layers * dp) if fill == "exact" else np.abs(d) <= 0.5 * dp
    body = pts[near][band]
    normals = mesh.face_normals[tri[band]]
    # points far from the surface lie on the side of their nearest near-band point (the straight
    # path between them cannot cross the surface without passing through the band)
    inside_near = np.count_nonzero(d < 0)
    far = pts[~near]
    inside_far = 0
    if len(far):
        nearest = cKDTree(pts[near]).query(far)[1]
        inside_far = int(np.count_nonzero(d[nearest] < 0))
    effective = (inside_near + inside_far) * dp ** 3
    # normal quality: against the vertex-interpolated (smooth) normal at the closest point
    bary = trimesh.triangles.points_to_barycentric(mesh.triangles[tri[band]], closest[band])
    smooth = np.einsum("ij,ijk->ik", bary, mesh.vertex_normals[mesh.faces[tri[band]]])
    smooth /= np.linalg.norm(smooth, axis=1)[:, None]
    ang = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", normals, smooth), -1, 1)))
    report = MeshReport(particles=len(body), mesh_volume=float(mesh.volume),
                        effective_volume=float(effective),
                        volume_error=float(effective / mesh.volume - 1.0),
                        normal_error_deg=float(ang.mean()) if len(ang) else 0.0)
    return np.ascontiguousarray(body.T), np.ascontiguousarray(normals.T), report


def inside_mesh(mesh, pts, depth: float = 0.0):
    """Boolean mask of points (M, 3) inside the mesh by more than `depth` [m]."""
    pts = np.asarray(pts, float).reshape(-1, 3)
    if len(pts) == 0:
        return np.zeros(0, bool)
    return signed_distance(mesh, pts)[0] < -depth
