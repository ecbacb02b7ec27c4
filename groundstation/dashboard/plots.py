"""Live plots over a sliding window (uPlot in viser): box against its reference, errors,
quad heights and cable tension. Where no box reference is tracked (free flight), the desired
line follows the measured box, and the error chart is blank.

:class:`PlotHistory` keeps one row of numbers per sample (a few per second of flight is
plenty for the eye); :class:`Plots` draws the window ending at a given time. A live flight
appends as it flies and keeps only the last minute; a replay loads the whole log once and
shows the window ending at the replay's time.
"""

from __future__ import annotations

import bisect
import math

import numpy as np
import viser
import viser.uplot as uplot

from groundstation.dashboard.model import DashboardFrame

WINDOW_S = 20.0
SAMPLE_PERIOD_S = 0.05
COLUMNS = (
    "t",
    "box_x",
    "box_y",
    "box_z",
    "desired_x",
    "desired_y",
    "desired_z",
    "position_error",
    "yaw_error",
    "cf1_z",
    "cf2_z",
    "cf1_tension",
    "cf2_tension",
)
_NAN = math.nan


def sample_of(frame: DashboardFrame) -> tuple[float, ...]:
    """One row of :data:`COLUMNS` (nan for what the frame does not know)."""
    box = frame.box_position
    box_xyz = (_NAN, _NAN, _NAN) if box is None else tuple(float(v) for v in box)
    desired_xyz: tuple[float, ...] = (_NAN, _NAN, _NAN)
    error = yaw_error = _NAN
    if frame.desired is not None:
        position, yaw = frame.desired
        desired_xyz = tuple(float(v) for v in position)
        if box is not None:
            error = float(np.hypot(*(np.asarray(position) - box)[:2]))
        if math.isfinite(frame.box_yaw_rad):
            yaw_error = math.remainder(yaw - frame.box_yaw_rad, 2.0 * math.pi)
    heights, tensions = [], []
    for name in ("cf1", "cf2"):
        quad = frame.quads.get(name)
        heights.append(_NAN if quad is None else float(quad.position[2]))
        tensions.append(_NAN if quad is None else quad.cable_tension_n)
    return (frame.time_s, *box_xyz, *desired_xyz, error, yaw_error, *heights, *tensions)


class PlotHistory:
    """Rows of :data:`COLUMNS` in time order, thinned to one per :data:`SAMPLE_PERIOD_S`.

    Args:
        keep_s: rows older than this behind the newest are dropped (None keeps all).
    """

    def __init__(self, keep_s: float | None = 3.0 * WINDOW_S) -> None:
        self._keep_s = keep_s
        self._times: list[float] = []
        self._rows: list[tuple[float, ...]] = []

    def __len__(self) -> int:
        return len(self._rows)

    def add(self, row: tuple[float, ...]) -> bool:
        """Keep a row if it is a sample period after the last one; a row back in time
        starts the history again. Returns whether it was kept."""
        t = row[0]
        if self._times and t < self._times[-1]:
            self._times, self._rows = [], []
        if self._times and t - self._times[-1] < SAMPLE_PERIOD_S:
            return False
        self._times.append(t)
        self._rows.append(row)
        if self._keep_s is not None and self._times[0] < t - 1.5 * self._keep_s:
            first = bisect.bisect_left(self._times, t - self._keep_s)
            del self._times[:first], self._rows[:first]
        return True

    def window(self, end_s: float, span_s: float = WINDOW_S) -> np.ndarray:
        """The rows with ``end_s - span_s <= t <= end_s`` as a (len(COLUMNS), n) array."""
        lo = bisect.bisect_left(self._times, end_s - span_s)
        hi = bisect.bisect_right(self._times, end_s)
        if lo >= hi:
            return np.zeros((len(COLUMNS), 0))
        return np.array(self._rows[lo:hi], dtype=float).T


def _series(label: str, stroke: str, dash: bool = False) -> uplot.Series:
    series = uplot.Series(label=label, stroke=stroke, width=2)
    if dash:
        series["dash"] = (6.0, 4.0)
    return series


_PLOTS: tuple[tuple[str, tuple[tuple[str, str, str, bool], ...]], ...] = (
    (
        "Box x (m) vs desired",
        (("box_x", "x", "#d9822b", False), ("desired_x", "x desired", "#2ca02c", True)),
    ),
    (
        "Box y (m) vs desired",
        (("box_y", "y", "#d9822b", False), ("desired_y", "y desired", "#2ca02c", True)),
    ),
    (
        "Box z (m) vs desired",
        (("box_z", "z", "#d9822b", False), ("desired_z", "z desired", "#2ca02c", True)),
    ),
    (
        "Box error while tracking: position (m), yaw (rad)",
        (("position_error", "position", "#c0392b", False), ("yaw_error", "yaw", "#8e44ad", False)),
    ),
    (
        "Quad heights (m)",
        (("cf1_z", "cf1", "#e65a28", False), ("cf2_z", "cf2", "#2878e6", False)),
    ),
    (
        "Cable tension, estimated (N)",
        (("cf1_tension", "cf1", "#e65a28", False), ("cf2_tension", "cf2", "#2878e6", False)),
    ),
)


class Plots:
    """The uPlot charts in a GUI folder."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self._columns = [[COLUMNS.index(key) for key, *_ in lines] for _, lines in _PLOTS]
        self._fills = [lines[1][0].startswith("desired") for _, lines in _PLOTS]
        self._handles = []
        for title, lines in _PLOTS:
            series = (
                uplot.Series(label="t (s)"),
                *(_series(label, stroke, dash) for _, label, stroke, dash in lines),
            )
            self._handles.append(
                gui.add_uplot(
                    data=placeholder(0.0, len(lines)),
                    series=series,
                    title=title,
                    scales={"x": uplot.Scale(time=False, auto=True)},
                    # Room for labels such as "-0.058" (the default width cut their sign off)
                    # and for the top label.
                    axes=(uplot.Axis(), uplot.Axis(size=62)),
                    padding=(12, 12, 0, 0),
                    aspect=2.0,
                )
            )

    def show(self, history: PlotHistory, end_s: float) -> None:
        """Draw the window of ``history`` ending at ``end_s``."""
        window = history.window(end_s)
        for handle, columns, fill in zip(self._handles, self._columns, self._fills, strict=True):
            series = window[columns]
            if fill:  # no reference tracked: the desired line follows the box
                series[1] = np.where(np.isfinite(series[1]), series[1], series[0])
            # uPlot cannot take NaN (its ranges go NaN): plot the rows where every series of
            # the chart is known.
            known = np.all(np.isfinite(series), axis=0)
            if known.any():
                handle.data = (window[0][known], *series[:, known])
            else:
                handle.data = placeholder(end_s, len(series))


def placeholder(time_s: float, lines: int) -> tuple[np.ndarray, ...]:
    """What a chart with nothing to show is given: one row at ``time_s``, every value unknown.

    Never no rows: a uPlot chart that once had none stays blank in the browser for good (even
    when rows come later; measured with viser 1.1), whereas unknown values draw nothing
    and leave it working.
    """
    return (np.array([float(time_s)]), *(np.array([math.nan]) for _ in range(lines)))
