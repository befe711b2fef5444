"""The progress line of long runs (tqdm): sim time against the end time, step, elapsed time and
the ETA. On a terminal it redraws in place; into a log file or a pipe it writes one plain line
every 10 s (no carriage returns in logs)."""
import sys

from tqdm import tqdm


class _Lines:
    """A stream for tqdm that turns its in-place redraws into whole lines."""

    def __init__(self, stream):
        self.stream = stream

    def write(self, s: str) -> None:
        for line in s.replace("\r", "\n").split("\n"):
            if line.strip():
                self.stream.write(line.rstrip() + "\n")

    def flush(self) -> None:
        self.stream.flush()


class Progress:
    """Call with anything that has `.t` (sim time [s]) and `.step`; `done()` closes the line."""

    def __init__(self, t_end: float, stream=None, label: str = ""):
        self.t_end = t_end
        stream = sys.stderr if stream is None else stream  # at call time: tests swap stderr
        tty = hasattr(stream, "isatty") and stream.isatty()
        self.bar = tqdm(total=t_end, file=stream if tty else _Lines(stream),
                        desc=label.strip() or None, mininterval=0.2 if tty else 10.0,
                        maxinterval=10.0 if tty else 1e9, dynamic_ncols=tty, ascii=not tty,
                        bar_format="{desc}{percentage:3.0f}%|{bar:30}| t = {n:.4f}/{total:g} s"
                                   "{postfix} [{elapsed}<{remaining}]")

    def __call__(self, run) -> None:
        self.bar.set_postfix_str(f"step {run.step}", refresh=False)
        self.bar.update(min(run.t, self.t_end) - self.bar.n)

    def done(self) -> None:
        self.bar.close()
