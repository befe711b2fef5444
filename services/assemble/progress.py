"""The progress line of long runs (tqdm): sim time against the end time, steps/s and the ETA.
On a terminal it redraws in place; into a log file it writes a line every 10 s."""
import sys

from tqdm import tqdm


class Progress:
    """Call with anything that has `.t` (sim time [s]) and `.step`; `done()` closes the line."""

    def __init__(self, t_end: float, stream=sys.stderr, label: str = ""):
        self.t_end = t_end
        tty = hasattr(stream, "isatty") and stream.isatty()
        self.bar = tqdm(total=t_end, file=stream, desc=label.strip() or None, unit="s sim",
                        mininterval=0.2 if tty else 10.0, maxinterval=10.0 if tty else 1e9,
                        bar_format="{desc}{percentage:3.0f}%|{bar:30}| t = {n:.4f}/{total:g} s "
                                   "{postfix} [{elapsed}<{remaining}]",
                        dynamic_ncols=tty, ascii=not tty)

    def __call__(self, run) -> None:
        self.bar.set_postfix_str(f"step {run.step}", refresh=False)
        self.bar.update(min(run.t, self.t_end) - self.bar.n)

    def done(self) -> None:
        self.bar.close()
