"""Draw a live frame only once the browsers have applied the last one; how old it was.

Why: viser sends every update and a browser applies all it has received before each picture.
A browser drawing WebGL in software on a loaded machine draws a picture in a second or more,
and at 30 frames a second its queue of updates only grows: the page showed the flight
seconds late (``python tools/dashboard_lag.py`` measured 4–10 s). So each drawn frame ends
with a request every browser answers once it has applied the frame (viser's localStorage
read, answered in order with the scene's updates); the next frame is drawn only when every
browser has answered. Reports that come in meanwhile are dropped — the next frame draws the
latest. A browser that has not answered within :data:`ACK_TIMEOUT_S` is no longer waited for
(it gets frames as they come), so a stuck tab does not freeze the operator's page.

The age shown to each browser is the time from the tick's report to that browser's answer:
how far behind the flight the picture it applied was.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

ACK_TIMEOUT_S = 1.0
"""How long the dashboard waits for a browser to apply a frame before drawing without it."""


@dataclass(frozen=True, slots=True)
class Applied:
    """A browser applied a frame: which browser, and how old the frame was then (s)."""

    client_id: int
    age_s: float


class FramePacer:
    """Which browsers still owe an answer for the frame in flight (thread-safe: answers come
    on viser's threads, the drawing thread asks).
    """

    def __init__(self, timeout_s: float = ACK_TIMEOUT_S) -> None:
        self._timeout_s = timeout_s
        self._lock = threading.Lock()
        self._frame = -1
        self._sent_at = 0.0
        self._reported_at = 0.0
        self._waiting: set[int] = set()

    def ready(self, now: float) -> bool:
        """Whether the next frame may be drawn: every browser answered, or timed out."""
        with self._lock:
            return not self._waiting or now - self._sent_at >= self._timeout_s

    def sent(self, frame: int, clients: set[int], now: float, reported_at: float) -> None:
        """Frame number ``frame`` (of a report made at ``reported_at``) went to ``clients``."""
        with self._lock:
            self._frame = frame
            self._sent_at = now
            self._reported_at = reported_at
            self._waiting = set(clients)

    def answered(self, client_id: int, frame: int, now: float) -> Applied | None:
        """A browser's answer for ``frame``; what it applied, or None for a stale answer."""
        with self._lock:
            if frame != self._frame or client_id not in self._waiting:
                return None
            self._waiting.discard(client_id)
            return Applied(client_id, now - self._reported_at)

    def gone(self, client_id: int) -> None:
        """A browser left: it owes nothing."""
        with self._lock:
            self._waiting.discard(client_id)


def drawn_behind(age_s: float) -> str:
    """The words shown to a browser for the age of what it draws."""
    return f"drawn {age_s:.2f} s behind the flight"
