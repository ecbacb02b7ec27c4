"""Tests for groundstation.stream_stats: exact running statistics, binned percentiles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from groundstation.stream_stats import BinnedPercentiles, ErrorStats

QS = (0.0, 1.0, 25.0, 50.0, 90.0, 99.0, 99.9, 100.0)


def test_error_stats_match_numpy() -> None:
    values = np.random.default_rng(3).normal(0.01, 0.05, 10_000)
    stats = ErrorStats()
    for value in values:
        stats.add(float(value))

    assert stats.count == values.size
    assert stats.mean == pytest.approx(float(np.mean(values)), rel=1e-12)
    assert stats.mean_abs == pytest.approx(float(np.mean(np.abs(values))), rel=1e-12)
    assert stats.rms == pytest.approx(math.sqrt(float(np.mean(values**2))), rel=1e-12)
    assert stats.max_abs == float(np.max(np.abs(values)))


def test_error_stats_without_samples_are_none() -> None:
    stats = ErrorStats()

    assert (stats.count, stats.mean, stats.mean_abs, stats.rms, stats.max_abs) == (
        0,
        None,
        None,
        None,
        None,
    )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_percentiles_within_the_bin_width_of_numpy(seed: int) -> None:
    # Tick-like compute times (ms): a lognormal body around 0.4 ms and a few slow ticks.
    rng = np.random.default_rng(seed)
    values = np.concatenate([rng.lognormal(math.log(0.4), 0.3, 50_000), rng.uniform(2, 9, 300)])
    rng.shuffle(values)
    histogram = BinnedPercentiles(0.001, 100.0)
    for value in values:
        histogram.add(float(value))

    expected = np.percentile(values, QS)
    for q, got, want in zip(QS, histogram.percentiles(QS), expected, strict=True):
        assert got is not None
        assert abs(got - want) < 0.001, q
    assert histogram.maximum == float(np.max(values))
    assert histogram.count == values.size


def test_percentiles_exact_when_a_bins_samples_are_equal() -> None:
    histogram = BinnedPercentiles(0.001, 100.0)
    for value in [0.25] * 500 + [0.75] * 500:
        histogram.add(value)

    assert histogram.percentile(50.0) == pytest.approx(
        float(np.percentile([0.25] * 500 + [0.75] * 500, 50))
    )
    assert histogram.percentile(0.0) == 0.25
    assert histogram.percentile(100.0) == 0.75


def test_overflow_bin_reads_as_the_mean_of_its_samples() -> None:
    histogram = BinnedPercentiles(0.001, 10.0)
    for value in [1.0] * 98 + [20.0, 40.0]:
        histogram.add(value)

    assert histogram.percentile(100.0) == pytest.approx(30.0)  # the overflow: no resolution
    assert histogram.percentile(50.0) == pytest.approx(1.0)
    assert histogram.maximum == 40.0


def test_negative_samples_count_in_the_first_bin() -> None:
    histogram = BinnedPercentiles(0.5, 10.0)
    histogram.add(-1.0)
    histogram.add(0.2)

    assert histogram.percentile(0.0) == pytest.approx(-0.4)  # the first bin's mean


def test_empty_histogram_and_bad_input() -> None:
    histogram = BinnedPercentiles(0.001, 1.0)

    assert histogram.percentiles((50.0, 99.0)) == (None, None)
    assert histogram.maximum is None
    with pytest.raises(ValueError, match="finite"):
        histogram.add(math.nan)
    with pytest.raises(ValueError, match=r"\[0, 100\]"):
        histogram.percentile(101.0)
    with pytest.raises(ValueError, match="bin_width"):
        BinnedPercentiles(0.0, 1.0)
