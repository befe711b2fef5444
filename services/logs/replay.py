"""`ditch replay`: republish a run log on Zenoh (like `ros2 bag play`), or re-run a rotor model
open-loop against the recorded body states and write a new log beside the recorded one."""
import dataclasses
import sys
import time
from pathlib import Path

import schemas

from ..assemble.bodies import rigid_body_of
from ..assemble.rotor import rotor_of
from ..cosim import keys, transport
from ..cosim.recorder import McapLog
from ..scene import RotorConfig
from .read import LogError, by_topic, metadata, records, scene_of


def _new_key(topic: str, run_id: str) -> str:
    parts = topic.split("/")
    if len(parts) == 4 and parts[0] == keys.PREFIX:
        parts[1] = run_id
    return "/".join(parts)


def republish(path, rate=1.0, start=0.0, loop=False, topics=None, connect="", run_id=None,
              stream=None, max_loops=None) -> dict:
    """Publish the log's messages on ditch/<run_id>/... paced by their log_time / rate (rate <= 0:
    as fast as possible), from `start` seconds into the log. connect: a Zenoh endpoint (router or
    peer) to publish to; without it the replay listens on a free loopback port and says which.
    Returns {"run_id", "published", "loops"}."""
    stream = sys.stderr if stream is None else stream
    recs, _ = records(path, topics)
    if not recs:
        raise LogError(f"{path}: no messages" + (f" on topics matching {topics}" if topics else ""))
    t_first = min(r.log_time for r in recs)
    recs = [r for r in recs if r.log_time - t_first >= start * 1e9]
    recs.sort(key=lambda r: (r.log_time, r.sequence))
    run_id = run_id or ("replay" + str(int(time.time() * 1000) % 10**8))
    if connect:
        conf = transport.config(connect=[connect], mode="client")
    else:
        port = transport.free_port()
        conf = transport.config(listen=[transport.endpoint(port)], mode="router")
        print(f"replay: publishing as run {run_id} on {transport.endpoint(port)}", file=stream)
    published, loops = 0, 0
    import zenoh
    with zenoh.open(conf) as session:
        pubs = {}
        while True:
            t0_wall = time.perf_counter()
            t0_log = recs[0].log_time
            for r in recs:
                if rate > 0:
                    delay = (r.log_time - t0_log) * 1e-9 / rate - (time.perf_counter() - t0_wall)
                    if delay > 0:
                        time.sleep(delay)
                k = _new_key(r.topic, run_id)
                if k not in pubs:
                    bulk = r.topic.endswith(("/particles", "/frame"))
                    pubs[k] = (keys.bulk_publisher if bulk else keys.step_publisher)(session, k)
                # the step travels with Foxglove messages as an attachment (cosim/keys.py)
                pubs[k].put(r.data, attachment=keys.step_attachment(r.sequence))
                published += 1
            loops += 1
            if not loop or (max_loops is not None and loops >= max_loops):
                break
        time.sleep(0.2)  # let the last messages leave before the session closes
    return {"run_id": run_id, "published": published, "loops": loops}


def replay_rotor(path, model: str, params: dict, out, hub=None) -> dict:
    """Re-run rotor `model` against every recorded body state; write `out` with all recorded
    messages plus the new loads on ditch/<run>/replay_rotor/loads. Returns a summary."""
    scene = scene_of(path)
    if not scene.bodies:
        raise LogError(f"{path}: the recorded scene has no body; a rotor needs one")
    old = scene.rotor
    if model.startswith("fmu:"):  # the recorded scene holds the FMU's absolute path
        model = "fmu:" + str(Path(model[4:]).expanduser().resolve())
    if not params and old is not None and old.model == model:
        params = old.param_dict  # the recorded model again: with its recorded parameters
    cfg = RotorConfig(model=model, params=tuple(sorted(params.items())),
                      hub=tuple(hub) if hub is not None else (old.hub if old else (0.0, 0.0, 0.0)))
    scene = dataclasses.replace(scene, rotor=cfg)
    dropped = False
    if scene.controller is not None:  # the recorded controller flies the new model if it can
        from rotor import make_model
        if not getattr(make_model(model, params), "accepts_controls", False):
            scene, dropped = dataclasses.replace(scene, controller=None), True
    body, _ = rigid_body_of(scene.bodies[0], scene.dim)
    wrench = rotor_of(scene, body)
    recs, complete = records(path)
    # the water level each step's rotor saw, as recorded (absent: the still-water level)
    levels = {r.msg.step: r.msg.level for r in by_topic(recs, "/sph/surface")}
    # the water's force of each step (the contact watch reads the step before's)
    fluid = {r.msg.step: schemas.as_array(r.msg.force) for r in by_topic(recs, "/sph/loads")}
    meta = metadata(path) | {"replay_of": str(path), "replay_rotor_model": model,
                             "replay_rotor_params": repr(params)}
    log = McapLog(out, meta)
    new = []
    run_id = None
    for r in recs:
        cls = keys.message_class(r.topic)
        if cls is None:
            continue
        log.write(r.topic, r.data, r.log_time, r.sequence, cls)
        if r.topic.endswith("/body/state"):
            run_id = r.topic.split("/")[1]
            s = r.msg
            f, m = wrench(s.sim_time, s, levels.get(s.step), fluid.get(s.step - 1))
            msg = schemas.Loads(step=s.step, sim_time=s.sim_time, force=schemas.vec3(f),
                                moment=schemas.vec3(m), source=f"replay-rotor:{model}")
            log.write(keys.key(run_id, "replay_rotor", "loads"), schemas.encode(msg), r.log_time,
                      s.step, schemas.Loads)
            new.append(msg)
    log.close()
    recorded = by_topic(recs, "/rotor/loads")
    same = None
    if recorded:
        n = min(len(recorded), len(new))
        def triple(v):
            return (v.x, v.y, v.z)
        same = all(triple(recorded[i].msg.force) == triple(new[i].force)
                   and triple(recorded[i].msg.moment) == triple(new[i].moment) for i in range(n))
    return {"out": str(out), "steps": len(new), "recorded_rotor_loads": len(recorded),
            "identical_to_recorded": same, "complete_input": complete,
            "controller_dropped": dropped}
