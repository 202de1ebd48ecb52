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
    """

    def __init__(self, label: str, stream: TextIO | None = None, delay: float = 1.0) -> None:
        self.label = label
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
        self.stream.write(f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] {100 * fraction:5.1f} %")
        self.stream.flush()
        self._shown = True

    def close(self) -> None:
        """End the bar's line if it was drawn."""
        if self._shown:
            self.stream.write("\n")
            self.stream.flush()
