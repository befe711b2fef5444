"""Issue 15, defect 4 re-tried: during a live run, a stranger who has the router's endpoint and
the run id (router.json in the run folder says both) tries to end the run with a forged
Progress(done), abort it with a forged launcher control, and put forged Monitors (leaked = 999)
and Accelerometers (1e6 m/s^2) into its log, joining as a Zenoh client and as a peer.

    .venv/bin/python benchmarks/forge_check.py [--tls]
"""
import json
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import zenoh  # noqa: E402

import schemas  # noqa: E402
from services.cosim import keys, transport  # noqa: E402
from services.cosim.launcher import launch  # noqa: E402
from services.logs.read import records  # noqa: E402

FORGERIES = {
    ("sph", "progress"): schemas.Progress(done=True, message="forged end"),
    ("launcher", "control"): schemas.RunControl(command="abort", reason="forged"),
    ("sph", "monitors"): schemas.Monitors(step=5, leaked=999),
    ("body", "accelerometers"): schemas.Accelerometers(
        step=5, names=["cg"], acceleration=[schemas.vec3([1e6, 0.0, 0.0])]),
}


def main(argv=None) -> int:
    tls = "--tls" in (argv if argv is not None else sys.argv[1:])
    out = Path(tempfile.mkdtemp(prefix="ditch-forge-"))
    box = {}
    th = threading.Thread(target=lambda: box.update(res=launch(
        "cube-drop-2d", {"time.end": 0.3}, out_dir=str(out), quiet=True, tls=tls)))
    th.start()
    while not list(out.glob("*/router.json")):
        time.sleep(0.1)
    info = json.loads(next(out.glob("*/router.json")).read_text())
    run_id = info["run_id"]
    print(f"endpoint {info['endpoint']}, run {run_id}, authenticated {info['authenticated']}, "
          f"tls {info['tls']}")
    for mode in ("client", "peer"):
        c = transport.config(connect=[info["endpoint"]], mode=mode)
        c.insert_json5("connect/timeout_ms", "3000")
        c.insert_json5("connect/exit_on_failure", "true")
        try:
            s = zenoh.open(c)
        except zenoh.ZError as e:
            print(f"stranger ({mode}): refused: {str(e).split(' at ')[0]}")
            continue
        for (comp, topic), msg in FORGERIES.items():
            s.put(keys.key(run_id, comp, topic), schemas.encode(msg))
        print(f"stranger ({mode}): JOINED and published {len(FORGERIES)} forgeries")
        s.close()
    th.join()
    res = box["res"]
    recs, complete = records(res.log)
    mon = [r.msg for r in recs if r.topic.endswith("/sph/monitors")]
    acc = [r.msg for r in recs if r.topic.endswith("/body/accelerometers")]
    ctl = [r.msg for r in recs if r.topic.endswith("/launcher/control")]
    forged = {"leaked=999": any(m.leaked == 999 for m in mon),
              "1e6 accelerometer": any(abs(a.x) >= 1e6 for m in acc for a in m.acceleration),
              "forged control": any(m.reason == "forged" for m in ctl)}
    print(f"run ok={res.ok}, {res.progress.get('steps')} steps to t = "
          f"{res.progress.get('sim_time', 0):.4f} s, log complete={complete}; forged values in "
          f"the log: {forged}")
    return 0 if res.ok and not any(forged.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
