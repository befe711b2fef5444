"""The helicopter case: STL to particles, the generic fuselage, accelerometers, skin pressure."""
import numpy as np
import pytest
import trimesh

import rigid_body
from services.scene import SceneError, load_scene, parse_scene
from sph_engine.bodies import skin_patches, skin_pressure
from sph_engine.fuselage import generic_fuselage
from sph_engine.mesh_particles import MeshError, inside_mesh, load_mesh, mesh_particles


def test_sphere_particles_volume_and_normals_converge():
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.5)
    errs = []
    for dp in (0.1, 0.05, 0.025):
        pts, nrm, rep = mesh_particles(sphere, dp)
        assert rep.particles == pts.shape[1] > 0
        assert np.all(np.linalg.norm(pts, axis=0) < 0.5 + 1e-9)  # exact fill: inside the surface
        radial = pts / np.linalg.norm(pts, axis=0)
        assert np.degrees(np.arccos(np.clip((radial * nrm).sum(0), -1, 1))).mean() < 5.0
        errs.append(abs(rep.volume_error))
    assert errs[-1] < 0.01 and errs[-1] < errs[0]


def test_fuselage_mesh_is_closed_and_converts():
    mesh = generic_fuselage()
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert np.allclose(mesh.extents, [1.3, 0.26, 0.30], atol=1e-3)
    pts, nrm, rep = mesh_particles(mesh, 0.02)
    assert rep.particles > 1000 and abs(rep.volume_error) < 0.1 and rep.normal_error_deg < 5.0
    assert inside_mesh(mesh, [[0.5, 0.0, 0.0], [0.5, 0.5, 0.0]]).tolist() == [True, False]


def test_bad_meshes_are_named(tmp_path):
    box = trimesh.creation.box(extents=(1, 1, 1))
    open_box = trimesh.Trimesh(box.vertices, box.faces[:-1])
    f = tmp_path / "open.stl"
    open_box.export(f)
    mesh, repaired = load_mesh(f)  # one missing triangle: a flat hole, filled exactly, and said
    assert mesh.is_watertight and "filled 1 flat hole(s)" in repaired
    assert mesh.volume == pytest.approx(1.0)
    # a corner cut away: the hole is not flat, its fill would make up part of the body
    corner = trimesh.Trimesh(box.vertices, box.faces[~np.any(box.faces == 0, axis=1)], process=False)
    c = tmp_path / "corner.stl"
    corner.export(c)
    with pytest.raises(MeshError, match="not all flat.*repair = true"):
        load_mesh(c)
    mesh, repaired = load_mesh(c, repair=True)
    assert mesh.is_watertight and "filled 1 hole(s)" in repaired and mesh.volume < 1.0
    inverted = box.copy()
    inverted.invert()
    g = tmp_path / "inside_out.stl"
    inverted.export(g)
    mesh, repaired = load_mesh(g, units="mm")
    assert mesh.volume == pytest.approx(1e-9) and "flipped" in repaired
    with pytest.raises(MeshError, match="no such mesh file"):
        load_mesh(tmp_path / "nope.stl")
    with pytest.raises(MeshError, match="unknown units"):
        load_mesh(g, units="furlong")
    (tmp_path / "junk.stl").write_text("solid junk\nendsolid\n")
    with pytest.raises(MeshError, match="junk.stl"):
        load_mesh(tmp_path / "junk.stl")


def test_heli_scenes_load_and_bad_file_is_named(tmp_path):
    s = load_scene("heli-drop-calm")
    b = s.bodies[0]
    assert b.shape.name == "stl" and b.mass == 6.0 and len(b.accelerometers) == 3 and s.rotor is not None
    assert load_scene("heli-drop-forward").bodies[0].pitch == 6.0
    data = {"tank": {"size": [2, 1, 1]}, "fluid": [{"min": [0, 0, 0], "max": [2, 1, 0.4]}],
            "sph": {"dp": 0.05}, "body": [{"shape": "stl", "file": str(tmp_path / "x.stl"),
                                           "mass": 5.0, "center": [1, 0.5, 0.7]}]}
    with pytest.raises(SceneError, match=r"body\[0\].file: .*no such mesh file"):
        parse_scene(data, "t")


def test_point_acceleration_of_a_spinning_body():
    s = rigid_body.initial_state([0, 0, 0], omega=[0.0, 0.0, 2.0])._replace(acc=np.array([0, 0, -1.0]))
    a = rigid_body.point_acceleration(s, [[1.0, 0.0, 0.0]])
    assert np.allclose(a, [[-4.0, 0.0, -1.0]])  # centripetal w^2 r, plus the CG's


def test_skin_patches_average_pressures():
    offsets = np.array([[0.01, 0.02, 0.31], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    idx, centres = skin_patches(offsets, 0.1)
    assert idx.tolist() == [0, 0, 1] and centres.shape == (3, 2)
    b, rho0 = 1e5, 1000.0
    rho = np.array([1000.0, 1001.0, 1002.0, 999.0])
    pid = np.array([7, 10, 11, 12], np.int32)  # body pids 10..12; 7 is fluid
    p = skin_pressure(rho, pid, 10, idx, 2, rho0, b, 7.0)
    assert p[0] == pytest.approx(b * (1.001 ** 7 - 1) / 2 + b * (1.002 ** 7 - 1) / 2)
    assert p[1] == pytest.approx(b * (0.999 ** 7 - 1))


@pytest.mark.slow
def test_heli_drop_records_accelerometers_and_skin_pressure(tmp_path):
    from services.cosim.launcher import launch
    from services.logs.read import by_topic, records
    res = launch("heli-drop-calm", {"time.end": 0.03}, out_dir=str(tmp_path), quiet=True)
    assert res.ok, res.message
    assert res.components == ["recorder", "sph", "body", "rotor"]
    recs, _ = records(res.log)
    acc = by_topic(recs, "/body/accelerometers")
    assert len(acc) == res.progress["steps"] + 1 and list(acc[0].msg.names) == ["cg", "cockpit", "tail"]
    peak = max(abs(r.msg.acceleration[0].z) for r in acc)
    assert 9.81 < peak < 100 * 9.81  # the slam shows, and stays physical
    skin = by_topic(recs, "/sph/skin_pressure")
    assert skin and max(max(r.msg.pressure) for r in skin) > 1e3  # kPa on the hull
