"""Falling behind real time, said while flying: the share of mocap frames the loop missed.

A frame is *missed* when its tick could not run before the next frame was due (the station
was still busy, or a real mocap source skipped it); the mocap source counts them, the
station reads the count once a tick. A flight may miss a frame now and then; one that misses
many flies on stale estimates, and the operator must know it then, not in the summary.
"""

from __future__ import annotations

from collections import deque

WINDOW_TICKS = 240
"""Ticks the share is taken over: 2 s at 120 Hz."""
WARN_SHARE = 0.05
"""Share of the window's frames missed from which the operator is warned."""
CLEAR_SHARE = 0.01
"""Share under which the warning is cleared (lower than the warning: no flapping)."""


class MissedFramesWatch:
    """Watches the frames missed tick by tick; says when the loop falls behind and catches up.

    The share over the window is missed frames per tick (at most 1), as in the summary.
    Memory: one count per tick of the window.
    """

    __slots__ = ("_missed", "_sum", "behind")

    def __init__(self) -> None:
        self._missed: deque[int] = deque(maxlen=WINDOW_TICKS)
        self._sum = 0
        self.behind = False
        """Whether the last word was that the loop falls behind."""

    @property
    def share(self) -> float:
        """Share of the window's frames missed (0 with nothing seen)."""
        ticks = len(self._missed)
        return min(self._sum / ticks, 1.0) if ticks else 0.0

    def update(self, missed: int) -> str | None:
        """Fold in one tick's missed frames; the words to tell the operator on a change."""
        if len(self._missed) == self._missed.maxlen:
            self._sum -= self._missed[0]
        self._missed.append(missed)
        self._sum += missed
        share = self.share
        window_s = WINDOW_TICKS / 120
        if not self.behind and share >= WARN_SHARE and len(self._missed) == WINDOW_TICKS:
            self.behind = True
            return (
                f"falling behind real time: {100 * share:.0f} % of the frames of the last "
                f"{window_s:.0f} s missed (the loop acts on late frames)"
            )
        if self.behind and share < CLEAR_SHARE:
            self.behind = False
            return f"keeping up again: {100 * share:.1f} % of the frames missed"
        return None
