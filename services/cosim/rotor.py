"""The rotor lift service: for each body state k, the rotor wrench of step k."""
import schemas

from .participant import serve
from ..assemble.bodies import rigid_body_of
from ..assemble import checkpoint
from ..assemble.rotor import check_rotor_state, restore_rotor, rotor_of, save_rotor


def main(config: dict) -> int:
    return serve(config, _work)


def _work(part) -> None:
    scene = part.scene()
    body, _ = rigid_body_of(scene.bodies[0], scene.dim)
    wrench = rotor_of(scene, body)
    pub = part.publisher("loads")
    flight = wrench.flight
    # the rotor's own state (thrust, speed, controls) when the model or a controller has one
    state_pub = part.publisher("state") if (hasattr(flight.model, "evaluate")
                                            or flight.controller is not None) else None
    states = part.inbox("body", "state")
    surfaces = part.inbox("sph", "surface")
    # the water's force of the step before tells the contact (published before state k exists)
    fluid = part.inbox("sph", "loads") if flight.watches_contact else None
    first, deadline = part.begin()
    run_dir, resume = part.config.get("run_dir"), part.config.get("resume_step")
    k0 = k = resume or 0
    if resume is not None:
        info = checkpoint.load_info(run_dir, resume, "rotor")
        restore_rotor(wrench.model, info["model_state"], scene.rotor.model)
    elif run_dir and scene.checkpoint:  # a memory we could not save should fail now, not later
        check_rotor_state(wrench.model, scene.rotor.model)
    while True:
        s = states.take(k, first if k == k0 else deadline)
        if s.checkpoint and run_dir and k != k0:  # state k begins a checkpointed step
            checkpoint.save_or_warn(run_dir, k, "rotor", {},
                                    {"model_state": save_rotor(wrench.model)})
        level = surfaces.take(k, first if k == k0 else deadline).level
        fl = None
        if fluid is not None and k > k0:
            fl = schemas.as_array(fluid.take(k - 1, deadline).force)
        f, m = wrench(s.sim_time, s, level, fl)
        pub.put(schemas.encode(schemas.Loads(step=k, sim_time=s.sim_time, force=schemas.vec3(f),
                                             moment=schemas.vec3(m), source="rotor")))
        if state_pub is not None:
            state_pub.put(schemas.encode(schemas.RotorState(step=k, sim_time=s.sim_time, **flight.last)))
        k += 1
