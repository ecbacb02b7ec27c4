"""``DIR/results.csv``: one row a flight, appended (and flushed) as each flight ends.

Columns: one per axis named by its key, ``seed``, ``success``, ``reason``, the kept
``--metrics`` keys by their names (lists and phases as JSON text, a missing value empty),
``exit_code`` (empty if the flight was killed for its timeout), ``wall_s`` and ``worker``.
A flight is known by its axes' cells and its seed: ``--resume`` skips flights whose row is
there, and a results file of other columns is refused rather than mixed.

Imports only the standard library and the sweep's value types.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Iterable
from pathlib import Path
from typing import TextIO

from groundstation.sweep.spec import Flight, Sweep
from groundstation.sweep.worker import FlightOutcome

RESULTS = "results.csv"
FlightKey = tuple[str, ...]


class ResultsError(Exception):
    """The results folder cannot take this sweep's rows; one line for people."""


def columns(sweep: Sweep) -> list[str]:
    """The header of the sweep's results."""
    metrics = [key for key in sweep.metrics if key != "success"]
    return [axis.key for axis in sweep.axes] + [
        "seed", "success", "reason", *metrics, "exit_code", "wall_s", "worker",
    ]  # fmt: skip


def cell(value: object) -> str:
    """A value as the results write it: numbers round-trip (``repr``), lists and mappings as
    JSON, booleans ``true``/``false``, None empty."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list | dict | tuple):
        return json.dumps(value, allow_nan=False)
    return str(value)


def flight_key(flight: Flight) -> FlightKey:
    """The cells that name a flight in the results: its axes' values and its seed."""
    return (*(cell(value) for value in flight.point), str(flight.seed))


def row(sweep: Sweep, outcome: FlightOutcome) -> list[str]:
    """The results row of a flight's outcome."""
    metrics = outcome.metrics or {}
    kept = [cell(metrics.get(key)) for key in sweep.metrics if key != "success"]
    return [
        *flight_key(outcome.flight), cell(outcome.success), outcome.reason, *kept,
        cell(outcome.exit_code), f"{outcome.wall_s:.3f}", outcome.worker,
    ]  # fmt: skip


def done_flights(path: Path, header: list[str], axes: int) -> set[FlightKey]:
    """The flights already in the results file at ``path`` (none if there is no file).

    Raises:
        ResultsError: the file's header is not ``header`` or it cannot be read.
    """
    try:
        with path.open(newline="") as file:
            rows = list(csv.reader(file))
    except FileNotFoundError:
        return set()
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ResultsError(f"{path}: cannot be read ({exc})") from None
    if not rows:
        return set()
    if rows[0] != header:
        raise ResultsError(f"{path}: its columns are not this sweep's; give another -o folder")
    return {tuple(r[: axes + 1]) for r in rows[1:] if len(r) == len(header)}


class ResultsWriter:
    """Appends rows to the results file, writing its header if the file is new or empty."""

    def __init__(self, path: Path, header: list[str]) -> None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fresh = not path.exists() or path.stat().st_size == 0
            self._file: TextIO = path.open("a", newline="")
        except OSError as exc:
            raise ResultsError(f"{path}: cannot be written ({exc.strerror})") from None
        self._writer = csv.writer(self._file)
        if fresh:
            self.write([header])

    def write(self, rows: Iterable[list[str]]) -> None:
        """Append ``rows`` and flush them to the file."""
        self._writer.writerows(rows)
        self._file.flush()

    def close(self) -> None:
        self._file.close()
