"""Tests for groundstation.logs.analysis and groundstation.logs.report on synthetic flights.

The flights come from :func:`tests.groundstation.logs.test_reader.write_flight`, whose box
errors are known tick by tick, so the metrics are checked against values worked out by hand.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from groundstation.logs.analysis import flight_metrics, metrics_from_log
from groundstation.logs.reader import FlightLog, LogReadError
from groundstation.logs.report import (
    FIGURES,
    METRICS_FILE,
    ReportError,
    _errors,
    _Track,
    broken_at_gaps,
    write_report,
)
from groundstation.metrics import FlightRecorder, compute_metrics
from tests.groundstation.logs.test_reader import (
    PHASES,
    RECORDED_REAL_TIME_FACTOR,
    TICKS,
    TILT_PEAK_RAD,
    tick_s,
    write_flight,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def flight_s(k: int) -> object:
    """Flight time of tick ``k`` (s): from the first tick, the flight's start."""
    return pytest.approx(tick_s(k) - tick_s(0), abs=1e-6)


def expected_metrics(*, recorded: bool) -> dict:
    """The synthetic flight's metrics, by hand (see ``box_error`` and ``compute_ms``).

    Over the 1200 action ticks, half even and half odd: x errors 0.01 / 0.03 m (mean 0.02,
    RMS √((0.01² + 0.03²)/2) = √0.0005), y −0.02 m, z ±0.005 m, yaw ±0.05 rad. Compute
    times 0.50 … 0.59 ms, 240 ticks each: the median falls between 0.54 and 0.55, the 99th
    percentile (order statistic 2375.01 of 0 … 2399) on 0.59.
    """
    return {
        "success": recorded,
        "duration_s": pytest.approx((TICKS - 1) / 120, abs=1e-6),
        "phases": [
            {
                "name": "1:takeoff",
                "action": "takeoff",
                "start_s": flight_s(0),
                "end_s": flight_s(359),
                "success": True,
            },
            {
                "name": "2:drag",
                "action": "drag",
                "start_s": flight_s(360),
                "end_s": flight_s(1800),
                "success": True,
            },
            {
                "name": "3:land",
                "action": "land",
                "start_s": flight_s(1801),
                "end_s": flight_s(2399),
                "success": recorded,
            },
        ],
        "box_position_error_rms_m": pytest.approx(math.sqrt(0.0005 + 0.0004 + 0.000025)),
        "box_position_error_rms_axis_m": pytest.approx([math.sqrt(0.0005), 0.02, 0.005]),
        "box_position_error_mean_m": pytest.approx([0.02, 0.02, 0.005]),
        "box_position_error_max_m": pytest.approx([0.03, 0.02, 0.005]),
        "box_yaw_error_rms_rad": pytest.approx(0.05),
        "box_yaw_error_mean_rad": pytest.approx(0.05),
        "box_tilt_max_rad": TILT_PEAK_RAD,
        "box_faces_rolled": 0,
        "ticks": TICKS,
        "missed_ticks": 24,
        "tick_compute_p50_ms": pytest.approx(0.545),
        "tick_compute_p99_ms": pytest.approx(0.59),
        "real_time_factor": RECORDED_REAL_TIME_FACTOR if recorded else None,
    }


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The synthetic flight with the metrics metadata, written once (tests only read it)."""
    return write_flight(tmp_path_factory.mktemp("flight") / "flight.mcap")


def _metrics_of(path: Path) -> dict:
    with FlightLog(path) as log:
        return flight_metrics(log)


def test_metrics_have_exactly_the_keys_of_fly_metrics(flight: Path) -> None:
    station_keys = compute_metrics(FlightRecorder(), success=False, wall_time_s=0.0).to_json_dict()
    metrics = _metrics_of(flight)
    assert list(metrics) == list(station_keys)
    json.dumps(metrics, allow_nan=False)


def test_metrics_of_a_clean_flight_equal_the_hand_computed_ones(flight: Path) -> None:
    assert _metrics_of(flight) == expected_metrics(recorded=True)


def test_a_log_without_recorded_metrics_still_yields_metrics(tmp_path: Path) -> None:
    path = write_flight(tmp_path / "salvaged.mcap", metrics=False)
    assert _metrics_of(path) == expected_metrics(recorded=False)


def test_an_aborted_step_fails_and_ends_at_the_abort(tmp_path: Path) -> None:
    phases = [
        *PHASES[:5],
        (900, 1, "drag", "action", "aborting: mocap lost (box)"),
        (950, 1, "drag", "done", "ignored: the step already ended"),
    ]
    path = write_flight(tmp_path / "aborted.mcap", metrics=False, phases=phases)
    with FlightLog(path) as log:
        metrics = metrics_from_log(log)
    assert [(p.name, p.start_s, p.end_s, p.success) for p in metrics.phases] == [
        ("1:takeoff", flight_s(0), flight_s(359), True),
        ("2:drag", flight_s(360), flight_s(900), False),
    ]
    assert not metrics.success


def test_a_step_cut_short_ends_at_the_last_message(tmp_path: Path) -> None:
    path = write_flight(tmp_path / "cut.mcap", metrics=False, phases=PHASES[:4])
    with FlightLog(path) as log:
        phases = metrics_from_log(log).phases
    assert [(p.name, p.end_s, p.success) for p in phases] == [
        ("1:takeoff", flight_s(359), True),
        ("2:drag", flight_s(TICKS - 1), False),
    ]


def test_write_report_writes_the_figures_and_the_metrics(flight: Path, tmp_path: Path) -> None:
    out = tmp_path / "report" / "nested"
    written = write_report(flight, out)
    assert written == [out / name for name in (*FIGURES, METRICS_FILE)]
    assert FIGURES == ("positions.png", "xy_path.png", "errors.png", "tilt.png")
    for path in written[:-1]:
        data = path.read_bytes()
        assert data.startswith(PNG_SIGNATURE), path
        assert len(data) > 10_000, path
    assert json.loads(written[-1].read_text()) == expected_metrics(recorded=True)


def test_write_report_of_a_flight_without_the_box(tmp_path: Path) -> None:
    log_path = write_flight(
        tmp_path / "free.mcap", metrics=False, topics=("/station/tick", "/station/phase")
    )
    written = write_report(log_path, tmp_path / "out")
    assert all(path.read_bytes().startswith(PNG_SIGNATURE) for path in written[:-1])
    metrics = json.loads(written[-1].read_text())
    assert metrics["ticks"] == TICKS
    assert metrics["box_position_error_rms_m"] is None
    assert metrics["box_tilt_max_rad"] is None


def test_write_report_of_garbage_is_a_log_read_error(tmp_path: Path) -> None:
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"\x00" * 4096)
    with pytest.raises(LogReadError, match="not an MCAP file"):
        write_report(garbage, tmp_path / "out")
    with pytest.raises(LogReadError, match="cannot open"):
        write_report(tmp_path / "absent.mcap", tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_write_report_into_a_file_is_a_report_error(flight: Path, tmp_path: Path) -> None:
    blocker = tmp_path / "blocker"
    blocker.write_text("")
    with pytest.raises(ReportError, match=r"blocker/out: cannot write: Not a directory"):
        write_report(flight, blocker / "out")


def test_lines_break_where_samples_are_further_apart_than_the_gap() -> None:
    times = np.array([0.0, 0.1, 0.2, 5.0, 5.1])
    values = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    broken_times, broken_values = broken_at_gaps(times, values, gap_s=0.25)
    np.testing.assert_array_equal(broken_times, [0.0, 0.1, 0.2, np.nan, 5.0, 5.1])
    np.testing.assert_array_equal(broken_values, [1.0, 2.0, 3.0, np.nan, 4.0, 5.0])
    assert all(len(a) == 0 for a in broken_at_gaps(np.array([]), np.array([])))


def test_the_error_plot_draws_no_ramp_between_two_tracked_steps() -> None:
    box, desired = _Track(), _Track()
    for tick in range(240):  # 2 s of box, a reference only in the first and the last 0.5 s
        t = tick / 120
        box.append(t, {"position": [0.0, 0.0, 0.05], "yaw": 0.0})
        if t < 0.5 or t >= 1.5:
            desired.append(t, {"position": [0.01 if t < 0.5 else 0.03, 0.0, 0.05], "yaw": 0.0})
    figure = _errors({"box": box, "desired": desired}, (), 0.0)
    x, ex = figure.axes[0].get_lines()[0].get_data()
    gap = np.flatnonzero(np.isnan(ex))
    assert len(gap) == 1 and np.isnan(x[gap[0]])
    assert x[gap[0] - 1] < 0.5 <= 1.5 <= x[gap[0] + 1]
    np.testing.assert_allclose(ex[: gap[0]], 10.0)  # mm
    np.testing.assert_allclose(ex[gap[0] + 1 :], 30.0)
