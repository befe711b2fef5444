"""Process entry point of a service: python -m services.cosim.worker COMPONENT CONFIG_JSON, or
COMPONENT - to read the config from stdin (how the launcher starts them: the config holds the
service's credentials, which must not show on the command line)."""
import ctypes
import json
import os
import signal
import sys

COMPONENTS = ("sph", "body", "rotor", "recorder")


def die_with_parent(parent_pid) -> None:
    """SIGKILL this process when the launcher dies (Linux PR_SET_PDEATHSIG), so a crashed or
    killed launcher leaves no orphan; exit at once if it is already gone."""
    if parent_pid is None:
        return
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent_pid:
        sys.exit(5)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2 or argv[0] not in COMPONENTS:
        print(f"usage: python -m services.cosim.worker {{{'|'.join(COMPONENTS)}}} CONFIG_JSON",
              file=sys.stderr)
        return 2
    config = json.loads(sys.stdin.read() if argv[1] == "-" else argv[1])
    config["component"] = argv[0]
    die_with_parent(config.get("parent_pid"))
    if os.environ.get("DITCH_DUMP_STACKS_AFTER"):  # hang diagnosis: stacks to the service log
        import faulthandler
        faulthandler.dump_traceback_later(float(os.environ["DITCH_DUMP_STACKS_AFTER"]), repeat=True)
    if argv[0] == "sph":
        from .sph import main as run
    elif argv[0] == "body":
        from .body import main as run
    elif argv[0] == "rotor":
        from .rotor import main as run
    else:
        from .recorder import main as run
    prof_dir = os.environ.get("DITCH_PROFILE")
    if not prof_dir:
        return run(config)
    import cProfile  # where a service's Python time goes: DIR/COMPONENT.prof (pstats)
    prof = cProfile.Profile()
    try:
        return prof.runcall(run, config)
    finally:  # the main thread's Python (Zenoh's and the frame queue's threads are not in it)
        try:
            os.makedirs(prof_dir, exist_ok=True)
            prof.dump_stats(os.path.join(prof_dir, f"{argv[0]}.prof"))
        except OSError as e:  # a profile we cannot write must not change the exit code
            print(f"{argv[0]}: DITCH_PROFILE: cannot write {prof_dir}: {e}", file=sys.stderr)


if __name__ == "__main__":
    code = main()
    # Out without the interpreter's teardown: by now the sessions are closed, the log and any
    # checkpoint written and closed, the threads done; what is left is freeing numba's LLVM,
    # OpenMP's and Zenoh's runtimes, 0.5 s of the SPH's exit (the whole stop of every run waited
    # on it). What the interpreter's exit does first still happens: the threads that are not
    # daemons joined (a plugin's), the at-exit work (weakref finalizers, a rotor plugin's own
    # handlers: tests/test_rotor.py), then the streams the launcher keeps as the service's log,
    # Python's and C's (an FMU's printf).
    import atexit
    import threading
    for t in threading.enumerate():
        if t is not threading.main_thread() and not t.daemon:
            t.join()
    atexit._run_exitfuncs()
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass
    os._exit(code)
