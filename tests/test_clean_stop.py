"""A run stopped by SIGINT or SIGTERM stops every service in order, so the log keeps its footer,
and exits 130 / 143 saying so, with no traceback anywhere and nothing left running; a run whose
log could not be written (a full disk) fails instead of reporting success; the services import
the project, not a same-named file in the user's directory (issue 15, items 2, 3 and 5)."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from services.logs.read import scan

DITCH = [sys.executable, "-m", "services.cli"]


def _start(tmp_path, end="3.0", cwd=None, cmd=DITCH):
    return subprocess.Popen(cmd + ["run", "cube-drop-2d", "--set", f"time.end={end}", "--set",
                                     "sph.dp=0.05", "--out", str(tmp_path / "out")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, cwd=cwd,
                            env=dict(os.environ, PYTHONPATH=str(Path(__file__).parents[1])))


def _wait_for_stepping(tmp_path, timeout=120.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        logs = list((tmp_path / "out").glob("*/run.mcap"))
        if logs and logs[0].stat().st_size > 20_000:
            return logs[0]
        time.sleep(0.2)
    raise AssertionError("the run did not start stepping")


@pytest.mark.parametrize("sig,code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_stops_the_run_cleanly_with_a_complete_log(tmp_path, sig, code):
    p = _start(tmp_path)
    log = _wait_for_stepping(tmp_path)
    if sig == signal.SIGINT:
        os.killpg(p.pid, sig)  # what a Ctrl-C does: the whole foreground group
    else:
        p.send_signal(sig)
    out, err = p.communicate(timeout=60)
    assert p.returncode == code, err
    assert f"stopped by {sig.name}" in err and "log is complete" in err
    assert "Traceback" not in err
    sc = scan(log)
    assert sc.complete and sc.records
    for f in log.parent.glob("*.log"):
        assert "Traceback" not in f.read_text(), f
    pids = (log.parent / "pids.json").read_text()
    import json
    for pid in json.loads(pids).values():
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def test_a_user_file_named_like_our_modules_does_not_replace_them(tmp_path):
    (tmp_path / "rotor.py").write_text("raise ImportError('USER-FILE-IMPORTED rotor.py')\n")
    (tmp_path / "schemas.py").write_text("raise ImportError('USER-FILE-IMPORTED schemas.py')\n")
    # the installed `ditch` (a console script does not put the working directory on sys.path)
    p = _start(tmp_path, end="0.02", cwd=str(tmp_path), cmd=[str(Path(sys.executable).parent / "ditch")])
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    assert "USER-FILE-IMPORTED" not in err


def test_a_full_disk_is_a_failure_with_its_cause(tmp_path):
    tiny = tmp_path / "tiny"
    tiny.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(tiny)],
                             capture_output=True)
    if mounted.returncode != 0:
        pytest.skip("needs a small filesystem (mount tmpfs), not available here")
    try:
        r = subprocess.run(DITCH + ["run", "cube-drop-2d", "--set", "time.end=0.3", "--out", str(tiny)],
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 4, r.stderr
        assert "full" in r.stderr and "Traceback" not in r.stderr
    finally:
        subprocess.run(["umount", str(tiny)], capture_output=True)


def test_a_hung_service_with_the_default_deadline_is_called_hung_not_vanished(tmp_path):
    """With the default 10 s deadline the hung service's Zenoh session (10 s lease) may lapse
    first: that is reported as a hang, naming the service, not as a crash."""
    from test_cosim import _run_and_hurt
    res, elapsed, pids = _run_and_hurt(tmp_path, "body", signal.SIGSTOP, deadline_s=10.0)
    assert not res.ok and res.failed == "body", res.message
    assert "vanished" not in res.message
    assert "deadline" in res.message or "stopped responding" in res.message, res.message
    assert elapsed < 10.0 + 8.0
