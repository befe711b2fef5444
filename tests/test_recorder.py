"""The recorder process under a flood: every message in the log, in order, and its flushes go on
while messages keep coming (the launcher commits checkpoints by them)."""
import json
import subprocess
import sys
import time

import zenoh

import schemas
from services.cosim import keys, transport
from services.cosim.logfile import scan_log


def test_recorder_keeps_everything_and_flushes_through_a_flood(tmp_path):
    where = transport.endpoint(transport.free_port())
    router = zenoh.open(transport.config(listen=[where], mode="router"))
    me = zenoh.open(transport.config(router=where))
    run = "rflood"
    flushed = []
    sub = me.declare_subscriber(keys.key(run, "recorder", "flushed"),
                                lambda s: flushed.append((time.monotonic(), schemas.decode(
                                    schemas.Progress, bytes(s.payload.to_bytes())).step)))
    alive = me.liveliness().declare_subscriber(keys.liveliness_key(run, "recorder"), history=True,
                                               handler=zenoh.handlers.FifoChannel(4))
    log = tmp_path / "run.mcap"
    cfg = {"run_id": run, "connect": where, "log": str(log), "epoch_ns": 0}
    proc = subprocess.Popen([sys.executable, "-P", "-m", "services.cosim.worker", "recorder", "-"],
                            stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdin.write(json.dumps(cfg).encode())
    proc.stdin.close()
    try:
        assert alive.recv() is not None  # its subscriptions are declared before its token
        pub = keys.step_publisher(me, keys.key(run, "sph", "loads"))
        n, t0 = 0, time.monotonic()
        while time.monotonic() - t0 < 4.0:  # as fast as this process can publish, for 4 s
            pub.put(schemas.encode(schemas.Loads(step=n, sim_time=1e-4 * n, dt=1e-4)))
            n += 1
        t_end = time.monotonic()
        keys.step_publisher(me, keys.key(run, "launcher", "control")).put(
            schemas.encode(schemas.RunControl(command="stop", reason="test", run_id=run)))
        assert proc.wait(timeout=30) == 0, proc.stderr.read().decode()[-2000:]
    finally:
        if proc.poll() is None:
            proc.kill()
        sub.undeclare()
        alive.undeclare()
        me.close()
        router.close()
    scan = scan_log(log)
    assert scan.complete, scan.lost
    records = scan.records
    steps = [r.sequence for r in records if r.topic.endswith("/sph/loads")]
    assert n > 1000 and steps == list(range(n))
    # flushes kept coming during the flood (about one a second), not only after it
    during = [step for t, step in flushed if t < t_end]
    assert len(during) >= 2, flushed
    assert not any(r.topic.endswith("/recorder/flushed") for r in records)


def test_a_log_the_recorder_cannot_open_is_one_line_not_a_traceback(tmp_path):
    """A log path it cannot write: the recorder says so in one line naming the file and exits 1
    before it declares itself alive (the launcher then names it as the service that failed)."""
    where = transport.endpoint(transport.free_port())
    router = zenoh.open(transport.config(listen=[where], mode="router"))
    log = tmp_path / "missing-dir" / "run.mcap"
    cfg = {"run_id": "rbad", "connect": where, "log": str(log), "epoch_ns": 0}
    try:
        r = subprocess.run([sys.executable, "-P", "-m", "services.cosim.worker", "recorder", "-"],
                           input=json.dumps(cfg).encode(), capture_output=True, timeout=60)
    finally:
        router.close()
    err = r.stderr.decode()
    assert r.returncode == 1, err
    assert "recorder: FileNotFoundError" in err and str(log) in err and "Traceback" not in err
