"""A terminal progress bar that appears only for runs longer than about a second."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["ProgressBar"]


class ProgressBar:
    """Call with the fraction done (0..1); draws on ``stream`` only if it is a terminal.

    Parameters
    ----------
    label : str
        Text before the bar.
    stream : TextIO
        Where to draw (standard error by default).
    delay : float
        Seconds before the bar first appears, so short runs print nothing [s].
    span : tuple of float, optional
        The simulated interval (start, stop) [s]: the bar then also shows the simulated time,
        the real-time factor and the time left.
    """

    def __init__(self, label: str, stream: TextIO | None = None, delay: float = 1.0,
                 span: tuple[float, float] | None = None) -> None:
        self.label = label
        self.span = span
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = self.stream.isatty()
        self.started = time.monotonic()
        self.delay = delay
        self._last = 0.0
        self._shown = False

    def __call__(self, fraction: float) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self.started < self.delay or (now - self._last < 0.1 and fraction < 1.0):
            return
        self._last = now
        width = 30
        filled = int(width * min(max(fraction, 0.0), 1.0))
        self.stream.write(f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] {100 * fraction:5.1f} %{self._times(fraction, now)}")
        self.stream.flush()
        self._shown = True

    def _times(self, fraction: float, now: float) -> str:
        """`` t = 25.2 of 60 s, 38.1 x real time, 1.1 s left`` for a bar with a span."""
        if self.span is None:
            return ""
        start, stop = self.span
        elapsed = now - self.started
        simulated = fraction * (stop - start)
        factor = f", {simulated / elapsed:.1f} x real time" if elapsed > 0 else ""
        left = f", {_duration(elapsed * (1.0 - fraction) / fraction)} left" if 0.0 < fraction < 1.0 else ""
        return f" t = {start + simulated:.4g} of {stop:.4g} s{factor}{left}   "

    def close(self) -> None:
        """End the bar's line if it was drawn."""
        if self._shown:
            self.stream.write("\n")
            self.stream.flush()


def _duration(seconds: float) -> str:
    """``42 s``, ``3 min 5 s``, ``2 h 10 min``."""
    seconds = round(seconds)
    if seconds < 60:
        return f"{seconds} s"
    if seconds < 3600:
        return f"{seconds // 60} min {seconds % 60} s"
    return f"{seconds // 3600} h {seconds % 3600 // 60} min"


class TaskProgress:
    """Progress of many runs: done of total, elapsed, time left, failures so far.

    Redrawn in place on a terminal (at most ten times a second); when the stream is not a
    terminal (a log file, CI), a plain line at most every ``every`` seconds and at the end,
    so a long sweep shows it is alive without flooding the log. Call it as an executor's
    ``progress``: ``(done, total, result)``; a result with a true ``error`` counts as failed.

    Parameters
    ----------
    label : str
        What the runs are ("sweep", "gain sweep").
    stream : TextIO
        Where to write (standard error by default).
    every : float
        Seconds between plain lines when the stream is not a terminal [s].
    """

    def __init__(self, label: str, stream: TextIO | None = None, every: float = 10.0) -> None:
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.terminal = self.stream.isatty()
        self.every = every
        self.failed = 0
        self._started = self._ended = time.monotonic()
        self._first: float | None = None  # when this map's first run finished
        self._previous = 0
        self._last = float("-inf")

    def __call__(self, done: int, total: int, result=None) -> None:
        now = time.monotonic()
        starting = self._previous == 0  # a map begins (the reproduction maps several times)
        if starting:
            self._started, self.failed, self._first = self._ended, 0, None
        if self._first is None and done >= 1:
            self._first = now
        self._previous = done
        if getattr(result, "error", None):
            self.failed += 1
        finished = done >= total
        if finished:
            self._ended, self._previous = now, 0
        if not (finished or starting) and now - self._last < (0.1 if self.terminal else self.every):
            return
        self._last = now
        elapsed = now - self._started
        # The time left from the pace of finished runs only, once two have finished: the first
        # one's time includes starting workers and whatever ran before this map.
        pace = (now - self._first) / (done - 1) if done >= 2 and self._first is not None else None
        left = "" if finished else f", about {pace * (total - done):.0f} s left" if pace else ", estimating the time left"
        line = f"{self.label}: {done}/{total} runs, {elapsed:.1f} s{left}, {self.failed} failed"
        if self.terminal:
            self.stream.write(f"\r{line}\033[K" + ("\n" if finished else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
