"""Body shapes behind one interface (sph_engine/shapes.py): signed distance and normals against
closed forms, inside tests, particle placement on the fluid lattice, mass properties against
the textbook solids, scene keys with clear errors, and a run with each analytic shape."""
import math

import numpy as np
import pytest

from services.assemble.run import build_run
from services.scene import SceneError, load_scene, parse_scene, scene_to_dict
from sph_engine.kinds import BODY, FLUID
from sph_engine.shapes import SHAPES, Box, Circle, Mesh, ShapeError, Sphere

RNG = np.random.default_rng(7)


def scene_2d(body):
    return {"tank": {"size": [2.0, 1.5]}, "fluid": [{"min": [0.0, 0.0], "max": [2.0, 0.8]}],
            "sph": {"dp": 0.05}, "time": {"end": 0.02}, "body": [body]}


def test_registry_names_every_shape_and_its_dimensions():
    assert {"box", "circle", "sphere", "stl"} <= set(SHAPES)
    assert SHAPES["circle"].dims == (2,) and SHAPES["sphere"].dims == (3,)
    assert SHAPES["box"].dims == (2, 3)


@pytest.mark.parametrize("dim", [2, 3])
def test_box_signed_distance_and_normals_match_the_closed_form(dim):
    size = [1.0, 0.6, 0.4][:dim]
    box = Box(dim, size)
    half = 0.5 * np.asarray(size)
    pts = RNG.uniform(-1.5, 1.5, (dim, 400))
    d, n = box.surface(pts)
    q = np.abs(pts) - half[:, None]
    exact = np.linalg.norm(np.maximum(q, 0), axis=0) + np.minimum(q.max(0), 0)
    np.testing.assert_allclose(d, exact, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(n, axis=0), 1.0)
    # a point on a face, pushed out along its normal by s, is s from the box
    on_face = np.zeros((dim, 1))
    on_face[0] = half[0]
    np.testing.assert_allclose(box.surface(on_face + 0.1 * np.eye(dim)[:, :1])[0], 0.1)
    np.testing.assert_array_equal(box.inside(pts), d < 0)
    np.testing.assert_array_equal(box.inside(pts, 0.1), d < -0.1)


@pytest.mark.parametrize("cls,dim", [(Circle, 2), (Sphere, 3)])
def test_ball_distance_normals_volume_and_inertia(cls, dim):
    r = 0.3
    s = cls(dim, r)
    pts = RNG.normal(size=(dim, 200))
    d, n = s.surface(pts)
    np.testing.assert_allclose(d, np.linalg.norm(pts, axis=0) - r)
    np.testing.assert_allclose(n, pts / np.linalg.norm(pts, axis=0))
    m = 2.0
    props = s.mass_properties(m)
    if dim == 2:  # disc: per metre of depth, rotation about y (out of the x-z plane)
        assert s.volume == pytest.approx(math.pi * r * r)
        assert props.inertia[1, 1] == pytest.approx(0.5 * m * r * r)
    else:
        assert s.volume == pytest.approx(4 / 3 * math.pi * r ** 3)
        np.testing.assert_allclose(props.inertia, 0.4 * m * r * r * np.eye(3))


def test_box_mass_properties_are_the_uniform_solid_and_inertia_overrides():
    p = Box(3, [1.0, 2.0, 3.0]).mass_properties(12.0)
    np.testing.assert_allclose(np.diag(p.inertia), [13.0, 10.0, 5.0])
    p2 = Box(2, [1.0, 3.0]).mass_properties(12.0)  # the (x, z) box of unit depth in y
    assert p2.inertia[1, 1] == pytest.approx(10.0)
    p3 = Box(3, [1.0, 1.0, 1.0]).mass_properties(1.0, (1.0, 2.0, 3.0))
    np.testing.assert_allclose(p3.inertia, np.diag([1.0, 2.0, 3.0]))
    with pytest.raises(ShapeError) as e:
        Box(3, [1.0, 1.0, 1.0]).mass_properties(1.0, (1.0, -2.0, 3.0))
    assert e.value.key == "inertia"


@pytest.mark.parametrize("dp", [0.05, 0.025])
def test_circle_particles_lie_in_the_layers_inside_its_surface(dp):
    s = Circle(2, 0.3)
    offsets, normals = s.particles(dp, layers=2, fill="exact", center=np.array([1.0, 1.0]))
    d = np.linalg.norm(offsets, axis=0) - 0.3
    assert np.all(d < 0) and np.all(d >= -2 * dp - 1e-12)
    np.testing.assert_allclose(normals, offsets / np.linalg.norm(offsets, axis=0))
    # on rings at the layer depths dp/2 and 3 dp/2 (not a lattice staircase)
    layer = -d / dp
    assert np.min(np.abs(layer[:, None] - np.array([0.5, 1.5])), axis=1).max() < 1e-9


def test_displaced_fluid_converges_to_the_circle_area():
    """Archimedes on the lattice: the fluid removed for a submerged circle is its area, with an
    error that falls with dp (lattice points inside a disc: error O(dp^(2/3)) or better)."""
    errors = []
    for dp in (0.05, 0.025, 0.0125):
        scene = parse_scene(scene_2d({"shape": "circle", "radius": 0.2, "center": [1.0, 0.4],
                                      "density": 500.0}) | {"sph": {"dp": dp}}, "t.toml")
        run = build_run(scene)
        full = parse_scene(scene_2d({"shape": "circle", "radius": 0.2, "center": [1.0, 0.4],
                                     "density": 500.0}) | {"sph": {"dp": dp}}, "t.toml")
        n_fluid = int((run.p.kind == FLUID).sum())
        n_full = round(2.0 * 0.8 / dp ** 2)
        errors.append(abs((n_full - n_fluid) * dp * dp / full.bodies[0].volume - 1.0))
    assert errors[-1] < 0.02
    assert errors[2] < errors[0]


@pytest.mark.parametrize("fill", ["exact", "paper"])
def test_box_particles_are_the_box_lattice_of_the_paper(fill):
    from sph_engine.bodies import box_surface
    a = Box(3, [1.0, 1.0, 1.0]).particles(0.1, 1, fill)
    b = box_surface([1.0, 1.0, 1.0], 0.1, 1, fill)
    np.testing.assert_array_equal(a[0], b[0])
    if fill == "paper":  # Woodgate et al. 2013 Table 2: 602 particles for a 1 m cube at dp = 0.1
        assert a[0].shape[1] == 602


def test_mesh_shape_agrees_with_the_analytic_sphere(tmp_path):
    """The same solid two ways: an STL icosphere against the analytic sphere."""
    import trimesh
    f = tmp_path / "ball.stl"
    trimesh.creation.icosphere(subdivisions=4, radius=0.25).export(f)
    mesh = Mesh(3, str(f))
    ball = Sphere(3, 0.25)
    assert mesh.volume == pytest.approx(ball.volume, rel=5e-3)
    np.testing.assert_allclose(mesh.mass_properties(3.0).inertia, ball.mass_properties(3.0).inertia,
                               rtol=1e-2, atol=1e-6)
    pts = RNG.uniform(-0.4, 0.4, (3, 300))
    np.testing.assert_allclose(mesh.surface(pts)[0], ball.surface(pts)[0], atol=2e-3)
    dp = 0.05
    n_mesh = mesh.particles(dp, 2)[0].shape[1]
    n_ball = ball.particles(dp, 2)[0].shape[1]
    assert abs(n_mesh - n_ball) <= 0.05 * n_ball
    with pytest.raises(ShapeError) as e:
        Mesh(3, str(tmp_path / "missing.stl"))
    assert e.value.key == "file"


@pytest.mark.parametrize("body,path,words", [
    ({"shape": "circle", "center": [1.0, 1.0], "density": 500.0}, "body[0].radius", "missing"),
    ({"shape": "circle", "radius": -0.1, "center": [1.0, 1.0], "density": 500.0}, "body[0].radius", "positive"),
    ({"shape": "circle", "radius": 0.1, "size": [0.2, 0.2], "center": [1.0, 1.0], "density": 500.0},
     "body[0].size", "only for shape = 'box'"),
    ({"shape": "sphere", "radius": 0.1, "center": [1.0, 1.0], "density": 500.0}, "body[0].shape", "3D shape"),
    ({"shape": "blob", "center": [1.0, 1.0], "density": 500.0}, "body[0].shape", "not one of"),
    ({"shape": "circle", "radius": 0.1, "center": [1.0, 1.0], "density": 500.0, "colour": 1},
     "body[0].colour", "unknown key"),
    ({"shape": "circle", "radius": 0.1, "center": [1.0, 1.0], "density": 500.0,
      "inertia": [1.0, -1.0, 1.0]}, "body[0].inertia", "positive definite"),
    ({"shape": "circle", "radius": 0.5, "center": [0.3, 1.0], "density": 500.0}, "body[0]",
     "does not fit"),
])
def test_bad_shape_keys_are_named(body, path, words):
    with pytest.raises(SceneError) as e:
        parse_scene(scene_2d(body), "t.toml")
    assert f"t.toml: {path}" in str(e.value) and words in str(e.value)


def test_a_circle_scene_round_trips_through_toml():
    from services.scene import to_toml
    import tomllib
    s = parse_scene(scene_2d({"shape": "circle", "radius": 0.2, "center": [1.0, 1.0],
                              "density": 500.0, "pitch": 5.0}), "t.toml")
    again = parse_scene(tomllib.loads(to_toml(scene_to_dict(s))), "t.toml")
    assert again.bodies == s.bodies and again.bodies[0].shape.r == 0.2


def test_a_sphere_drops_in_3d_and_the_guard_watches_it():
    """A sphere under water in the floating-cube tank runs a few steps; its link carries the
    guard's exact inside test and the fluid inside the sphere was removed."""
    scene = load_scene("floating-cube-3d", {"sph.dp": 1.0, "body": [
        {"shape": "sphere", "radius": 3.0, "center": [15.0, 15.0, 10.0], "density": 500.0}],
        "time.end": 0.05})
    run = build_run(scene)
    link = run.bodies[0]
    x = link.pose()[0]
    fluid = run.p.pos[:, run.p.kind == FLUID]
    assert not np.any(np.linalg.norm(fluid - np.asarray(x)[:, None], axis=0) < 3.0)
    assert link.deep_inside(np.zeros((3, 1)))[0]
    from sph_engine.solver import advance
    advance(run, scene.time.end)
    assert run.step > 0 and np.all(np.isfinite(run.p.pos[:, run.p.kind == BODY]))


@pytest.mark.parametrize("fill", ["exact", "paper"])
@pytest.mark.parametrize("body", [
    {"shape": "circle", "radius": 0.2, "center": [1.0, 0.4], "density": 500.0},
    {"shape": "box", "size": [0.4, 0.3], "center": [1.0, 0.4], "density": 500.0}])
def test_no_fluid_particle_sits_on_a_body_particle(fill, body):
    """The fluid a body displaces is exactly the lattice points it claims: with the paper's
    fill its particles lie up to dp/2 outside its surface, and fluid there must go too."""
    from scipy.spatial import cKDTree
    scene = parse_scene(scene_2d(body) | {"boundary": {"fill": fill}}, "t.toml")
    run = build_run(scene)
    fluid = run.p.pos[:, run.p.kind == FLUID].T
    solid = run.p.pos[:, run.p.kind == BODY].T
    d, _ = cKDTree(solid).query(fluid)
    assert d.min() > 0.25 * scene.sph.dp, d.min()


def test_a_pitched_body_must_fit_the_tank_as_it_starts():
    """A 1.8 m long plate fits the 2 m tank level, not pitched by 60 degrees (it would reach
    0.9 sin 60 = 0.78 m below its centre at 0.7 m: through the floor)."""
    body = {"shape": "box", "size": [1.8, 0.1], "center": [1.0, 0.7], "density": 500.0}
    parse_scene(scene_2d(body), "t.toml")
    with pytest.raises(SceneError, match="does not fit in the tank along axis"):
        parse_scene(scene_2d(body | {"pitch": 60.0}), "t.toml")


# --- polygons, wedges, cylinders, wedge prisms ---------------------------------------------
from sph_engine.shapes import Cylinder, Polygon, Wedge, WedgePrism, ring_offset  # noqa: E402


def _segment_distance(v, pts):
    """Brute-force distance from points (2, M) to the closed ring v (2, K)."""
    best = np.full(pts.shape[1], np.inf)
    for i in range(v.shape[1]):
        a, b = v[:, i], v[:, (i + 1) % v.shape[1]]
        e = b - a
        s = np.clip(((pts - a[:, None]) * e[:, None]).sum(0) / (e @ e), 0, 1)
        best = np.minimum(best, np.linalg.norm(pts - (a[:, None] + s * e[:, None]), axis=0))
    return best


def test_polygon_distance_sign_and_normals_against_brute_force():
    # an L-shaped (non-convex) polygon, given clockwise: the shape turns it counter-clockwise
    ring = [[0, 0], [0, 2], [1, 2], [1, 1], [2, 1], [2, 0], [0, 0]]
    poly = Polygon(2, ring)
    assert poly.volume == pytest.approx(3.0)
    np.testing.assert_allclose(poly.origin, [5 / 6, 5 / 6])  # the L's centroid
    pts = RNG.uniform(-0.5, 2.5, (2, 500)) - poly.origin[:, None]
    d, n = poly.surface(pts)
    np.testing.assert_allclose(np.abs(d), _segment_distance(poly.ring, pts), atol=1e-12)
    world = pts + poly.origin[:, None]
    inside = ((world[0] > 0) & (world[0] < 2) & (world[1] > 0) & (world[1] < 1)) | \
             ((world[0] > 0) & (world[0] < 1) & (world[1] > 0) & (world[1] < 2))
    np.testing.assert_array_equal(d < 0, inside)
    np.testing.assert_allclose(np.linalg.norm(n, axis=0), 1.0)
    # moving an outside point a little along its normal moves it that much further out; the
    # distance is 1-Lipschitz everywhere
    step = 1e-4
    d2, _ = poly.surface(pts + step * n)
    out = d > 2 * step
    np.testing.assert_allclose(d2[out] - d[out], step, atol=1e-9)
    assert np.all(np.abs(d2 - d) <= step + 1e-12)


def test_polygon_mass_properties_match_a_monte_carlo_integral():
    ring = [[0, 0], [3, 0], [2, 1.5], [0.5, 2], [0, 0]]
    poly = Polygon(2, ring)
    pts = RNG.uniform(-3, 3, (2, 400_000))
    inside = poly.inside(pts)
    area = inside.mean() * 36
    assert poly.volume == pytest.approx(area, rel=0.01)
    x, z = pts[:, inside]
    assert abs(x.mean()) < 0.01 and abs(z.mean()) < 0.01  # body axes: the CG at the origin
    m = 2.0
    inertia = poly.mass_properties(m).inertia
    np.testing.assert_allclose(inertia[0, 0], m * ((z * z).mean() + 1 / 12), rtol=0.02)
    np.testing.assert_allclose(inertia[2, 2], m * ((x * x).mean() + 1 / 12), rtol=0.02)
    np.testing.assert_allclose(inertia[1, 1], m * (x * x + z * z).mean(), rtol=0.02)
    np.testing.assert_allclose(inertia[0, 2], -m * (x * z).mean(), atol=0.02 * inertia[1, 1])


def test_wedge_is_the_deadrise_triangle_with_its_keel_down():
    w = Wedge(2, 30.0, 0.4)
    zc = 0.2 * math.tan(math.radians(30))
    assert w.volume == pytest.approx(0.2 * zc)
    np.testing.assert_allclose(w.origin, [0, 2 * zc / 3])  # triangle centroid above the keel
    np.testing.assert_allclose(w.keel, [0, -2 * zc / 3])
    d, n = w.surface(np.array([[0.1], [0.0]]) + w.keel[:, None] + np.array([[0], [0.1 * math.tan(math.radians(30))]]))
    assert abs(d[0]) < 1e-12  # the face point at x = 0.1
    np.testing.assert_allclose(n[:, 0], [math.sin(math.radians(30)), -math.cos(math.radians(30))])
    with_deck = Wedge(2, 30.0, 0.4, height=0.2)
    assert with_deck.volume == pytest.approx(0.2 * zc + 0.4 * (0.2 - zc))


def test_cylinder_distance_and_inertia_closed_forms():
    r, length = 0.2, 1.0
    for axis in "xyz":
        c = Cylinder(3, r, length, axis)
        a = "xyz".index(axis)
        pts = RNG.uniform(-0.8, 0.8, (3, 400))
        radial = np.linalg.norm(np.delete(pts, a, axis=0), axis=0) - r
        axial = np.abs(pts[a]) - 0.5 * length
        exact = np.where((radial > 0) & (axial > 0), np.hypot(radial, axial), np.maximum(radial, axial))
        np.testing.assert_allclose(c.surface(pts)[0], exact, atol=1e-12)
        inertia = np.diag(c.mass_properties(3.0).inertia)
        expected = np.full(3, 3.0 * (3 * r * r + length ** 2) / 12)
        expected[a] = 0.5 * 3.0 * r * r
        np.testing.assert_allclose(inertia, expected)
    assert Cylinder(3, r, length).volume == pytest.approx(math.pi * r * r * length)


def test_wedge_prism_is_the_wedge_extruded_along_y():
    wp, w = WedgePrism(3, 25.0, 0.5, 0.8), Wedge(2, 25.0, 0.5)
    assert wp.volume == pytest.approx(w.volume * 0.8)
    pts = RNG.uniform(-0.3, 0.3, (3, 300))
    pts[1] *= 0.5  # within the length: the section's distance governs
    d3, _ = wp.surface(pts)
    d2, _ = w.surface(pts[[0, 2]])
    inner = np.abs(pts[1]) - 0.4 < np.minimum(d2, 0)
    np.testing.assert_allclose(d3[inner], d2[inner], atol=1e-12)


@pytest.mark.parametrize("shape", [Wedge(2, 30.0, 0.4, 0.16), Circle(2, 0.15),
                                   Polygon(2, [[0, 0], [0.4, 0], [0.4, 0.1], [0, 0.3], [0, 0]])])
def test_2d_body_particles_follow_the_surface_at_the_layer_depths(shape):
    dp = 0.01
    for fill, depths in (("exact", [0.5, 1.5]), ("paper", [0.0, 1.0])):
        pts, n = shape.particles(dp, 2, fill)
        d, _ = shape.surface(pts)
        # every particle sits on one of the layers (no lattice staircase)
        assert np.min(np.abs(-d[:, None] / dp - np.array(depths)[None, :]), axis=1).max() < 1e-6
        # neighbours along a layer are about dp apart
        outer = np.abs(-d / dp - depths[0]) < 1e-6
        q = pts[:, outer]
        gaps = np.sort(np.linalg.norm(q[:, :, None] - q[:, None, :], axis=0), axis=1)[:, 1]
        assert gaps.max() < 1.3 * dp and gaps.min() > 0.5 * dp
        np.testing.assert_allclose(np.linalg.norm(n, axis=0), 1.0)


def test_extruded_body_particles_close_the_caps():
    c = Cylinder(3, 0.1, 0.2, "y")
    dp = 0.02
    pts, _ = c.particles(dp, 2)
    d, _ = c.surface(pts)
    assert d.max() < 0 and d.min() > -2 * dp - 1e-9  # inside, within the two layers
    # the cap layer is solid: points near the axis at the ends
    cap = np.abs(np.abs(pts[1]) - (0.1 - 0.5 * dp)) < 1e-9
    assert np.linalg.norm(pts[[0, 2]][:, cap], axis=0).min() < 1.5 * dp


def test_ring_offset_collapses_past_half_the_thickness():
    poly = Polygon(2, [[0, 0], [1, 0], [1, 0.1], [0, 0.1], [0, 0]])
    assert ring_offset(poly.ring, 0.04) is not None
    assert ring_offset(poly.ring, 0.06) is None


@pytest.mark.parametrize("body,key,text", [
    ({"shape": "polygon", "vertices": [[0, 0], [1, 0], [1, 1]]}, "vertices", "open"),
    ({"shape": "polygon", "vertices": [[0, 0], [1, 1], [1, 0], [0, 1], [0, 0]]}, "vertices",
     "intersects itself"),
    ({"shape": "polygon", "vertices": [[0, 0], [1, 0], [2, 0], [0, 0]]}, "vertices", "no area"),
    ({"shape": "polygon", "vertices": [[0, 0], [1, 0], [1, "a"], [0, 0]]}, "vertices[2][1]", "number"),
    ({"shape": "wedge", "deadrise": 0.0, "breadth": 0.4}, "deadrise", "between 0 and 90"),
    ({"shape": "wedge", "deadrise": 90.0, "breadth": 0.4}, "deadrise", "between 0 and 90"),
    ({"shape": "wedge", "deadrise": -5, "breadth": 0.4}, "deadrise", "between 0 and 90"),
    ({"shape": "wedge", "deadrise": 30.0}, "breadth", "missing"),
    ({"shape": "wedge", "deadrise": 30.0, "breadth": 0.4, "height": 0.01}, "height", "chine"),
])
def test_bad_2d_section_keys_are_named(body, key, text):
    with pytest.raises(SceneError, match=rf"body\[0\]\.{re_escape(key)}.*{text}"):
        parse_scene(scene_2d({**body, "center": [1.0, 1.0], "density": 500.0}))


def re_escape(s):
    import re
    return re.escape(s)


@pytest.mark.parametrize("body,key,text", [
    ({"shape": "cylinder", "radius": 0.1, "length": 0.3, "axis": "w"}, "axis", "not one of"),
    ({"shape": "cylinder", "radius": -0.1, "length": 0.3}, "radius", "positive"),
    ({"shape": "wedge_prism", "deadrise": 120.0, "breadth": 0.4, "length": 0.3}, "deadrise", "between"),
    ({"shape": "wedge", "deadrise": 30.0, "breadth": 0.4}, "shape", "2D shape"),
])
def test_bad_3d_shape_keys_are_named(body, key, text):
    scene = {"tank": {"size": [2.0, 1.0, 1.5]}, "fluid": [{"min": [0, 0, 0], "max": [2.0, 1.0, 0.8]}],
             "sph": {"dp": 0.1}, "time": {"end": 0.01},
             "body": [{**body, "center": [1.0, 0.5, 1.2], "density": 500.0}]}
    with pytest.raises(SceneError, match=rf"body\[0\]\.{key}.*{text}"):
        parse_scene(scene)


@pytest.mark.parametrize("body", [
    {"shape": "wedge", "deadrise": 20.0, "breadth": 0.5, "height": 0.2, "center": [1.0, 1.0]},
    {"shape": "polygon", "vertices": [[0, 0], [0.4, 0], [0.4, 0.2], [0, 0.3], [0, 0]],
     "center": [1.0, 1.0]},
])
def test_a_2d_section_body_runs_and_round_trips_through_toml(body):
    import tomllib
    from services.scene import to_toml
    scene = parse_scene(scene_2d({**body, "density": 500.0}))
    again = parse_scene(tomllib.loads(to_toml(scene_to_dict(scene))))
    assert again.bodies == scene.bodies
    run = build_run(scene)
    assert (run.p.kind == BODY).sum() > 0
    from sph_engine.solver import advance
    advance(run, 0.01)
    assert np.isfinite(run.p.pos).all()


def test_a_clockwise_ring_gives_the_same_symmetric_particles():
    ccw = Polygon(2, [[0, 0], [0.2, 0.1], [0.2, 0.2], [-0.2, 0.2], [-0.2, 0.1], [0, 0]])
    cw = Polygon(2, [[0, 0], [-0.2, 0.1], [-0.2, 0.2], [0.2, 0.2], [0.2, 0.1], [0, 0]])
    for poly in (ccw, cw):
        pts, _ = poly.particles(0.01, 2)
        np.testing.assert_allclose(np.sort(pts[0]), np.sort(-pts[0]), atol=1e-12)
        assert abs(pts[0].sum()) < 1e-9


def test_a_thin_wedge_keeps_its_wall_thickness_where_rings_collapse():
    """A 5-degree wedge with a deck 10 dp above the keel: the fourth ring collapses (the
    chines' corners are too sharp for it), lattice points fill that depth, so fluid still
    meets `layers` dp of wall where the body is that thick."""
    from sph_engine.shapes import layer_depths
    dp, layers = 0.01, 4
    w = Wedge(2, 5.0, 0.8, height=0.1)
    assert [w.section_layer(d, dp) is not None for d in layer_depths(dp, layers, "exact")] == \
        [True, True, True, False]
    pts, _ = w.particles(dp, layers)
    d, _ = w.surface(pts)
    assert d.max() < 0 and d.min() >= -layers * dp - 1e-9
    assert (-d > 3 * dp).sum() > 20  # the fourth layer's depth is filled


@pytest.mark.parametrize("deg", [0.0, 7.5, -12.5, 30.0, 90.0, 179.0])
def test_pitch_rotation_is_scipys_rotation_about_y(deg):
    """The start pitch's matrix (numpy, from the quaternion): in 3D a rotation of +deg about
    +y, in 2D the (x, z) block of that by -deg (rigid_body.rotation.pitch_quaternion's
    convention), against scipy's Rotation as the independent reference."""
    from scipy.spatial.transform import Rotation

    from sph_engine.shapes import pitch_rotation
    r3 = Rotation.from_euler("y", deg, degrees=True).as_matrix()
    assert np.allclose(pitch_rotation(deg, 3), r3, rtol=0, atol=1e-15)
    r2 = Rotation.from_euler("y", -deg, degrees=True).as_matrix()[np.ix_([0, 2], [0, 2])]
    assert np.allclose(pitch_rotation(deg, 2), r2, rtol=0, atol=1e-15)
    assert pitch_rotation(deg, 2).shape == (2, 2)


def test_reading_a_scene_with_a_body_does_not_import_scipy_spatial():
    """The launcher reads every scene before a service starts; scipy.spatial costs 0.5 s to
    import (a fresh interpreter, so nothing else has loaded it)."""
    import subprocess
    import sys
    from pathlib import Path
    code = ("import sys; from services.scene import load_scene; "
            "load_scene('cube-drop-2d', {'sph.dp': 0.05}); "
            "print(sorted(m for m in sys.modules if m.startswith('scipy.spatial')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         cwd=str(Path(__file__).resolve().parent.parent))
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", out.stdout
