"""Read a sweep file, or a mission with ``--vary`` flags, into a validated :class:`Sweep`.

A sweep file (``sweeps/*.yaml``; docs/sweeps.md)::

    version: 1
    name: drag_friction
    mission: ../missions/drag_semicircle.yaml     # relative to this file; or a list of them
    axes:
      surface.friction: {linspace: [0.1, 0.9, 5]}   # first, last, count
      plan[1].contact.height_m: [0.03, 0.12]        # the values
      mocap.latency_s: {logspace: [0.001, 0.1, 3]}  # evenly spaced in log
    sampling: grid                                # or {random: COUNT, seed: S}
    seeds: 2                                      # seeds 0..N-1 at every point, or a list
    speed: max                                    # or a factor of real time
    timeout_s: 600                                # wall seconds a flight may take
    metrics: [box_position_error_rms_m]           # the --metrics keys kept (default: all)

Everything is checked before anything flies, as missions are: each error is one line
``FILE:LINE: field: what is wrong`` (:class:`MissionError`). Every point's overridden mission
is validated as a mission; one that is not valid is reported at its axis with the point.
A list of missions adds an axis named ``mission`` whose values are the files as written.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path

import yaml

from groundstation.metrics import FlightMetrics
from groundstation.mission import MissionError, parse_mission
from groundstation.mission.loader import read_located, read_mission_text
from groundstation.mission.source import Path_, format_path, nearest_line
from groundstation.sweep.keys import KeyPathError, parse_key, with_overrides
from groundstation.sweep.spec import (
    Axis,
    Flight,
    Sampling,
    Sweep,
    Value,
    linspace,
    logspace,
    points,
)

METRICS = tuple(field.name for field in dataclasses.fields(FlightMetrics))
"""Every key of ``catenary fly --metrics``, in its order."""
MISSION_AXIS = "mission"
MAX_FLIGHTS = 100_000
MAX_RANGE_COUNT = 10_000
DEFAULT_TIMEOUT_S = 600.0
_KEYS = (
    "version", "name", "description", "mission", "axes", "sampling", "seeds", "speed",
    "timeout_s", "metrics",
)  # fmt: skip


class _Located:
    """Builds errors at the line of a path of the sweep file."""

    def __init__(self, file: str, lines: dict[Path_, int]) -> None:
        self.file = file
        self.lines = lines

    def error(self, path: Path_, message: str) -> MissionError:
        return MissionError(self.file, nearest_line(self.lines, path), path, message)


def load_sweep(file: str | Path) -> Sweep:
    """Read and validate a sweep file and every mission it would fly.

    Raises:
        MissionError: anything that keeps the sweep from flying, located in its file.
    """
    name = str(file)
    data, lines = read_located(read_mission_text(file), name)
    at = _Located(name, lines)
    if "axes" not in data and "plan" in data:
        raise at.error((), "this is a mission, not a sweep: vary it with --vary KEY=V1,V2,...")
    for key in data:
        if key not in _KEYS:
            raise at.error((key,), f"unknown key (a sweep has {', '.join(_KEYS)})")
    for key in ("version", "name", "mission", "axes"):
        if key not in data:
            raise at.error((key,), "missing required key")
    if data["version"] != 1:
        raise at.error(("version",), "must be 1")
    if not isinstance(data["name"], str) or not data["name"]:
        raise at.error(("name",), "must be a name (text)")
    missions = _mission_files(data["mission"], Path(name).parent, at)
    axes = _axes(data["axes"], at)
    if len(missions) > 1:
        axes = (Axis(MISSION_AXIS, (MISSION_AXIS,), tuple(missions)), *axes)
    return _sweep(
        name=data["name"],
        file=name,
        missions=missions,
        axes=axes,
        sampling=_sampling(data.get("sampling", "grid"), at),
        seeds=_seeds(data.get("seeds", 1), at),
        speed=_speed(data.get("speed", "max"), at),
        timeout_s=_positive(data.get("timeout_s", DEFAULT_TIMEOUT_S), ("timeout_s",), at),
        metrics=_metrics(data.get("metrics"), at),
        at=at,
    )


def vary_sweep(mission: str, vary: Sequence[str], seeds: int) -> Sweep:
    """A grid sweep of a mission over ``--vary KEY=V1,V2,...`` values, seeds 0..N-1.

    Raises:
        MissionError: the mission or a varied mission is invalid; a ``--vary`` is malformed.
    """
    at = _Located("--vary", {})
    axes = []
    for index, text in enumerate(vary):
        key, sep, values = text.partition("=")
        if not sep or not values:
            raise at.error((), f"{text!r} is not KEY=V1,V2,...")
        if any(axis.key == key for axis in axes):
            raise at.error((), f"{key} is varied twice")
        parsed = tuple(_scalar(value, at) for value in values.split(","))
        axes.append(_axis(key, parsed, (index,), at))
    stem = Path(mission).stem
    return _sweep(
        name=f"{stem}-vary",
        file=mission,
        missions={mission: _mission_data(mission)},
        axes=tuple(axes),
        sampling=Sampling(),
        seeds=tuple(range(seeds)),
        speed=None,
        timeout_s=DEFAULT_TIMEOUT_S,
        metrics=METRICS,
        at=at,
    )


def _sweep(
    *,
    name: str,
    file: str,
    missions: dict[str, dict[str, object]],
    axes: tuple[Axis, ...],
    sampling: Sampling,
    seeds: tuple[int, ...],
    speed: float | None,
    timeout_s: float,
    metrics: tuple[str, ...],
    at: _Located,
) -> Sweep:
    """Every point's mission overridden and validated, and the flights they make."""
    drawn = points(axes, sampling)
    if len(drawn) * len(seeds) > MAX_FLIGHTS:
        raise at.error(("axes",), f"more than {MAX_FLIGHTS} flights")
    by_mission = len(missions) > 1
    default = next(iter(missions))
    flights = []
    for index, point in enumerate(drawn):
        values = dict(zip(axes, point, strict=True))
        base = missions[str(point[0])] if by_mission else missions[default]
        overrides = {axis.path: value for axis, value in values.items()}
        overrides.pop((MISSION_AXIS,), None)
        text = _mission_text(base, overrides, index, values, at)
        flights.extend(Flight(index, point, seed, text) for seed in seeds)
    return Sweep(name, file, axes, tuple(flights), speed, timeout_s, metrics)


def _mission_text(
    base: dict[str, object],
    overrides: dict[Path_, Value],
    index: int,
    values: dict[Axis, Value],
    at: _Located,
) -> str:
    """The overridden mission as YAML, validated; an error names the point."""
    point = ", ".join(f"{axis.key}={value}" for axis, value in values.items())
    try:
        data = with_overrides(base, dict(overrides))
    except KeyPathError as exc:
        raise at.error(("axes",), str(exc)) from None
    text = yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
    try:
        parse_mission(text, "<point>")
    except MissionError as exc:
        finding = exc.finding
        axis = next((a for a in values if finding.path[: len(a.path)] == a.path), None)
        where = ("axes", axis.key) if axis is not None else ("axes",)
        field = f"{format_path(finding.path)}: {finding.message}"
        message = f"point {index} ({point}) makes the mission invalid: {field}"
        raise at.error(where, message) from None
    return text


def _mission_data(file: str | Path) -> dict[str, object]:
    """A mission's plain data, once it is known to be a valid mission."""
    text = read_mission_text(file)
    parse_mission(text, str(file))
    return read_located(text, str(file))[0]


def _mission_files(value: object, folder: Path, at: _Located) -> dict[str, dict[str, object]]:
    """The base missions by their name as written (relative to the sweep file's folder)."""
    written = value if isinstance(value, list) else [value]
    if not written or not all(isinstance(item, str) and item for item in written):
        raise at.error(("mission",), "must be a mission file or a list of them")
    if len(set(written)) != len(written):
        raise at.error(("mission",), "lists a mission twice")
    return {item: _mission_data(folder / item) for item in written}


def _axes(value: object, at: _Located) -> tuple[Axis, ...]:
    if not isinstance(value, dict) or not value:
        raise at.error(("axes",), "must map mission keys to their values")
    return tuple(_axis(key, values, ("axes", key), at) for key, values in value.items())


def _axis(key: str, values: object, where: Path_, at: _Located) -> Axis:
    """An axis from a list of values, ``{linspace: [first, last, count]}`` or ``{logspace:
    [...]}``."""
    try:
        path = parse_key(key)
    except KeyPathError as exc:
        raise at.error(where, str(exc)) from None
    if path == (MISSION_AXIS,):
        raise at.error(where, "list the missions under 'mission' to vary the mission")
    if isinstance(values, list | tuple):
        if not values or not all(_is_scalar(item) for item in values):
            raise at.error(where, "must list one or more plain values")
        if len(set(map(repr, values))) != len(values):
            raise at.error(where, "lists a value twice")
        return Axis(key, path, tuple(values))
    if isinstance(values, dict) and len(values) == 1:
        kind, bounds = next(iter(values.items()))
        if kind in ("linspace", "logspace"):
            return _range_axis(key, path, kind, bounds, (*where, kind), at)
    raise at.error(where, "must be a list of values, {linspace: [first, last, count]} or "
                   "{logspace: [first, last, count]}")  # fmt: skip


def _range_axis(
    key: str, path: Path_, kind: str, bounds: object, where: Path_, at: _Located
) -> Axis:
    ok = isinstance(bounds, list) and len(bounds) == 3
    low, high, count = bounds if ok else (None, None, None)  # type: ignore[misc]
    if not (_is_number(low) and _is_number(high) and isinstance(count, int)) or isinstance(
        count, bool
    ):
        raise at.error(where, "must be [first, last, count] (two numbers and a whole number)")
    if not 1 <= count <= MAX_RANGE_COUNT:
        raise at.error(where, f"count must be 1 to {MAX_RANGE_COUNT}")
    log = kind == "logspace"
    if log and (low <= 0 or high <= 0):
        raise at.error(where, "a log range needs first and last above 0")
    values = (logspace if log else linspace)(float(low), float(high), count)
    return Axis(key, path, values, float(low), float(high), log)


def _sampling(value: object, at: _Located) -> Sampling:
    if value == "grid":
        return Sampling()
    where = ("sampling",)
    if isinstance(value, dict) and set(value) <= {"random", "seed"} and "random" in value:
        count, seed = value["random"], value.get("seed", 0)
        if _is_count(count) and _is_count(seed, low=0):
            return Sampling("random", count, seed)
    raise at.error(where, "must be grid or {random: COUNT, seed: S} (whole numbers)")


def _seeds(value: object, at: _Located) -> tuple[int, ...]:
    if _is_count(value):
        return tuple(range(value))  # type: ignore[arg-type]
    listed = isinstance(value, list) and value and all(_is_count(s, low=0) for s in value)
    if listed and len(set(value)) == len(value):  # type: ignore[arg-type]
        return tuple(value)  # type: ignore[arg-type]
    raise at.error(("seeds",), "must be a count (seeds 0..N-1) or a list of distinct seeds")


def _speed(value: object, at: _Located) -> float | None:
    from groundstation import flags

    try:
        return flags.speed(str(value))
    except argparse.ArgumentTypeError as exc:
        raise at.error(("speed",), str(exc)) from None


def _metrics(value: object, at: _Located) -> tuple[str, ...]:
    if value is None:
        return METRICS
    if not isinstance(value, list) or not value:
        raise at.error(("metrics",), "must list --metrics keys")
    for index, key in enumerate(value):
        if key not in METRICS:
            raise at.error(("metrics", index), f"not a --metrics key (one of {', '.join(METRICS)})")
    return tuple(value)


def _positive(value: object, where: Path_, at: _Located) -> float:
    if not _is_number(value) or not 0 < value < math.inf:  # type: ignore[operator]
        raise at.error(where, "must be a number above 0")
    return float(value)  # type: ignore[arg-type]


def _scalar(text: str, at: _Located) -> Value:
    """A ``--vary`` value as a mission file reads it: a whole number, a number, true/false,
    or text (``pi/2``)."""
    if not text:
        raise at.error((), "an empty value")
    for kind in (int, float):
        try:
            number = kind(text)
        except ValueError:
            continue
        if _is_number(number):
            return number
        raise at.error((), f"{text!r} is not a finite number")
    return {"true": True, "false": False}.get(text, text)


def _is_scalar(value: object) -> bool:
    return isinstance(value, bool | int | float | str) and value == value  # not NaN


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _is_count(value: object, low: int = 1) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= low
