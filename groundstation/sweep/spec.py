"""What a sweep is: its axes, how points are drawn from them, the flights they make.

A point gives every axis one value; a flight is a point flown with one seed. Grid sampling
takes every combination of the axes' values (first axis slowest); random sampling draws
``count`` points with its own seed, continuously inside a range (log-uniformly inside a log
range) and among the values of a list.

Pure: frozen dataclasses and functions, no I/O.
"""

from __future__ import annotations

import itertools
import math
import random
from dataclasses import dataclass
from typing import Literal

from groundstation.mission.source import Path_

Value = bool | int | float | str
"""A value an axis gives its mission key (a YAML scalar)."""


@dataclass(frozen=True, slots=True)
class Axis:
    """One varied mission key.

    Attributes:
        key: the dotted mission key, as written (``plan[1].contact.height_m``); names the
            results' column.
        path: the same key as a path of mapping keys and list indices.
        values: the values of a grid (a list as written; a range's ``count`` points).
        low: a range's first value (None for a list).
        high: a range's last value (None for a list).
        log: whether the range is logarithmic (values evenly spaced in log).
    """

    key: str
    path: Path_
    values: tuple[Value, ...]
    low: float | None = None
    high: float | None = None
    log: bool = False

    def draw(self, rng: random.Random) -> Value:
        """A value drawn at random: uniform in a range (in log for a log range), else one of
        the listed values."""
        if self.low is None or self.high is None:
            return rng.choice(self.values)
        if self.log:
            return math.exp(rng.uniform(math.log(self.low), math.log(self.high)))
        return rng.uniform(self.low, self.high)


def linspace(low: float, high: float, count: int) -> tuple[float, ...]:
    """``count`` values evenly spaced from ``low`` to ``high`` inclusive (numpy's linspace)."""
    if count == 1:
        return (low,)
    step = (high - low) / (count - 1)
    return tuple(high if i == count - 1 else low + i * step for i in range(count))


def logspace(low: float, high: float, count: int) -> tuple[float, ...]:
    """``count`` values from ``low`` to ``high`` inclusive, evenly spaced in log (both > 0)."""
    exponents = linspace(math.log(low), math.log(high), count)
    ends = {0: low, count - 1: high}
    return tuple(ends.get(i, math.exp(e)) for i, e in enumerate(exponents))


@dataclass(frozen=True, slots=True)
class Sampling:
    """How points are drawn: every combination (``grid``) or ``count`` at random with ``seed``."""

    kind: Literal["grid", "random"] = "grid"
    count: int = 0
    seed: int = 0


Point = tuple[Value, ...]
"""One value per axis, in the axes' order."""


def points(axes: tuple[Axis, ...], sampling: Sampling) -> tuple[Point, ...]:
    """The sweep's points, in a fixed order (the same file gives the same points)."""
    if sampling.kind == "grid":
        return tuple(itertools.product(*(axis.values for axis in axes)))
    rng = random.Random(sampling.seed)
    return tuple(tuple(axis.draw(rng) for axis in axes) for _ in range(sampling.count))


@dataclass(frozen=True, slots=True)
class Flight:
    """One flight of a sweep: a point of the axes and a seed, its mission ready to fly.

    Attributes:
        index: the point's number (0-based) in the sweep's order.
        point: the axes' values.
        seed: the seed of the simulated mocap noise (``catenary fly --seed``).
        mission_yaml: the overridden mission, validated, as the text ``catenary fly`` reads.
    """

    index: int
    point: Point
    seed: int
    mission_yaml: str


@dataclass(frozen=True, slots=True)
class Sweep:
    """A validated sweep: the flights to fly and how.

    Attributes:
        name: names the default output folder.
        file: the sweep file (or the mission file of a ``--vary`` sweep), for messages.
        axes: the varied keys, in the results' column order.
        flights: every flight, point by point, seeds within a point.
        speed: ``catenary fly --speed``: None for max, else a factor of real time.
        timeout_s: wall seconds a flight may take before it is stopped and counted failed.
        metrics: the ``--metrics`` keys kept in the results, in order.
    """

    name: str
    file: str
    axes: tuple[Axis, ...]
    flights: tuple[Flight, ...]
    speed: float | None
    timeout_s: float
    metrics: tuple[str, ...]
