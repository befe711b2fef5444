"""The 6-DOF fuselage dynamics service: publishes body state k, waits for the fluid (and rotor)
loads of step k, integrates to k+1 with the dt the SPH service chose."""
import rigid_body
import schemas

from ..assemble.bodies import accelerometer_points, rigid_body_of
from ..assemble.link import angular_velocity_world, body_loads, gravity_3d
from . import keys
from .participant import serve


def state_message(k: int, t: float, s: rigid_body.BodyState):
    return schemas.BodyState(
        step=k, sim_time=t, position=schemas.vec3(s.x), orientation=schemas.quat(s.q),
        velocity=schemas.vec3(s.v), angular_velocity=schemas.vec3(angular_velocity_world(s)),
        acceleration=schemas.vec3(s.acc), angular_acceleration=schemas.vec3(s.alpha))


def frame_message(t: float, s: rigid_body.BodyState):
    """The fuselage pose as a foxglove.FrameTransform (world -> body)."""
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
    m = FrameTransform(parent_frame_id="world", child_frame_id="body")
    m.timestamp.FromNanoseconds(int(t * 1e9))
    m.translation.x, m.translation.y, m.translation.z = (float(v) for v in s.x)
    m.rotation.w, m.rotation.x, m.rotation.y, m.rotation.z = (float(v) for v in s.q)
    return m


def main(config: dict) -> int:
    return serve(config, _work)


def _work(part) -> None:
    scene = part.scene()
    body, state = rigid_body_of(scene.bodies[0], scene.dim)
    g3 = gravity_3d(scene.sph.gravity, scene.dim)
    pub = part.publisher("state")
    frames = keys.bulk_publisher(part.session, keys.key(part.run_id, "body", "frame"))
    sph_in = part.inbox("sph", "loads")
    rotor_in = part.inbox("rotor", "loads") if scene.rotor else None
    names, points = accelerometer_points(scene.bodies[0])
    acc_pub = part.publisher("accelerometers") if names else None
    first, deadline = part.begin()
    k, t, next_frame = 0, 0.0, 0.0
    while True:
        pub.put(schemas.encode(state_message(k, t, state)))
        if acc_pub is not None:
            a = rigid_body.point_acceleration(state, points)
            acc_pub.put(schemas.encode(schemas.Accelerometers(
                step=k, sim_time=t, names=names, acceleration=[schemas.vec3(v) for v in a])))
        if t >= next_frame:
            frames.put(frame_message(t, state).SerializeToString())
            next_frame += scene.time.output_every
        loads = sph_in.take(k, first if k == 0 else deadline)
        f, m = schemas.as_array(loads.force), schemas.as_array(loads.moment)
        rf = None
        if rotor_in is not None:
            rl = rotor_in.take(k, deadline)
            rf = schemas.as_array(rl.force)
            m = m + schemas.as_array(rl.moment)
        state = rigid_body.step(state, body, body_loads(body, f, g3, rf), m, loads.dt)
        t = loads.sim_time + loads.dt
        k += 1
