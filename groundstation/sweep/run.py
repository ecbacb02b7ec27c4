"""Fly a validated sweep on a pool and write each flight's row as it comes.

Every flight not yet in the results (all of them without ``--resume``) is submitted at once;
the pool decides what flies when. Each outcome is written to ``results.csv`` the moment it
arrives (and its log to ``logs/`` if asked), so an interrupted or crashed sweep keeps every
finished row. A future that fails instead of returning an outcome (a Dask worker killed under
the flight, a lost connection) becomes a row with its error; the sweep goes on.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from groundstation.sweep.pools import Pool
from groundstation.sweep.progress import ProgressBar
from groundstation.sweep.results import (
    RESULTS,
    ResultsError,
    ResultsWriter,
    columns,
    done_flights,
    flight_key,
    row,
)
from groundstation.sweep.spec import Flight, Sweep
from groundstation.sweep.worker import FlightJob, FlightOutcome

LOGS = "logs"


@dataclass(frozen=True, slots=True)
class SweepRun:
    """What a run of a sweep did.

    Attributes:
        flown: flights flown in this run (rows written).
        skipped: flights already in the results (``--resume``).
        failed: flights flown that did not succeed (failed missions and errors alike).
        errors: flights that ended in an error (crash, timeout, lost worker), not a mission's
            end.
    """

    flown: int
    skipped: int
    failed: int
    errors: int


def log_name(flight: Flight) -> str:
    """The file name of a flight's kept log: ``point0003-seed1.mcap``."""
    return f"point{flight.index:04d}-seed{flight.seed}.mcap"


def run_sweep(
    sweep: Sweep, out: Path, pool: Pool, *, resume: bool = False, keep_logs: bool = False
) -> SweepRun:
    """Fly every flight of ``sweep`` not yet in ``out/results.csv`` on ``pool``.

    Raises:
        ResultsError: the results exist and ``resume`` is not set, or are of another sweep.
        KeyboardInterrupt: the user stopped the sweep (every finished row is written).
    """
    header = columns(sweep)
    path = out / RESULTS
    if not resume and path.exists() and path.stat().st_size > 0:
        raise ResultsError(f"{path} exists: --resume to go on with it, or give another -o")
    done = done_flights(path, header, len(sweep.axes)) if resume else set()
    todo = [flight for flight in sweep.flights if flight_key(flight) not in done]
    writer = ResultsWriter(path, header)
    progress = ProgressBar(len(sweep.flights), len(sweep.flights) - len(todo))
    failed = errors = 0
    try:
        futures = {
            pool.submit(FlightJob(flight, sweep.speed, sweep.timeout_s, keep_logs)): flight
            for flight in todo
        }
        for future in pool.as_completed(futures):
            outcome = _outcome(future, futures[future])
            writer.write([row(sweep, outcome)])
            if outcome.log is not None:
                (out / LOGS).mkdir(exist_ok=True)
                (out / LOGS / log_name(outcome.flight)).write_bytes(outcome.log)
            failed += not outcome.success
            errors += outcome.exit_code not in (0, 1)
            progress.update(not outcome.success)
    except BaseException:
        pool.stop()
        raise
    finally:
        progress.end()
        writer.close()
    return SweepRun(len(todo), len(sweep.flights) - len(todo), failed, errors)


def _outcome(future: Any, flight: Flight) -> FlightOutcome:
    """The flight's outcome, or an outcome saying why the pool could not give one."""
    try:
        return future.result()
    except Exception as exc:  # the worker died under it, the cluster went away, ...
        text = str(exc).splitlines()[0] if str(exc) else ""
        reason = f"worker lost: {type(exc).__name__}" + (f": {text}" if text else "")
        return FlightOutcome(flight, None, False, reason, None, 0.0, "")
