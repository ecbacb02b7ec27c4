"""Flight metrics: what a flight recorded, reduced to the numbers the summary and JSON report.

The flight loop feeds a :class:`FlightRecorder` once per station tick (120 Hz) and once per
finished mission phase. The recorder keeps streaming statistics, not samples
(:mod:`groundstation.stream_stats`): its memory is the same after an hour as after a second,
and a tick costs a few microseconds. After the flight, :func:`compute_metrics` reduces the
recording to a :class:`FlightMetrics`, which ``catenary fly`` prints with
:func:`format_summary` and writes (``--metrics FILE.json``) with :meth:`FlightMetrics.to_json_dict`.

Conventions:
    * SI units (m, s, rad) except tick compute times, in milliseconds; the printed summary
      shows position errors in millimetres and angles in degrees.
    * An error is *desired − actual*. Position errors are per world axis (x, y, z); the yaw
      error is wrapped to (−π, π] before it is used.
    * Errors are taken only over ticks that have both an estimate and a desired value (a tick
      in free flight, takeoff or landing has no box reference); a sample with a non-finite
      component (e.g. the box lost by mocap) counts as absent. The tip angle reached needs an
      estimate only.
    * A quantity that has no samples (no box ticks, no ticks at all, no wall time) is ``None``
      in :class:`FlightMetrics` and ``null`` in the JSON, which never holds NaN or infinity.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from groundstation.stream_stats import BinnedPercentiles, ErrorStats

_TWO_PI = 2.0 * math.pi

Axes = tuple[float, float, float]
"""Per-axis values (x, y, z)."""

COMPUTE_BIN_MS = 0.001
"""Resolution of the tick compute-time percentiles (ms): 1 µs bins."""
COMPUTE_OVERFLOW_MS = 100.0
"""Tick compute times from here on share one bin (ms): twelve frames at 120 Hz, a stalled loop."""


def _wrap_pi(angle_rad: float) -> float:
    """``angle_rad`` wrapped to (−π, π] (rad)."""
    wrapped = math.remainder(angle_rad, _TWO_PI)
    return math.pi if wrapped <= -math.pi else wrapped


@dataclass(frozen=True, slots=True)
class PhaseRecord:
    """One mission phase as it was flown.

    Attributes:
        name: the phase's name from the mission file.
        action: what the phase did (e.g. ``takeoff``, ``drag``, ``roll``, ``land``).
        start_s: flight time at which the phase began (s).
        end_s: flight time at which it ended, completed or not (s).
        success: whether the phase reached its goal.
    """

    name: str
    action: str
    start_s: float
    end_s: float
    success: bool

    @property
    def duration_s(self) -> float:
        """How long the phase lasted (s)."""
        return self.end_s - self.start_s

    def to_json_dict(self) -> dict[str, Any]:
        """The phase as ``{name, action, start_s, end_s, success}``."""
        return {
            "name": self.name,
            "action": self.action,
            "start_s": self.start_s,
            "end_s": self.end_s,
            "success": self.success,
        }


class FlightRecorder:
    """Folds per-tick samples and finished phases of one flight into streaming statistics.

    Memory stays constant however long the flight (see :mod:`groundstation.stream_stats`):
    box errors (desired − actual) are formed as they arrive and only their running sums,
    counts and extremes are kept; tick compute times go into a histogram of
    :data:`COMPUTE_BIN_MS` bins up to :data:`COMPUTE_OVERFLOW_MS`, so their percentiles are
    exact to that bin width. A tick costs a few microseconds.
    """

    __slots__ = (
        "_compute_ms",
        "_first_time_s",
        "_last_time_s",
        "_missed_ticks",
        "_phases",
        "_position_errors_m",
        "_ticks_by_phase",
        "_tilt_max_rad",
        "_yaw_errors_rad",
        "faces_rolled",
    )

    def __init__(self) -> None:
        self._first_time_s: float | None = None
        self._last_time_s: float | None = None
        self._compute_ms = BinnedPercentiles(COMPUTE_BIN_MS, COMPUTE_OVERFLOW_MS)
        self._ticks_by_phase: dict[int, int] = {}
        self._missed_ticks = 0
        self._position_errors_m = (ErrorStats(), ErrorStats(), ErrorStats())
        self._yaw_errors_rad = ErrorStats()
        self._tilt_max_rad: float | None = None
        self.faces_rolled = 0
        """Faces the box was rolled over in the flight (set by the flight loop)."""
        self._phases: list[PhaseRecord] = []

    def add_tick(
        self,
        time_s: float,
        compute_ms: float,
        missed_frames: int,
        phase_index: int,
        box_position: Sequence[float] | np.ndarray | None = None,
        box_desired: Sequence[float] | np.ndarray | None = None,
        box_yaw: float | None = None,
        box_yaw_desired: float | None = None,
        box_tilt: float | None = None,
    ) -> None:
        """Record one station tick.

        Args:
            time_s: flight time of the tick (s), non-decreasing from tick to tick.
            compute_ms: time the station spent computing this tick (ms), finite.
            missed_frames: mocap frames missed since the previous tick (their tick could not
                run before the next frame was due).
            phase_index: index of the mission phase the tick belongs to.
            box_position: estimated box centre of mass, world frame, shape (3,) (m); ``None``
                when the box is not tracked.
            box_desired: desired box centre of mass, shape (3,) (m); ``None`` when the tick
                has no box reference (free flight, takeoff, landing).
            box_yaw: estimated box yaw (rad), or ``None``.
            box_yaw_desired: desired box yaw (rad), or ``None``.
            box_tilt: estimated tip angle of the box (rad), or ``None``.

        Raises:
            ValueError: ``compute_ms`` is not finite.
        """
        self._compute_ms.add(float(compute_ms))
        if self._first_time_s is None:
            self._first_time_s = float(time_s)
        self._last_time_s = float(time_s)
        phase = int(phase_index)
        self._ticks_by_phase[phase] = self._ticks_by_phase.get(phase, 0) + 1
        self._missed_ticks += missed_frames
        if box_position is not None and box_desired is not None:
            actual_x, actual_y, actual_z = box_position
            desired_x, desired_y, desired_z = box_desired
            error_x = float(desired_x) - float(actual_x)
            error_y = float(desired_y) - float(actual_y)
            error_z = float(desired_z) - float(actual_z)
            if math.isfinite(error_x + error_y + error_z):
                stats_x, stats_y, stats_z = self._position_errors_m
                stats_x.add(error_x)
                stats_y.add(error_y)
                stats_z.add(error_z)
        if box_yaw is not None and box_yaw_desired is not None:
            yaw_error = float(box_yaw_desired) - float(box_yaw)
            if math.isfinite(yaw_error):
                self._yaw_errors_rad.add(_wrap_pi(yaw_error))
        if box_tilt is not None and math.isfinite(box_tilt):
            tilt = float(box_tilt)
            if self._tilt_max_rad is None or tilt > self._tilt_max_rad:
                self._tilt_max_rad = tilt

    def add_phase(
        self, name: str, action: str, start_s: float, end_s: float, success: bool
    ) -> None:
        """Record a finished (completed, failed or aborted) mission phase.

        Args:
            name: the phase's name.
            action: what the phase did (e.g. ``drag``, ``roll``).
            start_s: flight time at which it began (s).
            end_s: flight time at which it ended (s).
            success: whether it reached its goal.

        Raises:
            ValueError: if ``end_s`` is before ``start_s`` or either is not finite.
        """
        start, end = float(start_s), float(end_s)
        if not (math.isfinite(start) and math.isfinite(end)) or end < start:
            raise ValueError(
                f"phase {name!r}: needs finite start_s <= end_s, got {start_s!r}, {end_s!r}"
            )
        self._phases.append(PhaseRecord(name, action, start, end, bool(success)))

    @property
    def tick_count(self) -> int:
        """Number of ticks recorded."""
        return self._compute_ms.count

    @property
    def missed_ticks(self) -> int:
        """Mocap frames missed over the flight (the ``missed_ticks`` of the metrics)."""
        return self._missed_ticks

    @property
    def phases(self) -> tuple[PhaseRecord, ...]:
        """The recorded phases, in the order they were added."""
        return tuple(self._phases)

    @property
    def duration_s(self) -> float:
        """Flight time from the first to the last tick (s); 0 with fewer than two ticks."""
        if self._first_time_s is None or self._last_time_s is None:
            return 0.0
        return self._last_time_s - self._first_time_s

    @property
    def ticks_by_phase(self) -> dict[int, int]:
        """Number of ticks of each phase index that had any (a copy)."""
        return dict(self._ticks_by_phase)

    @property
    def compute_ms(self) -> BinnedPercentiles:
        """The tick compute times (ms): count, percentiles to the bin width, exact maximum."""
        return self._compute_ms

    @property
    def position_errors_m(self) -> tuple[ErrorStats, ErrorStats, ErrorStats]:
        """Box position error desired − actual over the box ticks, per axis (x, y, z) (m)."""
        return self._position_errors_m

    @property
    def yaw_errors_rad(self) -> ErrorStats:
        """Box yaw error desired − actual, wrapped to (−π, π], over the yaw ticks (rad)."""
        return self._yaw_errors_rad

    @property
    def tilt_max_rad(self) -> float | None:
        """Largest estimated box tip angle (rad), or ``None`` if no tick had one."""
        return self._tilt_max_rad


@dataclass(frozen=True, slots=True)
class FlightMetrics:
    """The numbers one flight is judged by. ``None`` marks a quantity with no samples.

    Attributes:
        success: whether the mission succeeded.
        duration_s: flight time from the first to the last tick (s); 0 with fewer than two.
        phases: the phases flown, in order.
        box_position_error_rms_m: RMS over box ticks of the 3-D error norm (m).
        box_position_error_rms_axis_m: RMS of the error per axis (x, y, z) (m).
        box_position_error_mean_m: mean of the absolute error per axis (x, y, z) (m).
        box_position_error_max_m: largest absolute error per axis (x, y, z) (m).
        box_yaw_error_rms_rad: RMS of the wrapped yaw error (rad).
        box_yaw_error_mean_rad: mean of the absolute wrapped yaw error (rad).
        box_tilt_max_rad: largest tip angle the box reached (rad): the station's tip, a
            quarter turn per face rolled plus the face being tipped (≈ π/2 after one face),
            else the box's de-noised tilt at rest.
        box_faces_rolled: faces the box was rolled over.
        ticks: number of station ticks.
        missed_ticks: ticks that missed their deadline (missed frames).
        tick_compute_p50_ms: median tick compute time (ms).
        tick_compute_p99_ms: 99th percentile of the tick compute time (ms), linearly
            interpolated between order statistics. Both percentiles come from a histogram:
            within :data:`COMPUTE_BIN_MS` of the exact ones below :data:`COMPUTE_OVERFLOW_MS`.
        real_time_factor: flight duration / wall-clock time; above 1 is faster than real time.
    """

    success: bool
    duration_s: float
    phases: tuple[PhaseRecord, ...]
    box_position_error_rms_m: float | None
    box_position_error_rms_axis_m: Axes | None
    box_position_error_mean_m: Axes | None
    box_position_error_max_m: Axes | None
    box_yaw_error_rms_rad: float | None
    box_yaw_error_mean_rad: float | None
    box_tilt_max_rad: float | None
    box_faces_rolled: int
    ticks: int
    missed_ticks: int
    tick_compute_p50_ms: float | None
    tick_compute_p99_ms: float | None
    real_time_factor: float | None

    def to_json_dict(self) -> dict[str, Any]:
        """The metrics as the JSON object ``--metrics`` writes (DESIGN.md keys).

        Per-axis values become ``[x, y, z]`` lists, phases ``{name, action, start_s, end_s,
        success}`` objects and missing quantities ``None`` (JSON ``null``); the result passes
        ``json.dumps(..., allow_nan=False)``.
        """
        return {
            "success": self.success,
            "duration_s": self.duration_s,
            "phases": [phase.to_json_dict() for phase in self.phases],
            "box_position_error_rms_m": self.box_position_error_rms_m,
            "box_position_error_rms_axis_m": _axes_list(self.box_position_error_rms_axis_m),
            "box_position_error_mean_m": _axes_list(self.box_position_error_mean_m),
            "box_position_error_max_m": _axes_list(self.box_position_error_max_m),
            "box_yaw_error_rms_rad": self.box_yaw_error_rms_rad,
            "box_yaw_error_mean_rad": self.box_yaw_error_mean_rad,
            "box_tilt_max_rad": self.box_tilt_max_rad,
            "box_faces_rolled": self.box_faces_rolled,
            "ticks": self.ticks,
            "missed_ticks": self.missed_ticks,
            "tick_compute_p50_ms": self.tick_compute_p50_ms,
            "tick_compute_p99_ms": self.tick_compute_p99_ms,
            "real_time_factor": self.real_time_factor,
        }


def _axes_list(values: Axes | None) -> list[float] | None:
    """``values`` as a JSON list, ``None`` kept."""
    return None if values is None else list(values)


def _axes(values: Sequence[float | None]) -> Axes | None:
    """Three per-axis statistics (x, y, z) as a tuple, ``None`` if they have no samples."""
    x, y, z = values
    if x is None or y is None or z is None:
        return None
    return (x, y, z)


def compute_metrics(
    recorder: FlightRecorder, *, success: bool, wall_time_s: float
) -> FlightMetrics:
    """Reduce a flight's recording to its metrics.

    Args:
        recorder: what the flight recorded.
        success: whether the mission succeeded (the flight loop's verdict).
        wall_time_s: wall-clock time the flight took (s); 0 leaves the real-time factor
            ``None``.

    Returns:
        The flight's metrics; quantities without samples are ``None``.

    Raises:
        ValueError: if ``wall_time_s`` is negative or not finite.
    """
    if not math.isfinite(wall_time_s) or wall_time_s < 0.0:
        raise ValueError(f"wall_time_s must be finite and >= 0, got {wall_time_s!r}")
    duration_s = recorder.duration_s
    errors = recorder.position_errors_m
    rms_axis_m = _axes([axis.rms for axis in errors])
    # RMS of the 3-D norm: sqrt(mean(ex² + ey² + ez²)) = hypot of the per-axis RMS values
    rms_m = None if rms_axis_m is None else math.hypot(*rms_axis_m)
    mean_m = _axes([axis.mean_abs for axis in errors])
    max_m = _axes([axis.max_abs for axis in errors])
    yaw_errors = recorder.yaw_errors_rad
    p50, p99 = recorder.compute_ms.percentiles((50.0, 99.0))

    return FlightMetrics(
        success=bool(success),
        duration_s=duration_s,
        phases=recorder.phases,
        box_position_error_rms_m=rms_m,
        box_position_error_rms_axis_m=rms_axis_m,
        box_position_error_mean_m=mean_m,
        box_position_error_max_m=max_m,
        box_yaw_error_rms_rad=yaw_errors.rms,
        box_yaw_error_mean_rad=yaw_errors.mean_abs,
        box_tilt_max_rad=recorder.tilt_max_rad,
        box_faces_rolled=recorder.faces_rolled,
        ticks=recorder.tick_count,
        missed_ticks=recorder.missed_ticks,
        tick_compute_p50_ms=p50,
        tick_compute_p99_ms=p99,
        real_time_factor=duration_s / wall_time_s if wall_time_s > 0.0 else None,
    )


_MISSING = "—"
_LABEL_WIDTH = 24
_CELL_WIDTH = 9
_DEG_PER_RAD = 180.0 / math.pi


def _number(value: float | None, scale: float = 1.0, digits: int = 2) -> str:
    """``value × scale`` with ``digits`` decimals, or a dash when it is ``None``."""
    return _MISSING if value is None else f"{value * scale:.{digits}f}"


def _row(label: str, *cells: str) -> str:
    """A label and right-aligned cells, in the summary's fixed columns."""
    row = f"{label:<{_LABEL_WIDTH}}" + "".join(f"{cell:>{_CELL_WIDTH}}" for cell in cells)
    return row.rstrip()


def _axes_mm_row(label: str, values: Axes | None) -> str:
    """A per-axis box position error row, converted to millimetres."""
    cells = (None, None, None) if values is None else values
    return _row(label, *(_number(cell, 1000.0, 1) for cell in cells))


DEGRADED_MISSED_SHARE = 0.02
"""Share of frames missed from which a flight is said to be degraded (real time not kept)."""


def _verdict(metrics: FlightMetrics) -> str:
    """The summary's last line: succeeded or FAILED, and degraded when frames were missed."""
    verdict = "mission succeeded" if metrics.success else "mission FAILED"
    if metrics.ticks and metrics.missed_ticks / metrics.ticks >= DEGRADED_MISSED_SHARE:
        share = 100.0 * min(metrics.missed_ticks / metrics.ticks, 1.0)
        verdict += (
            f", DEGRADED: {share:.1f} % of the mocap frames missed — the loop did not keep "
            "real time; its figures are of a slower loop than the rate asks"
        )
    return verdict


def format_summary(metrics: FlightMetrics) -> str:
    """A fixed-width, human-readable table of a flight's metrics.

    Rows: one per phase (name, action, start and duration in s, ✓/✗); the box position error
    mean |e|, RMS and max |e| per axis and the RMS of the 3-D error norm, in millimetres; the
    yaw error mean |e| and RMS in degrees; the tip angle reached in degrees; ticks, missed
    frames, tick compute p50/p99 in ms and the real-time factor; and last ``mission
    succeeded`` or ``mission FAILED``. A dash stands for a quantity without samples.

    Args:
        metrics: the flight's metrics.

    Returns:
        The table, lines joined by newlines, without a trailing newline.
    """
    name_width = max([len("phase"), *(len(phase.name) for phase in metrics.phases)])
    action_width = max([len("action"), *(len(phase.action) for phase in metrics.phases)])
    lines = [
        f"{'phase':<{name_width}}  {'action':<{action_width}}  {'start [s]':>9}"
        f"  {'duration [s]':>12}  ok"
    ]
    lines.extend(
        f"{phase.name:<{name_width}}  {phase.action:<{action_width}}  {phase.start_s:>9.2f}"
        f"  {phase.duration_s:>12.2f}  {'✓' if phase.success else '✗'}"
        for phase in metrics.phases
    )
    if not metrics.phases:
        lines.append("(no phases)")
    missed_share = ""
    if metrics.ticks:
        missed_share = f" ({100.0 * metrics.missed_ticks / metrics.ticks:.1f} %)"
    lines += [
        "",
        _row("box position error [mm]", "x", "y", "z"),
        _axes_mm_row("  mean |e|", metrics.box_position_error_mean_m),
        _axes_mm_row("  RMS", metrics.box_position_error_rms_axis_m),
        _axes_mm_row("  max |e|", metrics.box_position_error_max_m),
        _row("  RMS of 3-D norm", _number(metrics.box_position_error_rms_m, 1000.0, 1)),
        _row("box yaw error [deg]"),
        _row("  mean |e|", _number(metrics.box_yaw_error_mean_rad, _DEG_PER_RAD)),
        _row("  RMS", _number(metrics.box_yaw_error_rms_rad, _DEG_PER_RAD)),
        _row("tip angle reached [deg]", _number(metrics.box_tilt_max_rad, _DEG_PER_RAD)),
        _row("faces rolled", str(metrics.box_faces_rolled)),
        _row("ticks", str(metrics.ticks)),
        _row("missed frames", str(metrics.missed_ticks)) + missed_share,
        _row("tick compute p50 [ms]", _number(metrics.tick_compute_p50_ms, digits=3)),
        _row("tick compute p99 [ms]", _number(metrics.tick_compute_p99_ms, digits=3)),
        _row("real-time factor", _number(metrics.real_time_factor)),
        "",
        _verdict(metrics),
    ]
    return "\n".join(lines)
