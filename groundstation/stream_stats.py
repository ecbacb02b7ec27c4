"""Streaming statistics in constant memory: what a flight of hours can afford per tick.

The station records every tick (120 Hz, ~430 000 ticks an hour). Keeping the samples would
grow the process by about a megabyte a minute, so the recorder folds each sample into one of
these accumulators as it arrives:

* :class:`ErrorStats` — count, signed mean, mean of the absolute value, RMS and largest
  absolute value of a stream of floats, exactly (running sums; a sum of n samples carries a
  relative rounding error of at most about n × 1.1e-16, i.e. < 1e-9 over a day at 120 Hz).
* :class:`BinnedPercentiles` — percentiles of a stream of non-negative values (tick compute
  times in ms) from a fixed-bin histogram: bins of ``bin_width`` from 0 to ``upper`` plus one
  overflow bin, each holding a count and the sum of its samples. A percentile is
  numpy.percentile's (linear interpolation between order statistics), with each order
  statistic read as the mean of the samples in its bin — never further from the true one
  than the bin width, and exact when a bin's samples are equal. An order statistic in the
  overflow bin (a sample of ``upper`` or more) is the mean of the overflow samples: no
  resolution there.
"""

from __future__ import annotations

import math
from array import array

import numpy as np


class ErrorStats:
    """Count, mean, mean |x|, RMS and max |x| of a stream of floats, in O(1) memory.

    The caller feeds only finite values (an absent sample is not added). Each statistic of
    an empty stream is ``None``.
    """

    __slots__ = ("_max_abs", "_sum", "_sum_abs", "_sum_sq", "count")

    def __init__(self) -> None:
        self.count = 0
        """Samples added."""
        self._sum = 0.0
        self._sum_abs = 0.0
        self._sum_sq = 0.0
        self._max_abs = 0.0

    def add(self, value: float) -> None:
        """Fold in one finite sample."""
        magnitude = abs(value)
        self.count += 1
        self._sum += value
        self._sum_abs += magnitude
        self._sum_sq += value * value
        if magnitude > self._max_abs:
            self._max_abs = magnitude

    @property
    def mean(self) -> float | None:
        """Mean of the samples (signed), or ``None`` without samples."""
        return self._sum / self.count if self.count else None

    @property
    def mean_abs(self) -> float | None:
        """Mean of the absolute values, or ``None`` without samples."""
        return self._sum_abs / self.count if self.count else None

    @property
    def rms(self) -> float | None:
        """Root mean square, or ``None`` without samples."""
        return math.sqrt(self._sum_sq / self.count) if self.count else None

    @property
    def max_abs(self) -> float | None:
        """Largest absolute value, or ``None`` without samples."""
        return self._max_abs if self.count else None


class BinnedPercentiles:
    """Percentiles of a stream of non-negative values from a fixed-bin histogram.

    Memory is fixed at construction: ``upper / bin_width + 1`` bins of a 64-bit count and a
    64-bit sum (1.6 MB for the station's 1 µs bins up to 100 ms). Values below 0 count in the
    first bin.

    Args:
        bin_width: width of a bin, in the values' unit; the percentiles' resolution.
        upper: values from here on share the overflow bin.

    Raises:
        ValueError: ``bin_width`` or ``upper`` is not positive and finite, or ``upper`` is
            less than one bin.
    """

    __slots__ = (
        "_counts",
        "_inverse_width",
        "_maximum",
        "_overflow",
        "_sums",
        "bin_width",
        "count",
        "upper",
    )

    def __init__(self, bin_width: float, upper: float) -> None:
        if not (math.isfinite(bin_width) and math.isfinite(upper) and 0.0 < bin_width <= upper):
            raise ValueError(f"need 0 < bin_width <= upper, got {bin_width!r}, {upper!r}")
        self.bin_width = float(bin_width)
        """Width of a bin (the values' unit)."""
        self.upper = float(upper)
        """Start of the overflow bin (the values' unit)."""
        self._overflow = round(upper / bin_width)
        self._inverse_width = 1.0 / self.bin_width
        self._counts = array("q", bytes(8 * (self._overflow + 1)))
        self._sums = array("d", bytes(8 * (self._overflow + 1)))
        self.count = 0
        """Samples added."""
        self._maximum = -math.inf

    def add(self, value: float) -> None:
        """Fold in one sample.

        Raises:
            ValueError: ``value`` is not finite.
        """
        if not math.isfinite(value):
            raise ValueError(f"a percentile sample must be finite, got {value!r}")
        index = min(max(int(value * self._inverse_width), 0), self._overflow)
        self._counts[index] += 1
        self._sums[index] += value
        self.count += 1
        if value > self._maximum:
            self._maximum = value

    def percentile(self, q: float) -> float | None:
        """The ``q``-th percentile (0–100), as numpy.percentile's default, or ``None`` if empty.

        Raises:
            ValueError: ``q`` is outside [0, 100].
        """
        return self.percentiles((q,))[0]

    def percentiles(self, qs: tuple[float, ...]) -> tuple[float | None, ...]:
        """Several percentiles (0–100) at once; ``None`` each when empty.

        Raises:
            ValueError: a ``q`` is outside [0, 100].
        """
        if any(not 0.0 <= q <= 100.0 for q in qs):
            raise ValueError(f"percentiles must be within [0, 100], got {qs!r}")
        if not self.count:
            return tuple(None for _ in qs)
        counts = np.frombuffer(self._counts, dtype=np.int64)
        sums = np.frombuffer(self._sums, dtype=np.float64)
        ends = np.cumsum(counts)  # ends[b]: samples in bins 0..b

        def order_statistic(k: int) -> float:
            """The k-th smallest sample (0-based), as the mean of its bin."""
            index = int(np.searchsorted(ends, k, side="right"))
            return float(sums[index] / counts[index])

        results = []
        for q in qs:
            rank = q / 100.0 * (self.count - 1)
            below = math.floor(rank)
            low = order_statistic(below)
            high = order_statistic(min(below + 1, self.count - 1))
            results.append(low + (rank - below) * (high - low))
        return tuple(results)

    @property
    def maximum(self) -> float | None:
        """The largest sample, exactly, or ``None`` if empty."""
        return self._maximum if self.count else None
