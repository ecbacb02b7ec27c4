"""A sweep's results folded point by point: success rate and box RMS error over its seeds.

Reads ``results.csv`` (:mod:`groundstation.sweep.results`); the axes are the columns before
``seed``. Pure apart from reading the file; the figures are :mod:`groundstation.sweep.report`.
"""

from __future__ import annotations

import csv
import math
import statistics
from dataclasses import dataclass
from pathlib import Path

ERROR_KEY = "box_position_error_rms_m"


class SweepReportError(Exception):
    """The results cannot be reported on; one line for people."""


@dataclass(frozen=True, slots=True)
class PointSummary:
    """One point of the sweep over its flights (seeds).

    Attributes:
        values: the axes' cells, in the axes' order.
        flights: flights flown at the point.
        success_rate: the share of them that succeeded (0 to 1).
        error_rms_m: mean over its flights of the box RMS position error (m); None if none
            has one (or the sweep did not keep it).
        error_std_m: the standard deviation of that error over its flights (m); 0 for one.
        reasons: the distinct reasons of its failed flights.
    """

    values: tuple[str, ...]
    flights: int
    success_rate: float
    error_rms_m: float | None
    error_std_m: float | None
    reasons: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class SweepSummary:
    """Every point of a sweep, and its axes.

    Attributes:
        axes: the axes' keys.
        levels: each axis's distinct values, in order (numbers by value).
        points: the points, in the order of the results.
        flights: rows in the results.
        errors: flights that ended in an error rather than a mission's end.
    """

    axes: tuple[str, ...]
    levels: tuple[tuple[str, ...], ...]
    points: tuple[PointSummary, ...]
    flights: int
    errors: int


def read_summary(folder: Path) -> SweepSummary:
    """Fold ``folder/results.csv``.

    Raises:
        SweepReportError: no readable results with at least one flight.
    """
    path = folder / "results.csv"
    try:
        with path.open(newline="") as file:
            rows = list(csv.DictReader(file))
            header = list(rows[0]) if rows else []
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise SweepReportError(f"{path}: cannot be read ({exc})") from None
    if not rows or "seed" not in header:
        raise SweepReportError(f"{path}: no flights in it (is it a sweep's folder?)")
    axes = tuple(header[: header.index("seed")])
    grouped: dict[tuple[str, ...], list[dict[str, str]]] = {}
    for row in rows:
        grouped.setdefault(tuple(row[axis] for axis in axes), []).append(row)
    points = tuple(_point(values, group) for values, group in grouped.items())
    levels = tuple(ordered({p.values[i] for p in points}) for i in range(len(axes)))
    errors = sum(row.get("exit_code") not in ("0", "1") for row in rows)
    return SweepSummary(axes, levels, points, len(rows), errors)


def ordered(cells: set[str]) -> tuple[str, ...]:
    """Cells sorted by value if they are all numbers, else as text."""
    numbers = {cell: _number(cell) for cell in cells}
    if all(value is not None for value in numbers.values()):
        return tuple(sorted(cells, key=lambda cell: numbers[cell]))  # type: ignore[arg-type,return-value]
    return tuple(sorted(cells))


def ranked(points: tuple[PointSummary, ...]) -> list[PointSummary]:
    """Best first: the highest success rate, then the smallest box error (none: last)."""
    return sorted(
        points,
        key=lambda p: (-p.success_rate, math.inf if p.error_rms_m is None else p.error_rms_m),
    )


def _point(values: tuple[str, ...], rows: list[dict[str, str]]) -> PointSummary:
    succeeded = [row["success"] == "true" for row in rows]
    errors = [e for e in (_number(row.get(ERROR_KEY, "")) for row in rows) if e is not None]
    mean = statistics.fmean(errors) if errors else None
    spread = statistics.pstdev(errors) if errors else None
    reasons = tuple(
        sorted({row["reason"] for row, ok in zip(rows, succeeded, strict=True) if not ok})
    )
    return PointSummary(values, len(rows), sum(succeeded) / len(rows), mean, spread, reasons)


def _number(cell: str) -> float | None:
    try:
        value = float(cell)
    except ValueError:
        return None
    return value if math.isfinite(value) else None
