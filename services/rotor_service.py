"""The rotor lift service: for each body state k, the rotor wrench of step k."""
import schemas

from .participant import serve, service_deadline
from .scene import load_scene
from .simulate import rigid_body_of, rotor_of


def main(config: dict) -> int:
    return serve(config, _work)


def _work(part) -> None:
    config = part.config
    scene = load_scene(config["scene"], config.get("overrides") or {})
    body, _ = rigid_body_of(scene.bodies[0], scene.dim)
    wrench = rotor_of(scene, body)
    pub = part.publisher("loads")
    states = part.inbox("body", "state")
    surfaces = part.inbox("sph", "surface")
    part.announce()
    part.wait_start(config.get("start_timeout_s", 120.0))
    deadline = service_deadline(config)
    first = config.get("first_step_timeout_s", 300.0)
    k = 0
    while True:
        s = states.take(k, first if k == 0 else deadline)
        level = surfaces.take(k, first if k == 0 else deadline).level
        f, m = wrench(s.sim_time, s, level)
        pub.put(schemas.encode(schemas.Loads(step=k, sim_time=s.sim_time, force=schemas.vec3(f),
                                             moment=schemas.vec3(m), source="rotor")))
        k += 1
