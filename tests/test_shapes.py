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
    # on the fluid lattice: world positions are cell centres (k + 1/2) dp
    world = offsets + np.array([[1.0], [1.0]])
    frac = np.abs((world / dp - 0.5) - np.round(world / dp - 0.5))
    assert frac.max() < 1e-9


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
