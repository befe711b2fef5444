"""The SPH fluid service: steps the fluid, sends the fluid loads of step k, receives body state
k+1 (serial explicit coupling; dt comes from the SPH CFL condition)."""
import time

import numpy as np

import schemas
from sph_engine.eos import pressure_field
from sph_engine.kinds import FLUID
from sph_engine.shapes import to_3d
from sph_engine.solver import StabilityError, advance, restart_wall_clock

from ..assemble import checkpoint
from ..assemble.bodies import inside_bodies
from ..assemble.checkpoint import Schedule
from ..assemble.inprocess import monitor_line, summary
from ..assemble.link import hub_probe, pose_from, wrench_to_3d
from ..assemble.rotor import rotor_probe
from ..assemble.run import build_run
from . import keys
from .participant import serve


class RemoteBody:
    """BodyLink over Zenoh: advance() publishes the loads of step k; wait() blocks until the
    body service answers with the state of step k+1 (the solver runs its guard in between)."""

    def __init__(self, geometry, dim, inbox, loads_pub, deadline_s, first_deadline_s,
                 surface_pub=None, probe=None, k0=0, schedule=None):
        self.geometry, self.dim, self.inbox, self.pub = geometry, dim, inbox, loads_pub
        self.surface_pub, self.probe = surface_pub, probe
        if probe is not None:
            self.surface_probe = self._surface_probe
        self.deadline_s, self.k, self.schedule = deadline_s, k0, schedule
        self.msg = None
        self.wait_s = 0.0  # time spent waiting for the body: the exchange cost per step
        self.receive(first_deadline_s)

    def receive(self, timeout):
        t0 = time.perf_counter()
        m = self.msg = self.inbox.take(self.k, timeout)
        if self.k > 0:
            self.wait_s += time.perf_counter() - t0
        # decoded once per message: the step asks for the pose several times (placing the body
        # particles twice, the wrench, the tunnelling guard), 7 % of a step at 20k particles
        self._pose = pose_from(schemas.as_array(m.position), schemas.as_array(m.orientation),
                               schemas.as_array(m.velocity), schemas.as_array(m.angular_velocity),
                               self.dim)

    def _surface_probe(self):
        from rigid_body import BodyState
        m = self.msg
        state = BodyState(schemas.as_array(m.position), schemas.as_array(m.orientation),
                          schemas.as_array(m.velocity), np.zeros(3))
        return hub_probe(state, self.probe[0], self.dim, self.probe[1], self.probe[2])

    def observe_surface(self, step, t, level):
        self.surface_pub.put(schemas.encode(schemas.Surface(step=step, sim_time=t, level=level)))

    def pose(self):
        return self._pose

    def advance(self, wrench, dt, t):
        f, mo = wrench_to_3d(wrench, self.dim)
        # decided one step ahead, so the body saves the same step k+1 (assemble/checkpoint.py)
        cut = self.schedule is not None and self.schedule.due(self.k + 1)
        self.pub.put(schemas.encode(schemas.Loads(step=self.k, sim_time=t, force=schemas.vec3(f),
                                                  moment=schemas.vec3(mo), source="sph", dt=dt,
                                                  checkpoint=cut)))
        self.k += 1

    def wait(self):
        self.receive(self.deadline_s)


# The particle frame's per-point fields, float32 each, in this order: position first (what every
# reader needs), then what Foxglove can colour the water by (its "Color by" picks any field).
POINT_FIELDS = ("x", "y", "z", "pressure", "speed")


def point_cloud(run):
    """Fluid particles as a foxglove.PointCloud, float32 fields POINT_FIELDS: x, y, z [m] (2D
    runs in the x-z plane), pressure [Pa] from the Tait EOS the solver uses (paper eq. 36),
    speed [m/s]."""
    from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
    from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
    p, o = run.p, run.opts
    fluid = p.kind == FLUID
    pts = np.zeros((int(fluid.sum()), len(POINT_FIELDS)), np.float32)
    if p.dim == 2:
        pts[:, 0], pts[:, 2] = p.pos[0, fluid], p.pos[1, fluid]
    else:
        pts[:, :3] = p.pos[:, fluid].T
    pts[:, 3] = pressure_field(p.rho[fluid], o.rho0, run.b, o.gamma)
    pts[:, 4] = np.sqrt((p.vel[:, fluid] ** 2).sum(axis=0))
    msg = PointCloud(frame_id="world", point_stride=pts.itemsize * pts.shape[1], data=pts.tobytes())
    msg.pose.orientation.w = 1.0  # an unset quaternion is all zeros, not the identity
    msg.timestamp.FromNanoseconds(int(round(run.t * 1e9)))
    for i, name in enumerate(POINT_FIELDS):
        msg.fields.add(name=name, offset=pts.itemsize * i, type=PackedElementField.FLOAT32)
    return msg


def probe_messages(sample, sampler, dim):
    """The probe, gauge and section messages of one ProbeSample (only the kinds the scene has)."""
    def v3(v):
        return schemas.vec3(to_3d(v, dim, 0.0))
    out = []
    if sampler.names:
        out.append(("pressure_probes", schemas.PressureProbes(
            step=sample.step, sim_time=sample.t, names=sampler.names,
            positions=[v3(c) for c in sample.points.T], pressure=sample.pressure.tolist())))
    if sampler.gauge_names:
        out.append(("wave_gauges", schemas.WaveGauges(
            step=sample.step, sim_time=sample.t, names=sampler.gauge_names,
            positions=[v3((*xy, z)) for xy, z in zip(sampler.gauge_xy.T, sample.level)],
            level=sample.level.tolist())))
    if sampler.section_names and sample.loads_step >= 0:  # no loads before the first step
        wrenches = [wrench_to_3d(np.concatenate([f, m]), dim)
                    for f, m in zip(sample.section_force, sample.section_moment)]
        out.append(("section_loads", schemas.SectionLoads(  # stamped like the loads channel
            step=sample.loads_step, sim_time=sample.loads_t, names=sampler.section_names,
            force=[schemas.vec3(f) for f, _ in wrenches],
            moment=[schemas.vec3(m) for _, m in wrenches])))
    return out


def probe_publisher(part, scene, run):
    """on_step callback: the scene's probes every probes.every steps, each kind on its topic.
    on_step(run, sections=False) leaves out the section loads (a resumed run's first sample:
    the log has those loads already)."""
    from ..assemble.probes import ProbeSampler
    sampler = ProbeSampler(scene, run)
    pubs = {}

    def on_step(run, sections=True):
        if not sampler.due(run):
            return
        sample = sampler.sample(run)
        if not sections:
            sample = sample._replace(loads_step=-1)
        for topic, msg in probe_messages(sample, sampler, scene.dim):
            if topic not in pubs:
                pubs[topic] = part.publisher(topic)
            pubs[topic].put(schemas.encode(msg))
    return on_step


def main(config: dict) -> int:
    return serve(config, _work, on_error=_report_error)


def _report_error(part, e) -> None:
    """Tell the launcher why the fluid solve stopped (an unstable run keeps its diagnostic)."""
    kind = "unstable" if isinstance(e, StabilityError) else "error"
    try:
        pub = part.publisher("progress")
        pub.put(schemas.encode(schemas.Progress(done=True, message=f"{kind}: {e}")))
        time.sleep(0.2)
    except Exception:
        pass


def _work(part) -> None:
    scene = part.scene()
    progress_pub = part.publisher("progress")
    frames = part.frame_queue("particles")
    inbox = part.inbox("body", "state") if scene.bodies else None
    loads_pub = part.publisher("loads") if scene.bodies else None
    surface_pub = part.publisher("surface") if scene.rotor else None
    probe = rotor_probe(scene) if scene.rotor else None
    first, deadline = part.begin()
    links = []
    run_dir, resume = part.config.get("run_dir"), part.config.get("resume_step")
    k0 = resume or 0
    schedule = Schedule(scene.checkpoint, k0) if scene.checkpoint and run_dir else None

    def link(geometry, body, state):
        links.append(RemoteBody(geometry, scene.dim, inbox, loads_pub, deadline, first,
                                surface_pub if not links else None, probe if not links else None,
                                k0=k0, schedule=schedule))
        return links[-1]

    run = build_run(scene, link_factory=link if scene.bodies else None)
    saved = {}
    frames0 = dropped0 = 0  # frames of the segments before a resume
    if resume is not None:
        arrays, saved = checkpoint.load(run_dir, resume, "sph")
        checkpoint.restore_fluid(run, arrays, saved, f"{run_dir}: checkpoint of step {resume}")
        if links:
            links[0].wait_s = saved.get("wait_s", 0.0)
        frames0, dropped0 = saved.get("frames", 0), saved.get("frames_dropped", 0)

    def report(run, done=False, message=""):
        progress_pub.put(schemas.encode(schemas.Progress(
            step=run.step, sim_time=run.t, end_time=scene.time.end, particles=run.p.n,
            wall_s=run.wall_s, done=done, message=message, frames=frames.asked + frames0,
            frames_dropped=frames.dropped + dropped0)))

    skin = None
    if scene.bodies and scene.sph.body_particles_carry_pressure:
        from sph_engine.bodies import skin_patches
        g0 = run.bodies[0].geometry
        idx, centres = skin_patches(g0.offsets, 3.0 * scene.sph.dp)
        c3 = np.zeros((centres.shape[1], 3))
        if scene.dim == 2:
            c3[:, 0], c3[:, 2] = centres
        else:
            c3[:] = centres.T
        skin = (g0, idx, [schemas.vec3(c) for c in c3], part.publisher("skin_pressure"))

    from sph_engine.diagnostics import monitors
    inside = inside_bodies(scene, run.bodies, scene.sph.dp)
    mon_pub = part.publisher("monitors")
    seen = [saved["monitors0"]] if saved.get("monitors0") else []

    def on_output(run):
        frames.put(point_cloud(run).SerializeToString(), keys.step_attachment(run.step))
        m = monitors(run, scene.tank_size, inside)
        if seen:
            seen[1:] = [m]  # first and latest
        else:
            seen.append(m)
        mon_pub.put(schemas.encode(schemas.Monitors(
            step=run.step, sim_time=run.t, fluid_mass=m["fluid_mass"], kinetic_energy=m["kinetic"],
            potential_energy=m["potential"], leaked=m["leaked"], inside_body=m["inside_body"])))
        if skin is not None:
            from sph_engine.bodies import skin_pressure
            g0, idx, centres, pub = skin
            pr = skin_pressure(run.p.rho, run.p.pid, g0.first_pid, idx, len(centres),
                               scene.sph.rho0, run.b, scene.sph.gamma)
            pub.put(schemas.encode(schemas.SkinPressure(step=run.step, sim_time=run.t,
                                                        centres=centres, pressure=pr.tolist())))

    def progress(run):
        part.raise_if_stopped()
        report(run)

    probes = probe_publisher(part, scene, run) if scene.probes else None
    if probes is not None:  # the state at t = 0, or where a resumed run starts
        probes(run, sections=resume is None)

    def save(run):
        frames.wait_sent()  # the frames of the steps before the cut are on their way
        arrays, info = checkpoint.fluid_state(run)
        info.update(monitors0=seen[0] if seen else None,
                    wait_s=links[0].wait_s if links else 0.0,
                    frames=frames.asked + frames0, frames_dropped=frames.dropped + dropped0,
                    frames_sent_segment=frames.sent)
        if checkpoint.save_or_warn(run_dir, run.step, "sph", arrays, info):
            report(run)  # a slow save is activity, not a missed deadline

    # this process's first step compiles or loads the numba cache (and waits for the other
    # services' first, likewise): timed apart from the stepping, as an in-process run does
    first = {"wall": run.wall_s, "wait": links[0].wait_s if links else 0.0}

    def on_step(run):
        part.clock.stepped(run.step)
        if "s" not in first:
            first["s"] = run.wall_s - first["wall"]
            restart_wall_clock(run, first["wall"], run.wall_steps - 1)
            if links:
                first["wait_s"] = links[0].wait_s - first["wait"]
                links[0].wait_s = first["wait"]
        if probes is not None:
            probes(run)
        # with a body the cut was decided one step ahead and told it (RemoteBody.advance)
        if schedule is not None and schedule.cut_now(run.step, decided_ahead=bool(links)):
            save(run)
            schedule.taken()

    from ..assemble.baton import chain, from_env
    advance(run, scene.time.end, output_dt=scene.time.output_every, on_output=on_output,
            progress=progress, on_step=chain(on_step, from_env()),  # (a paired benchmark's turns)
            next_output=saved.get("next_output"))
    text = summary(run)
    if "s" in first:
        text += (f"\nfirst step  {first['s']:.2f} s (compiling or loading the numba cache, "
                 f"{first.get('wait_s', 0.0):.2f} s of it waiting for the other services' "
                 f"first), not in the stepping time")
    if len(seen) == 2:
        text += "\n" + monitor_line(seen[0], seen[1])
    if links and run.step > 1:
        text += (f"\nexchange    {1e3 * links[0].wait_s / (run.step - 1):.3f} ms per step "
                 f"waiting for the body state ({100 * links[0].wait_s / max(run.wall_s, 1e-9):.1f} % of stepping)")
    asked, sent, dropped = frames.close()  # every queued frame out before the end is told
    if dropped:
        text += (f"\nframes      {dropped + dropped0} of {asked + frames0} particle frames dropped "
                 f"(the log could not keep up){': ' + frames.error if frames.error else ''}")
    report(run, done=True, message=text)
    # stay until the launcher says stop, so the recorder has everything
    part.stopped.wait(30.0)
