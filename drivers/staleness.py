"""Link health shared by the drivers: a link is alive while packets keep arriving.

:class:`StalenessWatchdog` tells a dead link from a live one by the age of the last packet
(telemetry of a Crazyflie, any message of a MAVLink vehicle). Pure: the clock is injected.
"""

from __future__ import annotations

import math
from collections.abc import Callable


class StalenessWatchdog:
    """Tells whether packets still arrive: stale once none came for more than ``timeout_s``.

    Args:
        timeout_s: the longest silence of a live link (s).
        clock: monotonic time source (s); injectable for tests.
    """

    def __init__(self, timeout_s: float, clock: Callable[[], float]) -> None:
        if not timeout_s > 0:
            raise ValueError(f"timeout must be positive, got {timeout_s}")
        self.timeout_s = timeout_s
        self._clock = clock
        self._last_s: float | None = None

    def arm(self) -> None:
        """Start watching now, as if a packet had just arrived."""
        self._last_s = self._clock()

    def feed(self) -> None:
        """A packet arrived."""
        self._last_s = self._clock()

    def age_s(self) -> float:
        """Time since the last packet (s); nan before :meth:`arm`."""
        last = self._last_s
        return math.nan if last is None else self._clock() - last

    def stale(self) -> bool:
        """True once armed and silent for longer than the timeout."""
        last = self._last_s
        return last is not None and self._clock() - last > self.timeout_s
