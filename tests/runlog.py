"""What the tests read from `ditch run`'s summary."""
import pytest


def half_weight_fall_log(stdout: str) -> str:
    """Check that the body of a cube-drop-2d run carried half its weight from the start (its
    fall above the water is at g/2) and return the run's log path."""
    line = next(l for l in stdout.splitlines() if l.startswith("body "))
    t = float(line.split("t = ")[1].split(" s")[0])
    z = float(line.split("x = [")[1].split("]")[0].split(",")[2])
    assert z == pytest.approx(2.25 - 0.25 * 9.81 * t * t, abs=1e-4)
    return next(l for l in stdout.splitlines() if l.startswith("log ")).split()[1]
