"""The 6-DOF fuselage dynamics service: publishes body state k, waits for the fluid (and rotor)
loads of step k, integrates to k+1 with the dt the SPH service chose. For viewers it also
publishes the body's shape once (foxglove.SceneUpdate in frame "body") and its pose at output
times (foxglove.FrameTransform world -> body), which moves that shape."""
import numpy as np

import rigid_body
import schemas
from sph_engine.shapes import to_3d

from ..assemble import checkpoint
from ..assemble.bodies import accelerometer_points, kinematics_of, rigid_body_of
from ..assemble.link import angular_velocity_world, body_loads, gravity_3d, with_airframe
from . import keys
from .participant import serve


def state_message(k: int, t: float, s: rigid_body.BodyState, cut: bool = False):
    return schemas.BodyState(
        step=k, sim_time=t, position=schemas.vec3(s.x), orientation=schemas.quat(s.q),
        velocity=schemas.vec3(s.v), angular_velocity=schemas.vec3(angular_velocity_world(s)),
        acceleration=schemas.vec3(s.acc), angular_acceleration=schemas.vec3(s.alpha),
        checkpoint=cut)


def frame_message(t: float, s: rigid_body.BodyState):
    """The fuselage pose as a foxglove.FrameTransform (world -> body)."""
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
    m = FrameTransform(parent_frame_id="world", child_frame_id="body")
    # rounded like the recorder rounds sim_time: frame and state of a step share a log_time
    m.timestamp.FromNanoseconds(int(round(t * 1e9)))
    m.translation.x, m.translation.y, m.translation.z = (float(v) for v in s.x)
    m.rotation.w, m.rotation.x, m.rotation.y, m.rotation.z = (float(v) for v in s.q)
    return m


DEPTH_2D = 1.0        # m along y of a 2D body: the unit depth its mass per metre assumes
SHAPE_COLOR = (0.95, 0.55, 0.1, 0.85)  # orange, slightly see-through: fluid inside shows


def _identity(pose):
    pose.orientation.w = 1.0  # an unset quaternion is all zeros, not the identity


def scene_message(shape, dim: int, name: str = "body"):
    """The body's shape as a foxglove.SceneUpdate: one entity in frame "body" (body axes, CG at
    the origin), frame-locked so it follows the recorded world -> body transform, lifetime
    forever. Meshes as a triangle list, boxes as a cube, spheres as a sphere, 2D circles as a
    cylinder along y, polygons, wedges, cylinders and prisms as their triangle mesh; any other
    shape as its bounding box (the entity's metadata says which)."""
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
    msg = SceneUpdate()
    e = msg.entities.add(frame_id="body", id=name, frame_locked=True)
    e.timestamp.FromNanoseconds(0)  # sim start, like the other messages' sim-time stamps
    kind = shape.name
    if kind == "stl":
        tri = e.triangles.add()
        _identity(tri.pose)
        for x, y, z in np.asarray(shape.vertices, float):
            tri.points.add(x=float(x), y=float(y), z=float(z))
        tri.indices.extend(int(i) for i in np.asarray(shape.faces).ravel())
        tri.color.r, tri.color.g, tri.color.b, tri.color.a = SHAPE_COLOR
        drawn = f"triangles ({len(shape.faces)})"
    elif hasattr(shape, "surface_mesh"):  # polygons, wedges, cylinders, prisms: their mesh
        verts, faces = shape.surface_mesh(DEPTH_2D)
        tri = e.triangles.add()
        _identity(tri.pose)
        for x, y, z in verts:
            tri.points.add(x=float(x), y=float(y), z=float(z))
        tri.indices.extend(int(i) for i in faces.ravel())
        tri.color.r, tri.color.g, tri.color.b, tri.color.a = SHAPE_COLOR
        drawn = f"triangles ({len(faces)})"
    elif kind in ("sphere", "circle"):
        d = 2.0 * float(shape.values["radius"])
        if kind == "sphere":
            prim = e.spheres.add()
            _identity(prim.pose)
            prim.size.x = prim.size.y = prim.size.z = d
        else:
            prim = e.cylinders.add(bottom_scale=1.0, top_scale=1.0)  # 0 would be a cone point
            # Foxglove's cylinder axis is z; the 2D disc's axis is y: -90 deg about x
            prim.pose.orientation.w, prim.pose.orientation.x = np.sqrt(0.5), -np.sqrt(0.5)
            prim.size.x, prim.size.y, prim.size.z = d, d, DEPTH_2D
        prim.color.r, prim.color.g, prim.color.b, prim.color.a = SHAPE_COLOR
        drawn = kind
    else:
        lo, hi = (np.asarray(b, float) for b in shape.bounds)
        cube = e.cubes.add()
        _identity(cube.pose)
        cube.pose.position.x, cube.pose.position.y, cube.pose.position.z = to_3d(0.5 * (lo + hi), dim, 0.0)
        cube.size.x, cube.size.y, cube.size.z = to_3d(hi - lo, dim, DEPTH_2D)
        cube.color.r, cube.color.g, cube.color.b, cube.color.a = SHAPE_COLOR
        drawn = "cube" if kind == "box" else "bounding box"
    e.metadata.add(key="shape", value=kind)
    e.metadata.add(key="drawn_as", value=drawn)
    return msg


def main(config: dict) -> int:
    return serve(config, _work)


def _work(part) -> None:
    scene = part.scene()
    body, state = rigid_body_of(scene.bodies[0], scene.dim)
    kin = kinematics_of(scene.bodies[0], scene.dim, state)  # None: free (6-DOF)
    if kin is not None:
        state = kin.initial()
    g3 = gravity_3d(scene.sph.gravity, scene.dim)
    pub = part.publisher("state")
    frames = part.frame_queue("frame")
    scene_pub = part.once_publisher("scene")
    sph_in = part.inbox("sph", "loads")
    rotor_in = part.inbox("rotor", "loads") if scene.rotor else None
    names, points = accelerometer_points(scene.bodies[0])
    acc_pub = part.publisher("accelerometers") if names else None
    first, deadline = part.begin()
    # once, after the start (the recorder is listening by then): it is in the log for anyone
    # who opens it later
    scene_pub.put(scene_message(scene.bodies[0].shape, scene.dim).SerializeToString(),
                  attachment=keys.step_attachment(0))
    k, t, next_frame, cut = 0, 0.0, 0.0, False
    run_dir, resume = part.config.get("run_dir"), part.config.get("resume_step")
    k0 = resume or 0  # the first step of this process: the SPH may still be compiling
    if resume is not None:
        arrays, info = checkpoint.load(run_dir, resume, "body")
        state, k, t, next_frame = checkpoint.restore_body(arrays), resume, info["t"], info["next_frame"]
    while True:
        if cut:  # the SPH service chose this step for a checkpoint (on the loads of k - 1)
            frames.wait_sent()  # the frames of the steps before the cut are on their way
            checkpoint.save_or_warn(run_dir, k, "body", checkpoint.body_state(state),
                                    {"t": t, "next_frame": next_frame})
        pub.put(schemas.encode(state_message(k, t, state, cut)))
        if acc_pub is not None:
            a = rigid_body.point_acceleration(state, points)
            acc_pub.put(schemas.encode(schemas.Accelerometers(
                step=k, sim_time=t, names=names, acceleration=[schemas.vec3(v) for v in a])))
        if t >= next_frame:
            frames.put(frame_message(t, state).SerializeToString(), keys.step_attachment(k))
            next_frame += scene.time.output_every
        loads = sph_in.take(k, first if k == k0 else deadline)
        f, m = schemas.as_array(loads.force), schemas.as_array(loads.moment)
        rf = rm = None
        if rotor_in is not None:
            rl = rotor_in.take(k, deadline)
            rf, rm = schemas.as_array(rl.force), schemas.as_array(rl.moment)
        rf, rm = with_airframe(scene.airframe, state, rf, rm)
        if rm is not None:
            m = m + rm
        if kin is not None:  # fixed or prescribed: the loads are logged, they do not move it
            state = kin.step(state, loads.sim_time, loads.dt)
        else:
            state = rigid_body.step(state, body, body_loads(body, f, g3, rf), m, loads.dt)
        t = loads.sim_time + loads.dt
        k += 1
        cut = loads.checkpoint and bool(run_dir)
