"""Bodies in the SPH engine: particles and normals, rigid placement, the fluid wrench, both
fluid-body boundaries, and the in-process coupling."""
import math

import numpy as np
import pytest

from services.scene import SceneError, load_scene, parse_scene
from services.assemble.run import build_run
from services.validation.bodies import buoyancy_tables
from sph_engine import terms
from sph_engine.kinds import BODY
from sph_engine.bodies import BodyParticles, body_wrench, box_surface, place_body, rotation_2d
from sph_engine.interaction import FLUID
from sph_engine.particles import Particles, fluid_block
from sph_engine.solver import SPHOptions, advance, forces, prepare, sort_by_cell


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("fill,layers", [("paper", 1), ("paper", 2), ("exact", 1), ("exact", 2)])
def test_box_surface_counts_and_outward_normals(dim, fill, layers):
    n = 10
    pts, nrm = box_surface([1.0] * dim, 0.1, layers, fill)
    if fill == "paper":
        expect = (n + 1) ** dim - (n + 1 - 2 * layers) ** dim
    else:
        expect = n ** dim - (n - 2 * layers) ** dim
    assert pts.shape[1] == expect
    assert np.allclose(np.linalg.norm(nrm, axis=0), 1.0)
    assert np.all((nrm * pts).sum(0) > 0)  # outward
    if fill == "paper" and layers == 1 and dim == 3:
        assert pts.shape[1] == 6 * (n - 1) ** 2 + 12 * (n - 1) + 8  # paper section 3.1.3


def test_woodgate_2013_table_2_3_buoyancy_reproduced():
    res = buoyancy_tables(dps=[0.1, 0.05])
    assert res["passed"], [r for r in res["runs"] if not r["passed"]]


@pytest.mark.parametrize("dim", [2, 3])
def test_place_body_is_the_rigid_transform(dim):
    rng = np.random.default_rng(0)
    offsets = rng.standard_normal((dim, 7))
    normals = offsets / np.linalg.norm(offsets, axis=0)
    if dim == 2:
        rot, omega = rotation_2d(0.3), np.array([0.7])
    else:
        a = rng.standard_normal((3, 3))
        rot, omega = np.linalg.qr(a)[0] * np.sign(np.linalg.det(np.linalg.qr(a)[0])), rng.standard_normal(3)
    x, v = rng.standard_normal(dim), rng.standard_normal(dim)
    pos, vel, nw = np.zeros((dim, 9)), np.zeros((dim, 9)), np.zeros((dim, 9))
    pid = np.array([100, 5, 6, 7, 8, 9, 10, 11, 3], np.int32)  # body pids 5..11, others not
    place_body(pos, vel, pid, 5, offsets, x, rot, v, omega, nw, normals)
    r = rot @ offsets
    assert np.allclose(pos[:, 1:8], x[:, None] + r, rtol=0, atol=1e-14)
    w3 = np.array([0, 0, omega[0]]) if dim == 2 else omega
    r3 = np.vstack([r, np.zeros(7)]) if dim == 2 else r
    expect = v[:, None] + np.cross(w3, r3.T).T[:dim]
    assert np.allclose(vel[:, 1:8], expect, rtol=0, atol=1e-14)
    assert np.allclose(nw[:, 1:8], rot @ normals)
    assert np.all(pos[:, [0, 8]] == 0.0)


def test_wrench_is_bit_identical_whatever_the_particle_order():
    rng = np.random.default_rng(1)
    n, dim = 50, 3
    pos, acc = rng.standard_normal((dim, n)), rng.standard_normal((dim, n)) * 1e3
    mass, pid = rng.uniform(0.5, 1.5, n), np.arange(n, dtype=np.int32)
    x = np.zeros(3)
    a = body_wrench(pos, acc, mass, pid, 0, n, x, np.zeros((6, n)))
    perm = rng.permutation(n)
    b = body_wrench(pos[:, perm].copy(), acc[:, perm].copy(), mass[perm].copy(), pid[perm].copy(),
                    0, n, x, np.zeros((6, n)))
    assert np.array_equal(a, b)
    assert np.allclose(a[:3], (mass * acc).sum(1))


def test_monaghan_kos_1999_repulsive_force_hand_values():
    h, dp, c0 = 0.013, 0.01, 30.0
    psi, xi = 0.01, 0.004
    q = psi / (2 * h)
    hand = 0.01 * c0 ** 2 / h * (1 - q) / math.sqrt(q) * 0.5 * (1 + math.cos(2 * math.pi * xi / dp))
    assert terms.repulsive_force(psi, xi, dp, h, c0, 1.0) == pytest.approx(hand)
    assert terms.repulsive_force(2 * h, 0.0, dp, h, c0, 1.0) == 0.0
    assert terms.repulsive_force(psi, dp, dp, h, c0, 1.0) == 0.0
    assert terms.repulsive_epsilon(0.1, 1.0, 0.5, c0) == pytest.approx(0.02)
    assert terms.repulsive_epsilon(-0.5, 1.0, 0.0, c0) == pytest.approx(0.52)
    assert terms.repulsive_epsilon(-2.0, 1.0, -0.3, c0) == pytest.approx(1.0 + 20 * 0.3 / c0)


class StillBody:
    """A 2D body link that stays at centre c, unturned, whatever the loads."""

    def __init__(self, offsets, normals, first_pid, c):
        self.geometry, self.c = BodyParticles(offsets, normals, first_pid), c

    def pose(self):
        return self.c, np.eye(2), np.zeros(2), np.zeros(1)

    def advance(self, wrench, dt, t):
        pass


@pytest.mark.parametrize("bc", ["dbc", "repulsive"])
def test_newton_third_law_fluid_and_body_forces_are_equal_and_opposite(bc):
    """No walls, no gravity: the body particles' forces cancel the fluid's reaction exactly."""
    dim, dp = 2, 0.05
    pts, vol = fluid_block([0.0, 0.0], [1.0, 0.6], dp)
    offs, nrm = box_surface([0.3, 0.3], dp, 2)
    c = np.array([0.5, 0.6 + 0.15 + 0.5 * dp * 0.5])
    pos = np.hstack([pts, offs + c[:, None]])
    nf, nb = pts.shape[1], offs.shape[1]
    rng = np.random.default_rng(3)
    vel = np.hstack([0.2 * rng.standard_normal((dim, nf)), np.zeros((dim, nb))])
    kind = np.r_[np.zeros(nf, np.int8), np.full(nb, BODY, np.int8)]
    p = Particles(pos=np.ascontiguousarray(pos), vel=np.ascontiguousarray(vel),
                  rho=1000.0 * (1 + 0.01 * rng.random(nf + nb)), mass=np.full(nf + nb, 1000.0 * vol),
                  kind=kind, pid=np.arange(nf + nb, dtype=np.int32))

    o = SPHOptions(dim=2, dp=dp, c0=20.0, gravity=(0.0, 0.0), body_boundary=bc,
                   still_water_level=0.6, water_depth=0.6)
    run = prepare(p, o, [-2, -2], [3, 3], bodies=[StillBody(offs, nrm, nf, c)])
    sort_by_cell(run)
    forces(run, run.p.pos, run.p.vel, run.p.rho)
    fluid = run.p.kind == FLUID
    f_fluid = (run.p.mass[fluid] * run.work.acc[:, fluid]).sum(1)
    f_body = (run.p.mass[~fluid] * run.work.acc[:, ~fluid]).sum(1)
    assert np.abs(f_body).max() > 0
    assert np.allclose(f_fluid + f_body, 0.0, atol=1e-10 * np.abs(f_body).max())


def test_free_fall_z0_minus_g_t2_over_2_of_a_body_above_the_water():
    scene = load_scene("cube-drop-2d", {"time.end": 0.1})
    run = build_run(scene)
    advance(run, 0.1)
    b = run.bodies[0]
    t = run.t
    z0 = scene.bodies[0].center[-1]
    assert b.state.x[2] == pytest.approx(z0 - 0.5 * 9.81 * t * t, abs=1e-9)
    assert b.state.x[0] == pytest.approx(2.0, abs=1e-12) and abs(b.state.q[2]) < 1e-12
    # the body particles follow the body exactly
    k = run.p.kind == BODY
    assert run.p.pos[1, k].min() == pytest.approx(b.pose()[0][1] + b.geometry.offsets[1].min(),
                                                  abs=1e-12)


def test_body_scene_errors():
    base = {"tank": {"size": [2.0, 2.0]}, "fluid": [{"min": [0, 0], "max": [2, 1]}],
            "sph": {"dp": 0.05}}
    with pytest.raises(SceneError, match="body\\[0\\]: give exactly one of density or mass"):
        parse_scene(base | {"body": [{"size": [0.2, 0.2], "center": [1, 1.5]}]}, "t")
    with pytest.raises(SceneError, match="body\\[0\\].fixed"):
        parse_scene(base | {"body": [{"size": [0.2, 0.2], "center": [1, 1.5], "density": 500,
                                      "fixed": ["yaw"]}]}, "t")
    with pytest.raises(SceneError, match="does not fit"):
        parse_scene(base | {"body": [{"size": [0.2, 0.2], "center": [1.95, 1.5], "density": 500}]}, "t")


def test_the_guard_runs_between_the_loads_and_the_new_pose():
    """end_step: loads out (advance), the stability guard against the pose before them, then
    wait() for the new pose, then the body particles placed: the order that lets a remote body
    integrate while the fluid is checked, the same for a link with and without wait()."""
    from sph_engine import solver
    from services.assemble.run import build_run
    from services.scene import load_scene
    run = build_run(load_scene("floating-cube-2d", {"sph.dp": 0.5}))
    link = run.bodies[0]
    calls = []
    advance, place = link.advance, solver.place_bodies
    link.advance = lambda *a: (calls.append("advance"), advance(*a))[1]
    link.wait = lambda: calls.append("wait")
    before = link.pose()
    seen = []
    check = solver.check

    def spy_check(r, poses=None):
        calls.append("check")
        seen.append(poses)
        return check(r, poses)
    try:
        solver.check = spy_check
        solver.place_bodies = lambda r: (calls.append("place"), place(r))[1]
        solver.end_step(run, 1e-4)
    finally:
        solver.check, solver.place_bodies = check, place
    assert calls == ["advance", "check", "wait", "place"]
    assert np.array_equal(seen[0][0][0], before[0])  # the guard saw pose n


@pytest.mark.parametrize("dim", [2, 3])
def test_fluid_in_box_is_the_body_axes_box_test(dim):
    """The guard's first pass: fluid particles whose body-axes coordinates R^T (x - X) lie in
    [lo, hi], against the same test in numpy, for a turned and moved body; other kinds never."""
    from sph_engine.bodies import fluid_in_box
    rng = np.random.default_rng(7)
    n = 5000
    pos = rng.uniform(-2.0, 2.0, (dim, n))
    kind = rng.choice(np.array([FLUID, BODY, 1], np.int8), n)
    x = rng.uniform(-0.5, 0.5, dim)
    if dim == 2:
        rot = rotation_2d(0.7)
    else:
        q = rng.normal(size=4)
        from rigid_body.quaternion import to_matrix
        rot = to_matrix(q / np.linalg.norm(q))
    lo, hi = np.array([-1.0, -0.3, -0.6][:dim]), np.array([0.8, 0.5, 0.2][:dim])
    mask = np.full(n, 7, np.uint8)
    count = fluid_in_box(pos, kind, FLUID, x, rot, lo, hi, mask)
    local = rot.T @ (pos - x[:, None])
    expect = (kind == FLUID) & np.all((local >= lo[:, None]) & (local <= hi[:, None]), axis=0)
    assert 0 < count < (kind == FLUID).sum()
    assert count == expect.sum() and np.array_equal(mask.astype(bool), expect)


@pytest.mark.parametrize("body", [
    {"shape": "circle", "radius": 0.3, "center": [2.0, 2.25], "density": 500.0,
     "pitch": 30.0},
    {"shape": "polygon", "vertices": [[-0.4, -0.2], [0.4, -0.2], [0.0, 0.35], [-0.4, -0.2]],
     "center": [2.0, 2.25], "density": 500.0, "pitch": -20.0},
])
def test_the_tunnelling_guard_names_the_same_particle_with_and_without_its_box(body):
    """The box pass only narrows the fluid the shape's own test sees: a fluid particle pushed
    into a turned body is caught and named the same with the bounds as with every particle
    tested, and one in the bounding box but outside the body is not."""
    from sph_engine.solver import StabilityError, check
    scene = load_scene("cube-drop-2d", {"sph.dp": 0.1, "body": [body]})
    run = build_run(scene)
    link = run.bodies[0]
    assert link.deep_box is not None
    check(run)  # nothing inside at the start
    x, rot = link.pose()[:2]
    lo, hi = link.deep_box
    fluid = np.flatnonzero(run.p.kind == FLUID)
    top_left = np.array([lo[0] + 0.02, hi[1] - 0.02])  # in the bounding box, outside the shape
    corner = np.asarray(x) + rot @ top_left
    assert not link.deep_inside(top_left[:, None])[0]
    run.p.pos[:, fluid[0]] = corner
    check(run)
    run.p.pos[:, fluid[1]] = np.asarray(x) + rot @ np.array([0.05, 0.0])  # inside
    messages = []
    for box in (link.deep_box, None):
        link.deep_box = box
        with pytest.raises(StabilityError, match="tunnelled into a body") as e:
            check(run)
        messages.append(str(e.value))
    assert messages[0] == messages[1] and f"first {run.p.pid[fluid[1]]} " in messages[0]


def test_a_body_whose_pids_repeat_or_miss_is_refused():
    """Placement and wrench find a body's particles by pid: a Particles set where one of the
    body's pids is missing or repeated is refused by prepare, naming the body and the range."""
    dp = 0.05
    pts, vol = fluid_block([0.0, 0.0], [1.0, 0.6], dp)
    offs, nrm = box_surface([0.3, 0.3], dp, 1)
    c = np.array([0.5, 0.9])
    nf, nb = pts.shape[1], offs.shape[1]

    o = SPHOptions(dim=2, dp=dp, c0=20.0, gravity=(0.0, -9.81), body_boundary="dbc",
                   still_water_level=0.6, water_depth=0.6)
    for pid in (np.r_[np.arange(nf + nb - 1), nf],             # the body's first pid twice
                np.r_[np.arange(nf + nb - 1), nf + nb + 5]):   # its last one missing
        p = Particles(pos=np.ascontiguousarray(np.hstack([pts, offs + c[:, None]])),
                      vel=np.zeros((2, nf + nb)), rho=np.full(nf + nb, 1000.0),
                      mass=np.full(nf + nb, 1000.0 * vol),
                      kind=np.r_[np.zeros(nf, np.int8), np.full(nb, BODY, np.int8)],
                      pid=pid.astype(np.int32))
        with pytest.raises(ValueError, match=f"body 0: its {nb} particles need the pids {nf} to"):
            prepare(p, o, [-2, -2], [3, 3], bodies=[StillBody(offs, nrm, nf, c)])
