"""One flight of a sweep, flown where a worker runs it: ``catenary fly`` in its own process.

:func:`run_flight` writes the flight's mission to a scratch folder and runs exactly
``catenary fly MISSION --seed S --speed max --headless --quiet --metrics M.json`` (``--log``
if the log is kept) as a child process of the worker, with the Python that runs the worker.
So a flight is the flight ``catenary fly`` flies — one code path — and a flight that
crashes, hangs past its timeout or dies by a signal ends its own process, not the worker's:
it comes back as an outcome with its error. The function is top-level and its argument and
result are plain frozen dataclasses, so a ``concurrent.futures`` thread or a Dask worker on
another machine can run it.

Imports only the standard library and the sweep's value types.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from groundstation.sweep.spec import Flight

TAIL_CHARS = 300
"""How much of a crashed flight's last stderr line its outcome keeps."""


@dataclass(frozen=True, slots=True)
class FlightJob:
    """A flight and how to fly it.

    Attributes:
        flight: the point, the seed and the mission text.
        speed: ``--speed``: None for max, else a factor of real time.
        timeout_s: wall seconds before the flight's process is killed.
        keep_log: whether to record the flight's MCAP log and send it back.
    """

    flight: Flight
    speed: float | None
    timeout_s: float
    keep_log: bool = False


@dataclass(frozen=True, slots=True)
class FlightOutcome:
    """What became of a flight.

    Attributes:
        flight: the flight flown (its mission text too).
        exit_code: ``catenary fly``'s exit code; None if it was killed for its timeout or
            never ran.
        success: whether the mission succeeded (its metrics' ``success``).
        reason: the flight's last line (``completed: every step done``), or what went wrong.
        metrics: ``--metrics`` as written by the flight; None if it wrote none.
        wall_s: wall seconds the flight's process ran.
        worker: who flew it (the Dask worker's address, or the local slot).
        log: the flight's MCAP log if it was asked for and written.
    """

    flight: Flight
    exit_code: int | None
    success: bool
    reason: str
    metrics: dict[str, object] | None
    wall_s: float
    worker: str
    log: bytes | None = None


_children: set[subprocess.Popen[str]] = set()
_children_lock = threading.Lock()


def fly_command(mission: Path, job: FlightJob, metrics: Path, log: Path | None) -> list[str]:
    """The ``catenary fly`` command line of a flight (``python -m groundstation.cli``)."""
    speed = "max" if job.speed is None else f"{job.speed:g}"
    logging = ["--log", str(log)] if log is not None else ["--no-log"]
    return [
        sys.executable, "-m", "groundstation.cli", "fly", str(mission),
        "--seed", str(job.flight.seed), "--speed", speed, "--headless", "--quiet",
        "--metrics", str(metrics), *logging,
    ]  # fmt: skip


def run_flight(job: FlightJob) -> FlightOutcome:
    """Fly one flight in a child process; never raises for anything the flight does."""
    worker = _worker_name()
    with tempfile.TemporaryDirectory(prefix="catenary-sweep-") as scratch:
        folder = Path(scratch)
        mission = folder / "mission.yaml"
        mission.write_text(job.flight.mission_yaml)
        metrics_file = folder / "metrics.json"
        log_file = folder / "flight.mcap" if job.keep_log else None
        command = fly_command(mission, job, metrics_file, log_file)
        start = time.monotonic()
        code, out, err = _run(command, job.timeout_s)
        wall_s = time.monotonic() - start
        metrics = _read_json(metrics_file)
        log = log_file.read_bytes() if log_file is not None and log_file.exists() else None
    success = bool(metrics.get("success")) if metrics is not None else False
    reason = _reason(code, out, err, job.timeout_s)
    return FlightOutcome(job.flight, code, success, reason, metrics, wall_s, worker, log)


def stop_all() -> None:
    """Kill every flight this process is running (their outcomes come back as killed)."""
    with _children_lock:
        for child in _children:
            child.kill()


def _run(command: list[str], timeout_s: float) -> tuple[int | None, str, str]:
    """Exit code (None on timeout), stdout and stderr of ``command``."""
    child = subprocess.Popen(
        command,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # the sweep's Ctrl-C is the sweep's to handle, not the flight's
    )
    with _children_lock:
        _children.add(child)
    try:
        out, err = child.communicate(timeout=timeout_s)
        return child.returncode, out, err
    except subprocess.TimeoutExpired:
        child.kill()
        out, err = child.communicate()
        return None, out, err
    finally:
        with _children_lock:
            _children.discard(child)


def _reason(code: int | None, out: str, err: str, timeout_s: float) -> str:
    """The flight's own last line if it ended as flights end (0 or 1), else its error."""
    if code is None:
        return f"timeout: still flying after {timeout_s:g} s, killed"
    last_out = _last_line(out)
    if code in (0, 1) and last_out:
        return last_out
    if code < 0:
        return f"crashed: killed by {signal.Signals(-code).name}"
    last_err = _last_line(err)
    return f"crashed: exit {code}" + (f": {last_err[:TAIL_CHARS]}" if last_err else "")


def _last_line(text: str) -> str:
    lines = [line for line in text.splitlines() if line.strip()]
    return lines[-1].strip() if lines else ""


def _read_json(path: Path) -> dict[str, object] | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _worker_name() -> str:
    """The Dask worker's address when a Dask worker runs this, else host, process and slot."""
    if "distributed" in sys.modules:
        from distributed import get_worker

        try:
            return str(get_worker().address)
        except ValueError:  # not inside a Dask worker
            pass
    return f"local:{os.getpid()}:{threading.current_thread().name}"
