"""The pre-flight estimator check every driver shares: good samples in a row since a reset.

A vehicle's onboard estimator has *settled* once ``samples`` telemetry samples in a row passed
the driver's test (a Crazyflie: Kalman variances low; a PX4: its position agrees with the
mocap), counting only samples that arrived ``ignore_s`` or more after the last reset (earlier
ones may predate it). Pure: the clock is injected.
"""

from __future__ import annotations

import math
from collections.abc import Callable


class Settling:
    """Counts passing samples in a row since the last :meth:`reset`.

    Args:
        clock: monotonic time source (s).
        samples: consecutive passing samples needed.
        ignore_s: how long samples after a reset are not trusted (s).
    """

    def __init__(self, clock: Callable[[], float], samples: int, ignore_s: float = 0.15) -> None:
        self._clock = clock
        self.samples = samples
        self.ignore_s = ignore_s
        self._reset_s = -math.inf
        self._passed = 0

    def reset(self) -> None:
        """The estimator was (or is about to be) reset: not settled until proven again."""
        self._reset_s = self._clock()
        self._passed = 0

    def feed_result(self, passed: bool) -> None:
        """One sample's verdict (ignored if it came too soon after the reset)."""
        if self._clock() - self._reset_s < self.ignore_s:
            return
        self._passed = self._passed + 1 if passed else 0

    @property
    def settled(self) -> bool:
        """Enough passing samples in a row since the last reset."""
        return self._passed >= self.samples
