"""Tests for groundstation.metrics: recording, reduction to metrics, JSON and the summary."""

from __future__ import annotations

import dataclasses
import json
import math
import random
import tracemalloc
from collections.abc import Callable

import numpy as np
import pytest

from groundstation.metrics import (
    COMPUTE_BIN_MS,
    FlightMetrics,
    FlightRecorder,
    PhaseRecord,
    compute_metrics,
    format_summary,
)

JSON_KEYS = {
    "success",
    "duration_s",
    "phases",
    "box_position_error_rms_m",
    "box_position_error_rms_axis_m",
    "box_position_error_mean_m",
    "box_position_error_max_m",
    "box_yaw_error_rms_rad",
    "box_yaw_error_mean_rad",
    "box_tilt_max_rad",
    "box_faces_rolled",
    "ticks",
    "missed_ticks",
    "tick_compute_p50_ms",
    "tick_compute_p99_ms",
    "real_time_factor",
}

# Box ticks of the synthetic flight: (position, desired, yaw, yaw desired, tilt). Their errors
# desired − actual are (0.3, 0, 0.4), (0, −0.1, 0) and (−0.1, 0.2, 0) m; yaw 0.1 and −0.3 rad.
BOX_TICKS = (
    ((0.0, 0.0, 0.0), (0.3, 0.0, 0.4), 0.0, 0.1, 0.2),
    ((1.0, 1.0, 0.0), (1.0, 0.9, 0.0), 0.5, 0.2, 0.5),
    ((2.0, 2.0, 1.0), (1.9, 2.2, 1.0), None, None, 0.1),
)


def synthetic_flight() -> FlightRecorder:
    """Takeoff tick, three box ticks, landing tick, 0.5 s apart; three phases."""
    recorder = FlightRecorder()
    recorder.add_tick(0.0, 1.0, False, 0)
    for k, (position, desired, yaw, yaw_desired, tilt) in enumerate(BOX_TICKS, start=1):
        recorder.add_tick(
            0.5 * k, 2.0, k == 2, 1, np.array(position), np.array(desired), yaw, yaw_desired, tilt
        )
    recorder.add_tick(2.0, 3.0, True, 2)
    recorder.add_phase("up", "takeoff", 0.0, 0.25, True)
    recorder.add_phase("push it", "drag", 0.25, 1.75, True)
    recorder.add_phase("down", "land", 1.75, 2.0, False)
    return recorder


def test_synthetic_flight_hand_computed_errors() -> None:
    metrics = compute_metrics(synthetic_flight(), success=True, wall_time_s=4.0)

    assert metrics.box_position_error_rms_m == pytest.approx(math.sqrt(0.31 / 3))
    assert metrics.box_position_error_rms_axis_m == pytest.approx(
        (math.sqrt(0.10 / 3), math.sqrt(0.05 / 3), math.sqrt(0.16 / 3))
    )
    assert metrics.box_position_error_mean_m == pytest.approx((0.4 / 3, 0.1, 0.4 / 3))
    assert metrics.box_position_error_max_m == pytest.approx((0.3, 0.2, 0.4))
    assert metrics.box_yaw_error_rms_rad == pytest.approx(math.sqrt(0.05))
    assert metrics.box_yaw_error_mean_rad == pytest.approx(0.2)
    assert metrics.box_tilt_max_rad == pytest.approx(0.5)


def test_synthetic_flight_counts_duration_and_real_time_factor() -> None:
    metrics = compute_metrics(synthetic_flight(), success=True, wall_time_s=4.0)

    assert metrics.ticks == 5
    assert metrics.missed_ticks == 2
    assert metrics.duration_s == pytest.approx(2.0)
    assert metrics.real_time_factor == pytest.approx(0.5)
    assert [phase.name for phase in metrics.phases] == ["up", "push it", "down"]
    assert metrics.phases[1] == PhaseRecord("push it", "drag", 0.25, 1.75, True)
    assert metrics.phases[1].duration_s == pytest.approx(1.5)


def test_errors_are_desired_minus_actual() -> None:
    recorder = synthetic_flight()

    # The signed means of the errors (0.3, 0, 0.4), (0, −0.1, 0), (−0.1, 0.2, 0) and 0.1, −0.3.
    assert [axis.mean for axis in recorder.position_errors_m] == pytest.approx(
        [0.2 / 3, 0.1 / 3, 0.4 / 3]
    )
    assert [axis.count for axis in recorder.position_errors_m] == [3, 3, 3]
    assert recorder.yaw_errors_rad.mean == pytest.approx(-0.1)
    assert recorder.yaw_errors_rad.count == 2
    assert recorder.ticks_by_phase == {0: 1, 1: 3, 2: 1}


@pytest.mark.parametrize(
    ("desired", "actual", "expected"),
    [
        (math.pi - 0.01, -math.pi + 0.01, -0.02),
        (-math.pi + 0.01, math.pi - 0.01, 0.02),
        (0.0, 4.0 * math.pi + 0.3, -0.3),
        (math.pi, 0.0, math.pi),
        (0.0, math.pi, math.pi),
    ],
)
def test_yaw_error_wrapped_to_half_open_interval(
    desired: float, actual: float, expected: float
) -> None:
    recorder = FlightRecorder()
    recorder.add_tick(0.0, 1.0, False, 0, box_yaw=actual, box_yaw_desired=desired)
    metrics = compute_metrics(recorder, success=True, wall_time_s=1.0)

    assert recorder.yaw_errors_rad.mean == pytest.approx(expected, abs=1e-12)
    assert metrics.box_yaw_error_mean_rad == pytest.approx(abs(expected), abs=1e-12)
    assert metrics.box_yaw_error_rms_rad == pytest.approx(abs(expected), abs=1e-12)


def test_ticks_without_both_estimate_and_desired_are_excluded() -> None:
    recorder = synthetic_flight()
    far = np.array([50.0, -50.0, 50.0])
    recorder.add_tick(2.5, 1.0, False, 2, box_position=far)
    recorder.add_tick(3.0, 1.0, False, 2, box_desired=far)
    recorder.add_tick(3.5, 1.0, False, 2, box_yaw=3.0)
    recorder.add_tick(4.0, 1.0, False, 2, box_yaw_desired=-3.0)
    recorder.add_tick(4.5, 1.0, False, 2, np.array([math.nan, 0.0, 0.0]), far, math.nan, 1.0)
    recorder.add_tick(5.0, 1.0, False, 2, box_tilt=math.nan)
    reference = compute_metrics(synthetic_flight(), success=True, wall_time_s=4.0)
    metrics = compute_metrics(recorder, success=True, wall_time_s=4.0)

    assert metrics.ticks == reference.ticks + 6
    assert metrics.duration_s == pytest.approx(5.0)
    for name in (
        "box_position_error_rms_m",
        "box_position_error_rms_axis_m",
        "box_position_error_mean_m",
        "box_position_error_max_m",
        "box_yaw_error_rms_rad",
        "box_yaw_error_mean_rad",
        "box_tilt_max_rad",
    ):
        assert getattr(metrics, name) == getattr(reference, name), name


def test_no_box_ticks_give_none() -> None:
    recorder = FlightRecorder()
    for k in range(10):
        recorder.add_tick(k / 120.0, 0.5, False, 0)
    metrics = compute_metrics(recorder, success=False, wall_time_s=0.1)

    assert metrics.box_position_error_rms_m is None
    assert metrics.box_position_error_rms_axis_m is None
    assert metrics.box_position_error_mean_m is None
    assert metrics.box_position_error_max_m is None
    assert metrics.box_yaw_error_rms_rad is None
    assert metrics.box_yaw_error_mean_rad is None
    assert metrics.box_tilt_max_rad is None
    assert metrics.tick_compute_p50_ms == pytest.approx(0.5)
    assert metrics.duration_s == pytest.approx(9 / 120.0)


def test_empty_recording_and_zero_wall_time_give_none() -> None:
    metrics = compute_metrics(FlightRecorder(), success=True, wall_time_s=0.0)

    assert metrics.ticks == 0
    assert metrics.missed_ticks == 0
    assert metrics.duration_s == 0.0
    assert metrics.phases == ()
    assert metrics.tick_compute_p50_ms is None
    assert metrics.tick_compute_p99_ms is None
    assert metrics.real_time_factor is None


@pytest.mark.parametrize(
    ("compute_ms", "p50", "p99"),
    [
        ([float(k) for k in range(101)], 50.0, 99.0),  # order statistics fall on samples
        ([float(k) for k in range(1, 101)], 50.5, 99.01),  # linear interpolation between them
        ([1.0] * 990 + [10.0] * 10, 1.0, 1.09),
    ],
)
def test_tick_compute_percentiles(compute_ms: list[float], p50: float, p99: float) -> None:
    shuffled = list(compute_ms)
    random.Random(7).shuffle(shuffled)
    recorder = FlightRecorder()
    for k, value in enumerate(shuffled):
        recorder.add_tick(k / 120.0, value, False, 0)
    metrics = compute_metrics(recorder, success=True, wall_time_s=1.0)

    assert metrics.tick_compute_p50_ms == pytest.approx(p50)
    assert metrics.tick_compute_p99_ms == pytest.approx(p99)


def test_tick_compute_percentiles_within_the_bin_width_of_numpy() -> None:
    compute_ms = np.random.default_rng(11).gamma(4.0, 0.1, 20_000)
    recorder = FlightRecorder()
    for k, value in enumerate(compute_ms):
        recorder.add_tick(k / 120.0, float(value), False, 0)
    metrics = compute_metrics(recorder, success=True, wall_time_s=1.0)
    p50, p99 = np.percentile(compute_ms, [50.0, 99.0])

    assert metrics.tick_compute_p50_ms == pytest.approx(p50, abs=COMPUTE_BIN_MS)
    assert metrics.tick_compute_p99_ms == pytest.approx(p99, abs=COMPUTE_BIN_MS)


def test_recorder_memory_does_not_grow_with_ticks() -> None:
    """Five minutes of box ticks at 120 Hz leave the recorder's memory where it was (the
    per-tick lists it used to keep grew by ~1.8 MB a minute)."""
    recorder = FlightRecorder()

    def fly(first: int, ticks: int) -> None:
        for k in range(first, first + ticks):
            recorder.add_tick(
                k / 120.0,
                0.3 + 0.01 * (k % 97),
                k % 50 == 0,
                k // 10_000,
                (0.1, 0.2, 0.3),
                (0.1 + 0.001 * (k % 7), 0.19, 0.3),
                0.01 * (k % 5),
                0.02,
                0.05 + 0.001 * (k % 11),
            )

    fly(0, 1200)
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        fly(1200, 5 * 60 * 120)
        grown = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()

    assert recorder.tick_count == 1200 + 5 * 60 * 120
    assert grown < 2_000, f"the recorder grew by {grown} bytes over 5 minutes of ticks"


@pytest.mark.parametrize(
    "recorder_factory", [synthetic_flight, FlightRecorder], ids=["flight", "empty"]
)
def test_json_round_trip_with_exactly_the_design_keys(
    recorder_factory: Callable[[], FlightRecorder],
) -> None:
    metrics = compute_metrics(recorder_factory(), success=True, wall_time_s=0.0)
    data = metrics.to_json_dict()

    assert set(data) == JSON_KEYS
    assert json.loads(json.dumps(data, allow_nan=False)) == data


def test_json_values() -> None:
    data = compute_metrics(synthetic_flight(), success=False, wall_time_s=4.0).to_json_dict()

    assert data["success"] is False
    assert data["phases"][2] == {
        "name": "down",
        "action": "land",
        "start_s": 1.75,
        "end_s": 2.0,
        "success": False,
    }
    assert data["box_position_error_max_m"] == pytest.approx([0.3, 0.2, 0.4])
    assert isinstance(data["box_position_error_mean_m"], list)
    assert data["ticks"] == 5
    assert data["missed_ticks"] == 2


def test_json_nulls_without_samples() -> None:
    data = compute_metrics(FlightRecorder(), success=True, wall_time_s=0.0).to_json_dict()

    assert data["phases"] == []
    counts = {"ticks", "missed_ticks", "box_faces_rolled"}
    for key in JSON_KEYS - {"success", "duration_s", "phases", *counts}:
        assert data[key] is None, key
    assert "null" in json.dumps(data, allow_nan=False)


def test_summary_shows_every_phase_and_the_numbers() -> None:
    text = format_summary(compute_metrics(synthetic_flight(), success=True, wall_time_s=4.0))
    lines = text.splitlines()

    for name, action, mark in (("up", "takeoff", "✓"), ("push it", "drag", "✓")):
        assert any(line.startswith(name) and action in line and mark in line for line in lines)
    assert any(line.startswith("down") and "✗" in line for line in lines)
    assert "300.0" in next(line for line in lines if "max |e|" in line)  # mm
    assert "28.65" in next(line for line in lines if "tip angle" in line)  # 0.5 rad in deg
    assert "2 (40.0 %)" in next(line for line in lines if "missed frames" in line)
    # 40 % of the frames missed: it succeeded, but it must not read as a plain success.
    assert lines[-1].startswith("mission succeeded, DEGRADED: 40.0 % of the mocap frames missed")
    assert all(line == line.rstrip() for line in lines)


def test_a_flight_that_kept_real_time_succeeds_plainly() -> None:
    recorder = FlightRecorder()
    for tick in range(1000):  # 1 % of the frames missed: under the degraded share
        recorder.add_tick(tick / 120, 0.5, 1 if tick % 100 == 0 else 0, 0)
    lines = format_summary(compute_metrics(recorder, success=True, wall_time_s=1.0)).splitlines()
    assert lines[-1] == "mission succeeded"
    assert "10 (1.0 %)" in next(line for line in lines if "missed frames" in line)


def test_summary_failed_and_empty() -> None:
    text = format_summary(compute_metrics(FlightRecorder(), success=False, wall_time_s=0.0))

    assert text.splitlines()[-1] == "mission FAILED"
    assert "succeeded" not in text
    assert "—" in text


def test_phase_ending_before_it_starts_is_rejected() -> None:
    with pytest.raises(ValueError, match="phase 'roll'"):
        FlightRecorder().add_phase("roll", "roll", 2.0, 1.0, True)


@pytest.mark.parametrize("wall_time_s", [-1.0, math.nan, math.inf])
def test_bad_wall_time_is_rejected(wall_time_s: float) -> None:
    with pytest.raises(ValueError, match="wall_time_s"):
        compute_metrics(FlightRecorder(), success=True, wall_time_s=wall_time_s)


def test_metrics_are_frozen_and_slotted() -> None:
    metrics = compute_metrics(synthetic_flight(), success=True, wall_time_s=4.0)

    with pytest.raises(dataclasses.FrozenInstanceError):
        metrics.ticks = 0  # type: ignore[misc]
    assert not hasattr(metrics, "__dict__")
    assert isinstance(metrics, FlightMetrics)
