"""The rotor lift service: for each body state k, the rotor wrench of step k."""
import sys

import numpy as np

import schemas
from rotor import make_model

from .participant import Aborted, Participant
from .scene import load_scene
from .simulate import rigid_body_of


def main(config: dict) -> int:
    part = Participant(config)
    try:
        scene = load_scene(config["scene"], config.get("overrides") or {})
        body, _ = rigid_body_of(scene.bodies[0], scene.dim)
        g = float(np.linalg.norm(scene.sph.gravity))
        model = make_model(scene.rotor.model, {"fraction": scene.rotor.fraction,
                                               "allow_above_cap": scene.rotor.allow_above_cap,
                                               "weight": body.props.mass * g})
        pub = part.publisher("loads")
        states = part.inbox("body", "state")
        part.announce()
        part.wait_start(config.get("start_timeout_s", 120.0))
        # the launcher judges deadlines; a service waits longer, so the launcher names the
        # service that is late rather than the one left waiting
        deadline = 2.0 * config.get("deadline_s", 10.0) + 5.0
        first = config.get("first_step_timeout_s", 300.0)
        k = 0
        while True:
            s = states.take(k, first if k == 0 else deadline)
            f, m = model.step(s.sim_time, 0.0, s)
            pub.put(schemas.encode(schemas.Loads(step=k, sim_time=s.sim_time, force=schemas.vec3(f),
                                                 moment=schemas.vec3(m), source="rotor")))
            k += 1
    except Aborted:
        return 0 if part.stop_reason.startswith("stop") else 4
    except Exception as e:
        print(f"rotor: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    finally:
        part.close()
