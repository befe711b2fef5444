"""Rigid body alone: free fall, the Dzhanibekov flip with conserved invariants, mass properties."""
import numpy as np
import pytest
import trimesh

from rigid_body import (angular_momentum_world, box, from_mesh, initial_state, kinetic_energy,
                        make_body, step)
from rigid_body import quaternion as quat

G = np.array([0.0, 0.0, -9.81])


def test_free_fall_x0_plus_v0_t_plus_g_t2_over_2_is_exact():
    body = make_body(box([1, 2, 3], 500.0))
    s = initial_state([0.0, 0.0, 10.0], v=[1.0, 0.0, 2.0])
    dt, n = 1e-3, 2000
    for _ in range(n):
        s = step(s, body, body.props.mass * G, np.zeros(3), dt)
    t = n * dt
    exact = np.array([0.0, 0.0, 10.0]) + np.array([1.0, 0.0, 2.0]) * t + 0.5 * G * t * t
    assert np.allclose(s.x, exact, rtol=0, atol=1e-12 * 40)
    assert np.allclose(s.v, [1.0, 0.0, 2.0] + G * t, rtol=0, atol=1e-12 * 20)


def test_dzhanibekov_flip_conserves_energy_and_angular_momentum():
    # an asymmetric body with products of inertia: diag(1, 2, 3) seen in rotated body axes
    rot = quat.to_matrix(quat.multiply(quat.about_axis(0, 0.4), quat.about_axis(2, 0.7)))
    inertia = rot @ np.diag([1.0, 2.0, 3.0]) @ rot.T
    props = box([1, 1, 1], 1.0)._replace(inertia=inertia)
    body = make_body(props)
    # spin close to the intermediate axis
    s = initial_state([0, 0, 0], omega=rot @ np.array([1e-3, 1.0, 1e-3]))
    e0, l0 = kinetic_energy(s, body), np.linalg.norm(angular_momentum_world(s, body))
    along = []
    for k in range(100_000):
        s = step(s, body, np.zeros(3), np.zeros(3), 5e-4)
        if k % 100 == 0:
            along.append((rot.T @ s.omega)[1])
    along = np.array(along)
    assert along.max() > 0.9 and along.min() < -0.9  # it flips (repeatedly)
    assert abs(kinetic_energy(s, body) / e0 - 1) < 1e-6
    assert abs(np.linalg.norm(angular_momentum_world(s, body)) / l0 - 1) < 1e-6
    assert abs(np.linalg.norm(s.q) - 1) < 1e-12


def test_box_mesh_mass_properties_match_analytic():
    size, rho = (2.0, 1.0, 0.5), 500.0
    mesh = trimesh.creation.box(extents=size)
    mesh.apply_translation([1.0, -2.0, 3.0])
    got = from_mesh(mesh, density=rho)
    ref = box(size, rho * np.prod(size))
    assert got.mass == pytest.approx(ref.mass, rel=1e-10)
    assert np.allclose(got.cg, [1.0, -2.0, 3.0], rtol=0, atol=1e-10)
    assert np.allclose(got.inertia, ref.inertia, rtol=1e-10, atol=1e-10 * ref.inertia.max())


def test_mesh_overrides_and_errors():
    mesh = trimesh.creation.box(extents=(1, 1, 1))
    p = from_mesh(mesh, mass=10.0, cg=[0, 0, -0.2])
    assert p.mass == pytest.approx(10.0) and np.allclose(p.cg, [0, 0, -0.2])
    assert p.inertia[0, 0] == pytest.approx(10 / 6 + 10 * 0.04)
    open_mesh = trimesh.Trimesh(mesh.vertices, mesh.faces[:-2])
    with pytest.raises(ValueError, match="hull.stl: the mesh is not closed"):
        from_mesh(open_mesh, density=1.0, name="hull.stl")
    with pytest.raises(ValueError, match="exactly one"):
        from_mesh(mesh)


def test_guided_drop_keeps_fixed_dofs():
    body = make_body(box([1, 1, 1], 100.0), fixed=("x", "y", "roll", "pitch", "yaw"))
    s = initial_state([0, 0, 1.0], v=[3.0, 0, 0], omega=[1.0, 2.0, 3.0])
    for _ in range(100):
        s = step(s, body, [50.0, 20.0, -981.0], [5.0, 5.0, 5.0], 1e-3)
    assert s.x[0] == 0.0 and s.x[1] == 0.0 and np.allclose(s.omega, 0.0)
    assert np.allclose(s.q, [1, 0, 0, 0])
    with pytest.raises(ValueError, match="unknown degree"):
        make_body(box([1, 1, 1], 1.0), fixed=("heave",))


def test_added_mass_relation():
    ma, m = 300.0, 100.0
    body = make_body(box([1, 1, 1], m), added_mass=ma)
    s = initial_state([0, 0, 0])._replace(acc=np.array([0.0, 0.0, -2.0]))
    f = np.array([0.0, 0.0, 500.0])
    s1 = step(s, body, f, np.zeros(3), 1e-3)
    assert np.allclose(s1.acc, (f + ma * np.array([0, 0, -2.0])) / (m + ma))
