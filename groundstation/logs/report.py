"""``catenary report``: a recorded flight's plots (PNG) and metrics (JSON), like the paper's.

:func:`write_report` reads the log once for its metrics (:mod:`groundstation.logs.analysis`)
and once for the plotted series, and writes into the output folder:

* ``positions.png`` — x, y and z against time: both quads, the box and the box's desired
  position (dashed), with the plan's phases shaded and labelled;
* ``xy_path.png`` — the box's path in the floor plane over its desired path (equal aspect),
  with where each box step began marked and named;
* ``errors.png`` — the box's position error (desired − actual) per axis and its yaw error
  (wrapped to (−π, π]) against time, over the ticks that have both an estimate and a reference;
* ``tilt.png`` — the box's tip angle against time (a quarter turn per face rolled; its tilt
  at rest otherwise) and, during rolls, the tip the profile wanted, as in the paper's figure;
* ``metrics.json`` — :func:`~groundstation.logs.analysis.flight_metrics`.

Times on the plots are seconds from the flight's start (the arming,
:attr:`~groundstation.logs.reader.FlightLog.flight_start_s`); the wait on the ground before it
is not drawn. A line stops where its samples
are more than :data:`GAP_S` apart (nothing was tracked there): no ramp is drawn across a gap.
Traces that overlap (the two quads in formation, the box on its reference) stay visible: the
first is drawn wide and pale, the second narrow on top of it. Figures are drawn on
matplotlib's Agg canvas directly (``Figure`` + ``FigureCanvasAgg``): no display is needed and
no global pyplot state or backend choice is touched.
"""

from __future__ import annotations

import json
from array import array
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.transforms import blended_transform_factory

from groundstation.logs.analysis import metrics_from_log
from groundstation.logs.reader import FlightLog
from groundstation.metrics import PhaseRecord

FIGURES = ("positions.png", "xy_path.png", "errors.png", "tilt.png")
"""Names of the figures :func:`write_report` writes, in order."""
METRICS_FILE = "metrics.json"

_AXES = ("x", "y", "z")
_DEG_PER_RAD = 180.0 / np.pi
_DPI = 120
_BOX_COLOUR = "tab:green"
_DESIRED_STYLE = {"color": "black", "linestyle": "--", "linewidth": 1.0, "zorder": 3}
_UNDER_STYLE = {"linewidth": 2.6, "alpha": 0.55, "zorder": 2}
"""The first of two traces that may overlap: wide and pale, so the second shows on top."""
_OVER_STYLE = {"linewidth": 1.0, "zorder": 3}
GAP_S = 0.25
"""Samples further apart than this (s) are not joined by a line."""
_TRACKS = {"/cf1/state": "cf1", "/cf2/state": "cf2", "/box/state": "box", "/box/desired": "desired"}
"""Topic → name of the plotted track."""


class ReportError(Exception):
    """The report cannot be written (its folder or a file); one line, ``PATH: what``."""


@dataclass(frozen=True, slots=True)
class _Track:
    """One topic's samples, appended as the log is read (values NaN where a message lacks them).

    Attributes:
        times_s: log time of each sample (s).
        position_m: x, y and z of each sample (m, world), one array per axis.
        yaw_rad: yaw of each sample (rad).
        tilt_rad: tip angle of each sample (rad): ``tip`` where the log has it (nan while
            unknown), ``tilt`` in logs older than it.
        wanted: the track of /box/desired, whose tip is the profile's (no raw tilt there).
    """

    times_s: array = field(default_factory=lambda: array("d"))
    position_m: tuple[array, array, array] = field(
        default_factory=lambda: (array("d"), array("d"), array("d"))
    )
    yaw_rad: array = field(default_factory=lambda: array("d"))
    tilt_rad: array = field(default_factory=lambda: array("d"))
    wanted: bool = False

    def append(self, time_s: float, data: dict) -> None:
        """Add one message's sample."""
        self.times_s.append(time_s)
        position = data.get("position")
        valid = isinstance(position, list) and len(position) == 3
        for axis, values in enumerate(self.position_m):
            values.append(_float(position[axis]) if valid else np.nan)
        self.yaw_rad.append(_float(data.get("yaw")))
        # The tip where the log has it (absent while unknown; on /box/desired only while a roll
        # tips a face); the raw tilt of /box/state in logs older than the tip and faces fields.
        tip = data.get("tip") if self.wanted or "faces" in data else data.get("tilt")
        self.tilt_rad.append(_float(tip))

    @property
    def times(self) -> np.ndarray:
        """:attr:`times_s` as an array (s)."""
        return np.asarray(self.times_s)

    def axis(self, index: int) -> np.ndarray:
        """Positions along world axis ``index`` (0 x, 1 y, 2 z) as an array (m)."""
        return np.asarray(self.position_m[index])


def _float(value: object) -> float:
    """``value`` as a float, NaN when it is not a number."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return np.nan
    return float(value)


def default_report_dir(log_path: str | Path) -> Path:
    """Where a report goes when no folder is given: ``LOG-report`` beside ``LOG.mcap`` (a log's
    report stays with it, and two logs' reports do not overwrite each other)."""
    path = Path(log_path)
    return path.with_name(f"{path.stem}-report")


def broken_at_gaps(
    times_s: np.ndarray, *series: np.ndarray, gap_s: float = GAP_S
) -> tuple[np.ndarray, ...]:
    """``times_s`` and each of ``series`` with a NaN inserted wherever two consecutive samples
    are more than ``gap_s`` apart, so that a plotted line stops there instead of ramping."""
    times = np.asarray(times_s, dtype=float)
    at = np.flatnonzero(np.diff(times) > gap_s) + 1
    return tuple(
        np.insert(np.asarray(values, dtype=float), at, np.nan) for values in (times, *series)
    )


def write_report(log_path: str | Path, out_dir: str | Path) -> list[Path]:
    """Write the figures and the metrics of a flight log into ``out_dir`` (created if needed).

    Args:
        log_path: the flight's MCAP file.
        out_dir: the folder to write into; existing files of the same names are replaced.

    Returns:
        The files written: the :data:`FIGURES`, then :data:`METRICS_FILE`.

    Raises:
        ~groundstation.logs.reader.LogReadError: the log cannot be read.
        ReportError: the folder or a file cannot be written.
    """
    with FlightLog(log_path) as log:
        metrics = metrics_from_log(log)
        tracks = {name: _Track(wanted=name == "desired") for name in _TRACKS.values()}
        origin_s = log.flight_start_s
        for message in log.messages(tuple(_TRACKS), start_s=origin_s):
            tracks[_TRACKS[message.topic]].append(message.time_s, message.data)
    out = Path(out_dir)
    written = [out / name for name in (*FIGURES, METRICS_FILE)]
    try:
        out.mkdir(parents=True, exist_ok=True)
        figures = (
            _positions(tracks, metrics.phases, origin_s),
            _xy_path(tracks, metrics.phases),
            _errors(tracks, metrics.phases, origin_s),
            _tilt(tracks["box"], tracks["desired"], metrics.phases, origin_s),
        )
        for figure, path in zip(figures, written[:-1], strict=True):
            figure.savefig(path, dpi=_DPI)
        text = json.dumps(metrics.to_json_dict(), indent=2, allow_nan=False) + "\n"
        written[-1].write_text(text, encoding="utf-8")
    except OSError as exc:
        raise ReportError(f"{exc.filename or out}: cannot write: {exc.strerror or exc}") from None
    return written


def _figure(rows: int, height_in: float) -> tuple[Figure, list[Axes]]:
    """A figure on an Agg canvas with ``rows`` stacked axes sharing the time axis."""
    figure = Figure(figsize=(10.0, height_in), layout="constrained")
    FigureCanvasAgg(figure)
    axes = list(figure.subplots(rows, 1, sharex=True, squeeze=False)[:, 0])
    axes[-1].set_xlabel("time [s]")
    return figure, axes


def _shade_phases(axes: Sequence[Axes], phases: Sequence[PhaseRecord]) -> None:
    """Shade each phase (times from the flight's start) on every axes, alternately light and
    darker, and label it on top."""
    for index, phase in enumerate(phases):
        start, end = phase.start_s, phase.end_s
        for ax in axes:
            ax.axvspan(start, end, color="grey", alpha=0.08 if index % 2 else 0.18, linewidth=0)
        top = axes[0]
        top.text(
            0.5 * (start + end),
            1.01,
            phase.name if phase.success else f"{phase.name} (failed)",
            transform=blended_transform_factory(top.transData, top.transAxes),
            ha="center",
            va="bottom",
            fontsize=7,
        )


def _legend(ax: Axes) -> None:
    """A legend on ``ax`` if anything on it is labelled."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=8)


def _positions(tracks: dict[str, _Track], phases: Sequence[PhaseRecord], origin_s: float) -> Figure:
    """x, y, z of both quads, the box and its desired position against time."""
    figure, axes = _figure(3, 8.0)
    lines = (
        ("cf1", "cf1", {"color": "tab:blue", **_UNDER_STYLE}),
        ("cf2", "cf2", {"color": "tab:orange", **_OVER_STYLE}),
        ("box", "box", {"color": _BOX_COLOUR, **_UNDER_STYLE}),
        ("desired", "box desired", _DESIRED_STYLE),
    )
    for index, ax in enumerate(axes):
        for name, label, style in lines:
            track = tracks[name]
            times, values = broken_at_gaps(track.times - origin_s, track.axis(index))
            ax.plot(times, values, label=label, **style)
        ax.set_ylabel(f"{_AXES[index]} [m]")
    _shade_phases(axes, phases)
    _legend(axes[0])
    return figure


def _xy_path(tracks: dict[str, _Track], phases: Sequence[PhaseRecord]) -> Figure:
    """The box's path in the floor plane over its desired path, equal aspect; where each box
    step (drag, roll) began is marked and named."""
    figure = Figure(figsize=(7.0, 7.0), layout="constrained")
    FigureCanvasAgg(figure)
    ax = figure.subplots()
    desired, box = tracks["desired"], tracks["box"]
    _, x, y = broken_at_gaps(desired.times, desired.axis(0), desired.axis(1))
    ax.plot(x, y, label="desired", **_DESIRED_STYLE)
    _, x, y = broken_at_gaps(box.times, box.axis(0), box.axis(1))
    ax.plot(x, y, color=_BOX_COLOUR, label="box", **_UNDER_STYLE)
    for number, (at_x, at_y, name) in enumerate(_box_step_starts(box, phases)):
        label = "step start" if number == 0 else None
        ax.plot(at_x, at_y, "o", color="black", markersize=5, label=label, zorder=4)
        ax.annotate(name, (at_x, at_y), textcoords="offset points", xytext=(6, 6), fontsize=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, linewidth=0.3)
    _legend(ax)
    return figure


def _box_step_starts(box: _Track, phases: Sequence[PhaseRecord]) -> list[tuple[float, float, str]]:
    """Where the box was (x, y) when each drag or roll step began, with the step's name."""
    times = box.times
    starts = []
    for phase in phases:
        if phase.action not in ("drag", "roll") or not len(times):
            continue
        at = min(int(np.searchsorted(times, phase.start_s)), len(times) - 1)
        x, y = float(box.axis(0)[at]), float(box.axis(1)[at])
        if np.isfinite(x) and np.isfinite(y):
            starts.append((x, y, phase.name))
    return starts


def _errors(tracks: dict[str, _Track], phases: Sequence[PhaseRecord], origin_s: float) -> Figure:
    """Box position error (desired − actual) per axis and wrapped yaw error against time."""
    box, desired = tracks["box"], tracks["desired"]
    times, at_box, at_desired = np.intersect1d(box.times, desired.times, return_indices=True)
    figure, axes = _figure(4, 9.0)
    errors = [desired.axis(i)[at_desired] - box.axis(i)[at_box] for i in range(3)]
    yaw_error = np.asarray(desired.yaw_rad)[at_desired] - np.asarray(box.yaw_rad)[at_box]
    errors.append(np.angle(np.exp(1j * yaw_error)))
    times, *broken = broken_at_gaps(times - origin_s, *errors)
    for index in range(3):
        axes[index].plot(times, 1000.0 * broken[index], color=_BOX_COLOUR, linewidth=1.0)
        axes[index].set_ylabel(f"e{_AXES[index]} [mm]")
    axes[3].plot(times, _DEG_PER_RAD * broken[3], color=_BOX_COLOUR, linewidth=1.0)
    axes[3].set_ylabel("yaw error [deg]")
    for ax in axes:
        ax.axhline(0.0, color="black", linewidth=0.5)
    _shade_phases(axes, phases)
    return figure


def _tilt(box: _Track, desired: _Track, phases: Sequence[PhaseRecord], origin_s: float) -> Figure:
    """The box's tip angle against time, over the tip the roll's profile wanted."""
    figure, axes = _figure(1, 3.5)
    times, tip = broken_at_gaps(box.times - origin_s, box.tilt_rad)
    axes[0].plot(times, _DEG_PER_RAD * tip, color=_BOX_COLOUR, label="box", **_UNDER_STYLE)
    wanted = np.asarray(desired.tilt_rad)
    if np.isfinite(wanted).any():  # only rolls want a tip
        times, wanted = broken_at_gaps(desired.times - origin_s, wanted)
        axes[0].plot(times, _DEG_PER_RAD * wanted, label="desired φ_d(t)", **_DESIRED_STYLE)
    axes[0].set_ylabel("tip angle [deg]")
    _shade_phases(axes, phases)
    _legend(axes[0])
    return figure
