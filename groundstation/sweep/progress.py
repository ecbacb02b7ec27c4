"""The sweep's progress bar: flights done, failed, and the time left at the pace so far.

On a terminal the bar is redrawn in place; elsewhere (a CI log, a file) one line is printed
per finished flight. Formatting is pure (:func:`progress_line`); :class:`ProgressBar` only
writes it.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

BAR_WIDTH = 24


def progress_line(done: int, failed: int, total: int, elapsed_s: float, skipped: int = 0) -> str:
    """``[#########.......] 9/16 flights, 2 failed, ETA 1m05s`` (``done`` counts this run's
    flights; ``skipped`` those already in the results, which count as done)."""
    finished = done + skipped
    filled = BAR_WIDTH * finished // total if total else BAR_WIDTH
    bar = "#" * filled + "." * (BAR_WIDTH - filled)
    left = total - finished
    if left == 0:
        eta = "done"
    elif done == 0:
        eta = "ETA --"
    else:
        eta = f"ETA {format_duration(elapsed_s / done * left)}"
    return f"[{bar}] {finished}/{total} flights, {failed} failed, {eta}"


def format_duration(seconds: float) -> str:
    """``65.2`` → ``1m05s``; ``3700`` → ``1h01m``."""
    whole = round(seconds)
    if whole < 60:
        return f"{whole}s"
    minutes, secs = divmod(whole, 60)
    if minutes < 60:
        return f"{minutes}m{secs:02d}s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m"


class ProgressBar:
    """Counts finished flights and shows :func:`progress_line` on ``stream``."""

    def __init__(self, total: int, skipped: int, stream: TextIO | None = None) -> None:
        self._total = total
        self._skipped = skipped
        self._done = 0
        self._failed = 0
        self._stream = stream if stream is not None else sys.stderr
        self._start = time.monotonic()
        self._live = self._stream.isatty()

    def update(self, failed: bool) -> None:
        """One more flight finished (``failed``: it did not succeed)."""
        self._done += 1
        self._failed += failed
        self._show()

    def _show(self) -> None:
        line = progress_line(
            self._done, self._failed, self._total, time.monotonic() - self._start, self._skipped
        )
        if self._live:
            self._stream.write("\r" + line)
        else:
            self._stream.write(line + "\n")
        self._stream.flush()

    def end(self) -> None:
        """Leave the terminal's line to what comes next."""
        if self._live and self._done:
            self._stream.write("\n")
            self._stream.flush()
