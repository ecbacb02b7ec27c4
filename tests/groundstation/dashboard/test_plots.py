"""Tests for groundstation.dashboard.plots: the plot rows of a frame and their history."""

from __future__ import annotations

import math
import socket

import numpy as np
import pytest

from groundstation.dashboard.model import DashboardFrame, QuadView
from groundstation.dashboard.plots import COLUMNS, SAMPLE_PERIOD_S, PlotHistory, Plots, sample_of
from groundstation.dashboard.server import start_server, stop_server

COLUMN = {name: index for index, name in enumerate(COLUMNS)}
_LEVEL = np.array([0.0, 0.0, 0.0, 1.0])


def _row(t: float, value: float = 0.0) -> tuple[float, ...]:
    return (t, *([value] * (len(COLUMNS) - 1)))


def _frame(
    *,
    box: tuple[float, float, float] | None = (1.3, 2.4, 0.07),
    box_yaw_rad: float = 0.0,
    desired: tuple[np.ndarray, float] | None = None,
    quads: dict[str, QuadView] | None = None,
) -> DashboardFrame:
    return DashboardFrame(
        time_s=12.5,
        step=1,
        action="drag",
        state="action",
        held=False,
        quads={} if quads is None else quads,
        box_position=None if box is None else np.array(box),
        box_quaternion_xyzw=None if box is None else _LEVEL,
        box_yaw_rad=box_yaw_rad,
        box_tilt_rad=0.0,
        desired=desired,
        cable=None,
        compute_ms=0.4,
    )


# --- sample_of ---------------------------------------------------------------------------------


def test_a_sample_has_one_value_per_column() -> None:
    assert len(sample_of(_frame())) == len(COLUMNS)
    assert COLUMNS[0] == "t"


def test_the_position_error_is_horizontal() -> None:
    # Desired 0.3 m behind in x and 0.4 m in y (and 0.2 m off in z, which does not count).
    desired = (np.array([1.0, 2.0, 0.27]), 0.0)
    row = sample_of(_frame(desired=desired))
    assert row[COLUMN["t"]] == 12.5
    assert row[COLUMN["position_error"]] == pytest.approx(0.5, abs=1e-12)
    assert row[COLUMN["box_x"] : COLUMN["box_z"] + 1] == (1.3, 2.4, 0.07)
    assert row[COLUMN["desired_x"] : COLUMN["desired_z"] + 1] == (1.0, 2.0, 0.27)


@pytest.mark.parametrize(
    ("desired_yaw", "box_yaw", "error"),
    [
        (0.3, 0.1, 0.2),
        (0.1, 0.3, -0.2),
        # Across ±π the short way round: 3.1 - (-3.1) = 6.2 rad is 6.2 - 2π ≈ -0.083 rad.
        (3.1, -3.1, 6.2 - 2.0 * math.pi),
        (-3.1, 3.1, 2.0 * math.pi - 6.2),
        # A box yaw that has run on (continuous) past a turn: 0.1 against 2π + 0.05.
        (0.1, 2.0 * math.pi + 0.05, 0.05),
    ],
)
def test_the_yaw_error_is_wrapped_to_the_short_way_round(
    desired_yaw: float, box_yaw: float, error: float
) -> None:
    row = sample_of(_frame(box_yaw_rad=box_yaw, desired=(np.array([1.3, 2.4, 0.07]), desired_yaw)))
    assert row[COLUMN["yaw_error"]] == pytest.approx(error, abs=1e-12)
    assert abs(row[COLUMN["yaw_error"]]) <= math.pi


def test_without_a_reference_the_errors_are_unknown() -> None:
    row = sample_of(_frame(desired=None, box_yaw_rad=0.3))
    for name in ("desired_x", "desired_y", "desired_z", "position_error", "yaw_error"):
        assert math.isnan(row[COLUMN[name]]), name
    assert row[COLUMN["box_x"]] == 1.3


def test_an_unseen_box_has_no_position_error_and_unknown_yaw_no_yaw_error() -> None:
    desired = (np.array([1.0, 2.0, 0.07]), 0.2)
    row = sample_of(_frame(box=None, box_yaw_rad=0.1, desired=desired))
    assert all(math.isnan(row[COLUMN[n]]) for n in ("box_x", "box_y", "box_z"))
    assert math.isnan(row[COLUMN["position_error"]])
    assert row[COLUMN["yaw_error"]] == pytest.approx(0.1, abs=1e-12)
    assert row[COLUMN["desired_x"]] == 1.0
    unknown_yaw = sample_of(_frame(box_yaw_rad=math.nan, desired=desired))
    assert math.isnan(unknown_yaw[COLUMN["yaw_error"]])
    assert unknown_yaw[COLUMN["position_error"]] == pytest.approx(0.5, abs=1e-12)


def test_quad_heights_and_tensions_nan_for_a_missing_quad() -> None:
    cf1 = QuadView(np.array([0.1, 0.2, 0.61]), _LEVEL, cable_tension_n=0.15)
    row = sample_of(_frame(quads={"cf1": cf1}))
    assert row[COLUMN["cf1_z"]] == 0.61
    assert row[COLUMN["cf1_tension"]] == 0.15
    assert math.isnan(row[COLUMN["cf2_z"]])
    assert math.isnan(row[COLUMN["cf2_tension"]])


# --- PlotHistory -------------------------------------------------------------------------------


def test_rows_are_thinned_to_one_per_sample_period() -> None:
    history = PlotHistory(keep_s=None)
    times = np.arange(0, 1000) / 120.0  # a 120 Hz tick for 8.3 s
    kept = [history.add(_row(float(t))) for t in times]
    window = history.window(times[-1], span_s=1e9)
    assert len(history) == sum(kept) == window.shape[1]
    kept_times = window[0]
    np.testing.assert_array_equal(kept_times, times[np.array(kept)])
    assert kept_times[0] == 0.0
    gaps = np.diff(kept_times)
    assert np.all(gaps >= SAMPLE_PERIOD_S)
    # Never more than a tick later than a sample period: nothing is dropped needlessly.
    assert np.all(gaps < SAMPLE_PERIOD_S + 1.0 / 120.0 + 1e-12)


def test_a_row_exactly_a_sample_period_later_is_kept() -> None:
    history = PlotHistory(keep_s=None)
    assert history.add(_row(0.0))
    assert not history.add(_row(0.03))
    assert history.add(_row(0.0625))  # >= 0.05 after the last kept row (0.0), not 0.03
    assert not history.add(_row(0.1))
    assert history.add(_row(0.125))
    np.testing.assert_array_equal(history.window(1.0)[0], [0.0, 0.0625, 0.125])


def test_window_is_exactly_the_rows_from_end_minus_span_to_end() -> None:
    history = PlotHistory(keep_s=None)
    times = [0.125 * k for k in range(81)]  # 0 to 10 s, exact binary fractions
    for k, t in enumerate(times):
        assert history.add(_row(t, value=float(k)))
    window = history.window(7.5, span_s=2.5)
    assert window.shape == (len(COLUMNS), 21)
    np.testing.assert_array_equal(window[0], [t for t in times if 5.0 <= t <= 7.5])
    np.testing.assert_array_equal(window[1], np.arange(40, 61))  # the rows themselves
    between = history.window(7.6, span_s=0.05)  # no row in [7.55, 7.6]
    assert between.shape == (len(COLUMNS), 0)
    assert history.window(-1.0).shape == (len(COLUMNS), 0)
    assert history.window(100.0, span_s=1.0).shape == (len(COLUMNS), 0)


def test_a_row_back_in_time_restarts_the_history() -> None:
    history = PlotHistory(keep_s=None)
    for k in range(20):
        history.add(_row(0.1 * k))
    assert len(history) == 20
    assert history.add(_row(0.55, value=7.0))
    assert len(history) == 1
    window = history.window(10.0)
    np.testing.assert_array_equal(window[0], [0.55])
    assert window[1, 0] == 7.0


def test_keep_s_drops_old_rows_and_keeps_the_recent_ones() -> None:
    keep_s = 2.0
    history = PlotHistory(keep_s=keep_s)
    times = [0.0625 * k for k in range(321)]  # 20 s
    for t in times:
        assert history.add(_row(t))
        rows = history.window(t, span_s=1e9)[0]
        # Never more than 1.5 keep_s behind the newest; everything within keep_s is kept.
        assert rows[0] >= t - 1.5 * keep_s
        np.testing.assert_array_equal(
            rows[rows >= t - keep_s], [s for s in times if t - keep_s <= s <= t]
        )
    assert len(history) < len(times) / 4


def test_a_chart_with_nothing_known_gets_one_unknown_row_never_none() -> None:
    # (A uPlot chart given no rows stays blank in the browser even once rows come.)
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    server = start_server("127.0.0.1", port)
    try:
        plots = Plots(server.gui)
        for handle in plots._handles:  # before any row
            assert all(len(column) == 1 for column in handle.data)
        history = PlotHistory()
        for i in range(10):  # the box tracked, no reference yet: no error known
            row = list(_row(i * SAMPLE_PERIOD_S, 0.5))
            row[COLUMN["position_error"]] = row[COLUMN["yaw_error"]] = math.nan
            history.add(tuple(row))
        end = 9 * SAMPLE_PERIOD_S
        plots.show(history, end)
        error_chart = plots._handles[3]
        assert error_chart.data[0].tolist() == [end]
        assert all(math.isnan(column[0]) for column in error_chart.data[1:])
        heights = plots._handles[4]
        assert len(heights.data[0]) == history.window(end).shape[1] > 1
        assert np.isfinite(heights.data[1]).all()
    finally:
        stop_server(server)
