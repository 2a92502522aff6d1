"""Progress on stderr for long verbs (``map``, ``bench``): a bar redrawn in place on a
terminal; in a log (stderr not a terminal) a line per step, at most one per ``every``
of the total otherwise, so a CI log stays short and never holds a line of carriage returns."""
from __future__ import annotations

import sys
import time

__all__ = ["ProgressBar", "time_left"]


def time_left(remaining, done, elapsed, prior=0.0):
    """Seconds left: ``remaining`` work times the observed pace, elapsed ÷ ``done``, with both
    shrunk by ``prior`` (work measured in declared seconds: the pace starts at 1 and one cheap
    early step cannot swing the estimate by 10×; ``prior`` = 0: the plain rate)."""
    if done + prior <= 0:
        return float("nan")
    return remaining * (elapsed + prior) / (done + prior)


class ProgressBar:
    """``update(done, note, step)`` after each piece of work; ``done`` and ``total`` in any unit
    (points, or declared seconds with ``prior`` > 0, see :func:`time_left`); ``start``: work
    already done before this run (a resumed map), left out of the pace."""

    def __init__(self, label, total, unit="", stream=None, every=0.1, start=0.0, prior=0.0, width=30):
        self.label, self.total, self.unit, self.every = label, float(total), unit, every
        self.start, self.prior, self.width = float(start), prior, width
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.t0 = time.perf_counter()
        self._shown, self._drawn, self._step = -1, False, None

    def line(self, done, note=""):
        frac = min(1.0, done / self.total) if self.total > 0 else 1.0
        left = time_left(self.total - done, done - self.start, time.perf_counter() - self.t0, self.prior)
        amount = f"{done:.0f}/{self.total:.0f} {self.unit}" if self.unit else f"{100 * frac:3.0f} %"
        tail = "" if left != left else f", about {left:.0f} s left"
        return (f"[{self.label}] [{'#' * int(self.width * frac):<{self.width}}] {amount}"
                + (f", {note}" if note else "") + tail)

    def update(self, done, note="", step=None):
        """Redraw (a terminal) or, in a log, print a line when ``step`` (a label of the current
        step) changes or another ``every`` of the total is done."""
        line = self.line(done, note)
        if self.tty:
            print("\r" + line + "\033[K", end="", file=self.stream, flush=True)
            self._drawn = True
            return
        part = int(done / self.total / self.every) if self.total > 0 and self.every > 0 else 0
        if part > self._shown or (step is not None and step != self._step):
            self._shown, self._step = max(part, self._shown), step
            print(line, file=self.stream, flush=True)

    def close(self):
        """End the redrawn line (a terminal)."""
        if self._drawn:
            print(file=self.stream, flush=True)
            self._drawn = False
