"""Taking turns with another run, for benchmarks/cosim_overhead.py --paired: two runs of one
scene (over the stack, and in one process) step in alternate windows of STEP_WINDOW steps, one
waiting while the other steps, and each writes the wall time of its windows to a file. Window i
of the one and window i of the other are then seconds apart on the same machine, so
their ratio holds where this machine's speed drifts up to 2x between runs and within them.
(The waiting one is not quite idle: a stack's recorder and router finish their work of the last
window during the other's turn, which biases the stack's overhead read low by part of it.)

Set by the environment (a benchmark aid: nothing else reads it):
    DITCH_BENCH_BATON=<folder>,<a|b>
<folder> holds the FIFOs a2b and b2a (made by the benchmark); "a" steps first. A run writes the
seconds of each of its windows, one per line, to <folder>/<role>.windows. When the other run
ends (its end of a FIFO closes), the one left goes on alone.
"""
import os

from sph_engine.solver import STEP_WINDOW

ENV = "DITCH_BENCH_BATON"


class Baton:
    def __init__(self, folder: str, role: str):
        if role not in ("a", "b"):
            raise ValueError(f"{ENV}: role must be a or b, got {role!r}")
        self.folder, self.role = folder, role
        self.out = self.inp = None
        self.windows = 0
        self.alone = False
        self.log = open(os.path.join(folder, f"{role}.windows"), "w")

    def _open(self):
        # both open a2b first, so neither waits on the other's second open
        if self.role == "a":
            self.out = open(os.path.join(self.folder, "a2b"), "wb", buffering=0)
            self.inp = open(os.path.join(self.folder, "b2a"), "rb", buffering=0)
        else:
            self.inp = open(os.path.join(self.folder, "a2b"), "rb", buffering=0)
            self.out = open(os.path.join(self.folder, "b2a"), "wb", buffering=0)

    def _wait(self):
        if self.inp.read(1) == b"":  # the other run has ended
            self.alone = True

    def __call__(self, run) -> None:
        """on_step: at the end of each window, write its time down, hand over and wait for
        the turn to come back."""
        if self.log.closed:
            return
        if self.out is None:  # the first call: "b" waits for "a"'s first window
            self._open()
            if self.role == "b":
                self._wait()
            return
        if len(run.step_windows) == self.windows:
            return
        self.windows = len(run.step_windows)
        self.log.write(f"{run.step_windows[-1]!r}\n")
        self.log.flush()
        if self.alone:
            return
        try:
            self.out.write(b"x")
        except BrokenPipeError:
            self.alone = True
            return
        self._wait()

    def close(self) -> None:
        """Stop taking turns (a process's exit does the same): the other run goes on alone."""
        self.alone = True
        for f in (self.out, self.inp, self.log):
            if f is not None:
                try:
                    f.close()
                except BrokenPipeError:  # the other end has gone already
                    pass


def from_env():
    """The Baton the environment asks for, or None."""
    spec = os.environ.get(ENV, "")
    if not spec:
        return None
    folder, _, role = spec.rpartition(",")
    return Baton(folder, role)


def chain(*hooks):
    """One on_step of several (None ones left out), called in order."""
    hooks = [h for h in hooks if h is not None]
    if not hooks:
        return None
    if len(hooks) == 1:
        return hooks[0]

    def on_step(run):
        for h in hooks:
            h(run)
    return on_step


__all__ = ["Baton", "from_env", "chain", "STEP_WINDOW"]
