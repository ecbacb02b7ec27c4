"""A flight's metrics recomputed from its log, for ``catenary log info`` and ``catenary report``.

The station reduces a flight to :class:`~groundstation.metrics.FlightMetrics` through a
:class:`~groundstation.metrics.FlightRecorder`. Here the same recorder is fed from the log —
one tick per ``/station/tick`` message, with the ``/box/state`` and ``/box/desired`` messages of
the same log time, and one phase per plan step seen on ``/station/phase`` — and reduced by the
same :func:`~groundstation.metrics.compute_metrics`, so a log yields exactly the ``--metrics``
keys, even a salvaged log that lacks the ``metrics`` metadata a clean finish writes.

What a log cannot say is taken from that metadata when it is there:

* ``real_time_factor`` needs the flight's wall-clock time, which no message carries: it is
  the recorded value, or ``None`` (``compute_metrics`` is given a wall time of 0, which leaves
  it ``None``).
* ``success`` is the flight loop's verdict: the recorded value, or ``False`` for a log without
  it (the flight did not finish cleanly).

Only the flight counts: ticks and phase changes from the flight's start
(:attr:`~groundstation.logs.reader.FlightLog.flight_start_s`, the arming) on, with times
from it, as the station records them; the wait on the ground before is left out. A tick's
``missed`` is the number of frames missed since the previous tick (a boolean in older logs),
and the box's tip angle is its ``tip`` (absent while unknown; ``tilt`` in logs older than the
``tip`` and ``faces`` fields).

A step's phase begins at its first ``/station/phase`` message and ends at its ``done`` message,
at an ``aborting: ...`` message (unsuccessful), or, if neither came (a log cut short), at the
last message read (unsuccessful). A step that ended ``done`` succeeded if a later step began —
the station moves on only after a success — or, for the last step, if the flight succeeded.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Iterator
from typing import Any

from groundstation.logs.reader import FlightLog, LoggedMessage, LogReadError
from groundstation.metrics import FlightMetrics, FlightRecorder, PhaseRecord, compute_metrics

METRICS_METADATA = "metrics"
"""Name of the metadata record a clean finish writes: ``{"json": <the --metrics JSON>}``."""

_PHASE = "/station/phase"
_TICK = "/station/tick"
_BOX = "/box/state"
_DESIRED = "/box/desired"
_ABORTING = "aborting: "


@dataclasses.dataclass(frozen=True, slots=True)
class _Step:
    """A plan step as its ``/station/phase`` messages show it.

    Attributes:
        step: index of the plan step (0-based).
        name: the step as the metrics name it (``<step + 1>:<action>``).
        action: what the step does.
        start_s: time of its first message (s).
        end_s: time it ended (s), ``None`` while it has not.
        done: whether it ended by reaching ``done`` (not by an abort or the next step).
    """

    step: int
    name: str
    action: str
    start_s: float
    end_s: float | None = None
    done: bool = False


def metrics_from_log(log: FlightLog) -> FlightMetrics:
    """The flight's metrics, computed from its messages (see the module docstring).

    Args:
        log: the open flight log.

    Returns:
        The metrics; ``success`` and ``real_time_factor`` come from the log's ``metrics``
        metadata when it has one, else ``False`` and ``None``.

    Raises:
        LogReadError: a message or the metrics metadata cannot be read.
    """
    recorded = _recorded_json(log)
    success = recorded.get("success") is True
    recorder = FlightRecorder()
    steps: list[_Step] = []
    origin_s = log.flight_start_s
    last_s = 0.0
    messages = log.messages((_PHASE, _TICK, _BOX, _DESIRED), start_s=origin_s)
    for log_time_s, group in _by_time(messages):
        time_s = last_s = log_time_s - origin_s
        for change in group.get(_PHASE, ()):
            _track_step(log, steps, change, origin_s)
        if _TICK not in group:
            continue
        tick = group[_TICK][-1]
        if tick.data.get("in_flight", True) is not True:
            continue
        box = group[_BOX][-1].data if _BOX in group else {}
        desired = group[_DESIRED][-1].data if _DESIRED in group else {}
        recorder.add_tick(
            time_s,
            _required_number(log, tick, "compute_ms"),
            _missed(tick.data.get("missed")),
            steps[-1].step if steps else 0,
            box_position=_vector(box.get("position")),
            box_desired=_vector(desired.get("position")),
            box_yaw=_number(box.get("yaw")),
            box_yaw_desired=_number(desired.get("yaw")),
            box_tilt=_number(box.get("tip") if "faces" in box else box.get("tilt")),
        )
        faces = box.get("faces")
        if isinstance(faces, int) and faces > recorder.faces_rolled:
            recorder.faces_rolled = faces
    for phase in _phases(steps, last_s, success):
        recorder.add_phase(phase.name, phase.action, phase.start_s, phase.end_s, phase.success)
    metrics = compute_metrics(recorder, success=success, wall_time_s=0.0)
    return dataclasses.replace(metrics, real_time_factor=_number(recorded.get("real_time_factor")))


def flight_metrics(log: FlightLog) -> dict[str, Any]:
    """The flight's metrics as the JSON object ``catenary fly --metrics`` writes.

    Args:
        log: the open flight log.

    Returns:
        :func:`metrics_from_log` as :meth:`~groundstation.metrics.FlightMetrics.to_json_dict`.

    Raises:
        LogReadError: a message or the metrics metadata cannot be read.
    """
    return metrics_from_log(log).to_json_dict()


def _recorded_json(log: FlightLog) -> dict[str, Any]:
    """The metrics the station recorded in the log's metadata, or ``{}`` without any."""
    metadata = log.metadata(METRICS_METADATA)
    if metadata is None:
        return {}
    try:
        recorded = json.loads(metadata["json"])
    except (KeyError, ValueError):
        recorded = None
    if not isinstance(recorded, dict):
        raise LogReadError(f"{log.path}: metadata {METRICS_METADATA!r}: needs a JSON object")
    return recorded


def _by_time(
    messages: Iterator[LoggedMessage],
) -> Iterator[tuple[float, dict[str, list[LoggedMessage]]]]:
    """Messages grouped by log time: (time (s), topic → its messages at that time, in order)."""
    time_s: float | None = None
    group: dict[str, list[LoggedMessage]] = {}
    for message in messages:
        if message.time_s != time_s:
            if time_s is not None:
                yield time_s, group
            time_s, group = message.time_s, {}
        group.setdefault(message.topic, []).append(message)
    if time_s is not None:
        yield time_s, group


def _track_step(log: FlightLog, steps: list[_Step], change: LoggedMessage, origin_s: float) -> None:
    """Apply one ``/station/phase`` message to the steps seen so far (``steps`` is updated);
    times from ``origin_s`` (s)."""
    data = change.data
    time_s = change.time_s - origin_s
    try:
        step, state, reason = int(data["step"]), str(data["state"]), str(data["reason"])
        if not steps or steps[-1].step != step:
            if steps and steps[-1].end_s is None:
                steps[-1] = dataclasses.replace(steps[-1], end_s=time_s)
            steps.append(_Step(step, str(data["name"]), str(data["action"]), time_s))
    except (KeyError, TypeError, ValueError):
        raise LogReadError(
            f"{log.path}: {_PHASE} at {change.time_s:.6f} s: "
            "needs step, name, action, state and reason"
        ) from None
    if steps[-1].end_s is not None:
        return
    if reason.startswith(_ABORTING):
        steps[-1] = dataclasses.replace(steps[-1], end_s=time_s)
    elif state == "done":
        steps[-1] = dataclasses.replace(steps[-1], end_s=time_s, done=True)


def _phases(steps: list[_Step], last_s: float, success: bool) -> Iterator[PhaseRecord]:
    """The steps as finished phases; an open step ends at ``last_s`` (s)."""
    for index, step in enumerate(steps):
        succeeded = step.done and (index + 1 < len(steps) or success)
        end_s = last_s if step.end_s is None else step.end_s
        yield PhaseRecord(step.name, step.action, step.start_s, end_s, succeeded)


def _missed(value: object) -> int:
    """A tick's missed frames: a count, or (older logs) a boolean; 0 when absent."""
    if isinstance(value, bool):
        return int(value)
    return value if isinstance(value, int) and value > 0 else 0


def _number(value: object) -> float | None:
    """``value`` as a finite float, or ``None`` when it is absent or not a finite number."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    number = float(value)
    return number if math.isfinite(number) else None


def _vector(value: object) -> tuple[float, float, float] | None:
    """``value`` as three finite floats (x, y, z), or ``None`` when it is not one."""
    if not isinstance(value, list) or len(value) != 3:
        return None
    x, y, z = (_number(component) for component in value)
    if x is None or y is None or z is None:
        return None
    return (x, y, z)


def _required_number(log: FlightLog, message: LoggedMessage, key: str) -> float:
    """The number ``message.data[key]``, or a :class:`LogReadError` when it has none."""
    number = _number(message.data.get(key))
    if number is None:
        raise LogReadError(
            f"{log.path}: {message.topic} at {message.time_s:.6f} s: {key} is not a number"
        )
    return number
