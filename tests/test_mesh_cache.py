"""The checked-mesh cache (sph_engine/mesh_cache.py): what a mesh body's processes read instead
of importing trimesh, and the numpy geometry that goes with it."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

import rigid_body
from rigid_body import quaternion as quat
from sph_engine import mesh_cache
from sph_engine.mesh_particles import MeshError
from sph_engine.shapes import Mesh, ShapeError

ROOT = Path(__file__).resolve().parent.parent
FUSELAGE = ROOT / "services" / "scene" / "meshes" / "generic_fuselage.stl"


@pytest.fixture
def cache(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    monkeypatch.setenv("DITCH_CACHE_DIR", str(d))
    return d / "meshes"


def _box_stl(path, extents=(0.4, 0.2, 0.1), invert=False):
    m = trimesh.creation.box(extents=extents)
    m.apply_translation([0.3, -0.1, 0.05])
    if invert:
        m.invert()
    m.export(path)
    return path


def _same(a, b):
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    assert a.volume == b.volume and a.repaired == b.repaired
    assert np.array_equal(a.center_mass, b.center_mass)
    assert np.array_equal(a.moment_inertia, b.moment_inertia)


def test_a_second_read_comes_from_the_cache_and_equals_the_check(cache, tmp_path):
    f = _box_stl(tmp_path / "box.stl", invert=True)  # a repair: said again from the cache
    first, mesh = mesh_cache.checked_mesh(f, "mm")
    assert mesh is not None and "flipped" in first.repaired
    assert len(list(cache.glob("*.npz"))) == 1
    again, none = mesh_cache.checked_mesh(f, "mm")
    assert none is None  # read back, not checked: no trimesh object made
    _same(first, again)
    assert first.volume == pytest.approx(0.4 * 0.2 * 0.1 * 1e-9)
    # the same bytes under other units or repair flag, or other bytes: entries of their own
    mesh_cache.checked_mesh(f, "m")
    mesh_cache.checked_mesh(f, "mm", repair=True)
    g = _box_stl(tmp_path / "box2.stl", extents=(0.4, 0.2, 0.2))
    other, made = mesh_cache.checked_mesh(g, "mm")
    assert made is not None and other.volume == pytest.approx(2 * first.volume)
    assert len(list(cache.glob("*.npz"))) == 4
    # the same bytes under another name: the entry is the content's (the suffix's case aside)
    h = tmp_path / "copy.STL"
    h.write_bytes(f.read_bytes())
    assert mesh_cache.checked_mesh(h, "mm")[1] is None
    # another checking code (mesh_particles.py edited): not the same entry
    mesh_cache._CHECK[:] = ["another load_mesh"]
    try:
        assert mesh_cache.checked_mesh(f, "mm")[1] is not None
    finally:
        mesh_cache._CHECK.clear()


def test_a_mesh_in_several_files_is_checked_every_time(cache, tmp_path):
    """A .gltf may keep its buffers in files of their own, which the key would not cover."""
    parts = trimesh.creation.box(extents=(0.4, 0.2, 0.1)).export(file_type="gltf")
    for name, data in parts.items():
        (tmp_path / name).write_bytes(data)
    gltf = next(tmp_path / n for n in parts if n.endswith(".gltf"))
    assert len(parts) > 1  # the buffer is a file apart
    for _ in range(2):
        m, made = mesh_cache.checked_mesh(gltf)
        assert made is not None and m.volume == pytest.approx(0.008)
    assert not cache.exists() or not list(cache.glob("*.npz"))


def test_a_damaged_entry_is_checked_afresh_and_rewritten(cache, tmp_path):
    f = _box_stl(tmp_path / "box.stl")
    good, _ = mesh_cache.checked_mesh(f)
    entry, = cache.glob("*.npz")
    for damage in (entry.read_bytes()[:100], b"not an npz at all"):
        entry.write_bytes(damage)
        m, made = mesh_cache.checked_mesh(f)
        assert made is not None  # checked again
        _same(good, m)
        assert mesh_cache.checked_mesh(f)[1] is None  # and rewritten whole
    # an npz whose faces point past its vertices is not taken either
    with np.load(entry) as z:
        parts = dict(z)
    parts["faces"] = parts["faces"] + len(parts["vertices"])
    np.savez(entry, **parts)
    assert mesh_cache.checked_mesh(f)[1] is not None


def test_a_cache_that_cannot_be_written_costs_a_check_only(tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("DITCH_CACHE_DIR", str(blocker))  # its "meshes" folder cannot be made
    f = _box_stl(tmp_path / "box.stl")
    for _ in range(2):
        m, made = mesh_cache.checked_mesh(f)
        assert made is not None and m.volume == pytest.approx(0.008)


def test_a_bad_mesh_is_not_kept_and_says_so_every_time(cache, tmp_path):
    box = trimesh.creation.box(extents=(1, 1, 1))
    corner = trimesh.Trimesh(box.vertices, box.faces[~np.any(box.faces == 0, axis=1)], process=False)
    c = tmp_path / "corner.stl"
    corner.export(c)
    for _ in range(2):
        with pytest.raises(MeshError, match="corner.stl.*not all flat"):
            mesh_cache.checked_mesh(c)
    assert not cache.exists() or not list(cache.glob("*.npz"))
    with pytest.raises(MeshError, match="no such mesh file"):
        mesh_cache.checked_mesh(tmp_path / "nope.stl")
    with pytest.raises(MeshError, match="unknown units"):
        mesh_cache.checked_mesh(c, "furlong")
    with pytest.raises(ShapeError, match="no such mesh file"):
        Mesh(3, tmp_path / "nope.stl")


@pytest.mark.parametrize("cg", [(), (0.5, 0.0, -0.02)])
def test_a_mesh_shape_from_the_cache_is_the_one_trimesh_checked(cache, cg):
    """Bounds, volume, inertia and the body-axis mesh of a Mesh read back from the cache equal
    those of the trimesh it was checked as (rigid_body.from_mesh: the inertia before)."""
    fresh = Mesh(3, FUSELAGE, cg=cg)
    cached = Mesh(3, FUSELAGE, cg=cg)
    assert fresh._mesh is not None and cached._mesh is None
    ref = fresh.mesh  # the checked trimesh, moved to body axes
    lo, hi = cached.bounds
    assert np.array_equal(lo, ref.bounds[0]) and np.array_equal(hi, ref.bounds[1])
    assert cached.volume == pytest.approx(ref.volume, rel=1e-12)
    want = rigid_body.from_mesh(ref, mass=6.0, cg=np.zeros(3)).inertia
    assert np.allclose(cached.uniform_inertia(6.0), want, rtol=0, atol=1e-12 * np.abs(want).max())
    assert np.array_equal(cached.vertices, ref.vertices) and np.array_equal(cached.faces, ref.faces)
    built = cached.mesh  # made when asked for (the SPH's particles): the same geometry
    assert np.array_equal(built.vertices, ref.vertices) and np.array_equal(built.faces, ref.faces)
    pts, nrm = cached.particles(0.05, 1)
    p0, n0 = fresh.particles(0.05, 1)
    assert np.array_equal(pts, p0) and np.array_equal(nrm, n0)


def test_distance_to_the_triangles_is_exact(cache):
    """Against trimesh's closest point on every triangle (brute force): random points around
    the fuselage, points just off its skin and its vertices. (trimesh.proximity.closest_point,
    what Mesh.surface uses, is off by up to ~1e-5 m just off the skin: it searches candidates.)"""
    shape = Mesh(3, FUSELAGE)
    v, f = shape.vertices, shape.faces
    rng = np.random.default_rng(3)
    lo, hi = shape.bounds
    around = (lo - 0.2)[:, None] + (hi - lo + 0.4)[:, None] * rng.random((3, 60))
    w, tri = rng.dirichlet([1, 1, 1], 60), rng.integers(0, len(f), 60)
    skin = (w[:, :, None] * v[f[tri]]).sum(1).T + 1e-3 * rng.standard_normal((3, 60))
    pts = np.hstack([around, skin, v[:20].T])
    got = shape.distance(pts)
    tris = v[f]
    want = [np.linalg.norm(trimesh.triangles.closest_point(tris, np.repeat(p[None], len(f), 0))
                           - p, axis=1).min() for p in pts.T]
    assert np.allclose(got, want, rtol=0, atol=1e-14)
    assert np.all(got[-20:] == 0.0)


def test_distance_skips_a_degenerate_triangle():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 2, 0.0]])
    f = np.array([[0, 1, 2], [1, 1, 3]])  # the second has no area
    d = mesh_cache.distance(np.array([[0.2], [0.2], [0.5]]), v, f)
    assert d == pytest.approx([0.5])
    d = mesh_cache.distance(np.array([[3.0], [3.0], [0.0]]), v, f)  # nearest the degenerate one
    assert np.isfinite(d[0]) and d[0] == pytest.approx(np.hypot(2.5, 2.5))


def test_from_matrix_is_scipys_rotation():
    """quaternion.from_matrix (numpy) against scipy's Rotation, the reference it replaced:
    random rotations and the half turns about each axis (where the trace is smallest)."""
    from scipy.spatial.transform import Rotation
    mats = list(Rotation.random(500, random_state=7).as_matrix())
    mats += [np.eye(3), np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])]
    for m in mats:
        q = quat.from_matrix(m)
        ref = Rotation.from_matrix(m).as_quat(scalar_first=True)
        ref = ref if ref[0] >= 0 else -ref
        assert q[0] >= 0 and np.allclose(q, ref, rtol=0, atol=1e-15), (m, q, ref)
        assert np.allclose(quat.matrix(q), m, rtol=0, atol=1e-14)


def test_the_services_of_a_mesh_body_scene_do_not_import_trimesh_or_scipy(tmp_path):
    """Every process of a run reads the scene: importing trimesh (scipy.spatial, networkx) costs
    0.7 s each and scipy.optimize 0.4 s. Once the mesh is in the cache, what the body, rotor
    and recorder services do with the helicopter scene leaves them unimported (the SPH still
    imports trimesh for its particles)."""
    code = ("import sys; from services.scene import load_scene; "
            "from services.assemble.bodies import rigid_body_of, accelerometer_points; "
            "from services.assemble.rotor import rotor_of; "
            "from services.cosim.body import scene_message; "
            "s = load_scene('heli-drop-calm'); b = s.bodies[0]; "
            "body, _ = rigid_body_of(b, s.dim); rotor_of(s, body); accelerometer_points(b); "
            "scene_message(b.shape, s.dim); "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('trimesh', 'networkx') "
            "or m.startswith(('scipy.spatial', 'scipy.optimize'))))")
    env = {"DITCH_CACHE_DIR": str(tmp_path), "PATH": "/usr/bin:/bin"}
    outs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           timeout=120, cwd=str(ROOT), env=env) for _ in range(2)]
    for out in outs:
        assert out.returncode == 0, out.stderr
    assert outs[0].stdout.strip() != "[]"  # the first checked the mesh, with trimesh
    assert outs[1].stdout.strip() == "[]", outs[1].stdout


def test_the_launcher_and_recorder_read_a_scene_without_numba(tmp_path):
    """The launcher (the `ditch` command) and the recorder only read the scene: with the mesh
    cache warm that imports neither numba (0.2-0.3 s) nor trimesh nor scipy.spatial."""
    code = ("import sys; import services.cli; from services.scene import load_scene; "
            "load_scene('heli-drop-calm'); load_scene('cube-drop-2d'); "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('numba', 'trimesh') "
            "or m.startswith('scipy.spatial')))")
    env = {"DITCH_CACHE_DIR": str(tmp_path), "PATH": "/usr/bin:/bin"}
    for i in range(2):
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             timeout=120, cwd=str(ROOT), env=env)
        assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", out.stdout
