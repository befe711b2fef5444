"""The rotor lift service: for each body state k, the rotor wrench of step k."""
import schemas

from .participant import serve
from ..assemble.bodies import rigid_body_of
from ..assemble.rotor import rotor_of


def main(config: dict) -> int:
    return serve(config, _work)


def _work(part) -> None:
    scene = part.scene()
    body, _ = rigid_body_of(scene.bodies[0], scene.dim)
    wrench = rotor_of(scene, body)
    pub = part.publisher("loads")
    states = part.inbox("body", "state")
    surfaces = part.inbox("sph", "surface")
    first, deadline = part.begin()
    k = 0
    while True:
        s = states.take(k, first if k == 0 else deadline)
        level = surfaces.take(k, first if k == 0 else deadline).level
        f, m = wrench(s.sim_time, s, level)
        pub.put(schemas.encode(schemas.Loads(step=k, sim_time=s.sim_time, force=schemas.vec3(f),
                                             moment=schemas.vec3(m), source="rotor")))
        k += 1
