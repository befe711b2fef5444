"""Where a run or a validation record came from: the git commit and the package versions."""
import subprocess
import sys
from pathlib import Path

PACKAGES = ("ditchsim", "numba", "numpy", "eclipse-zenoh", "mcap", "protobuf")


def git_commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, timeout=5).stdout.strip() or "unknown"
    except Exception:
        return "unknown"


def versions() -> dict:
    import importlib.metadata as md
    out = {"python": sys.version.split()[0]}
    for pkg in PACKAGES:
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = "?"
    return out
