"""Helpers of the mission-file tests: shipped texts, edits, line lookups, result checks.

Malformed files are made by editing a shipped mission's text (or from small inline YAML), and
every expected line number is derived from the text that was written, never typed in.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from groundstation.mission import LoadedMission, MissionError, parse_mission
from groundstation.mission.plan import build_plan
from groundstation.mission.semantics import physics_warnings
from groundstation.mission.summary import describe_mission

ROOT = Path(__file__).resolve().parents[3]
MISSIONS = ROOT / "missions"
SHIPPED = sorted([*MISSIONS.glob("*.yaml"), *MISSIONS.glob("*.yml")])


# --------------------------------------------------------------------------------------------
# helpers


def mission_text(name: str) -> str:
    """The text of a shipped mission."""
    return (MISSIONS / f"{name}.yaml").read_text(encoding="utf-8")


def edit(text: str, old: str, new: str) -> str:
    """``text`` with its one occurrence of ``old`` replaced by ``new``."""
    assert text.count(old) == 1, f"{old!r} occurs {text.count(old)} times"
    return text.replace(old, new)


def line_of(text: str, needle: str, after: int = 0) -> int:
    """1-based number of the first line below line ``after`` that contains ``needle``."""
    for number, line in enumerate(text.splitlines(), start=1):
        if number > after and needle in line:
            return number
    raise AssertionError(f"{needle!r} not found below line {after}")


def step_line(text: str, index: int) -> int:
    """Line of the ``- action:`` that opens plan step ``index``."""
    line = line_of(text, "plan:")
    for _ in range(index + 1):
        line = line_of(text, "- action:", after=line)
    return line


def first_content_line(text: str) -> int:
    """Line of the first thing that is neither blank nor a comment."""
    for number, line in enumerate(text.splitlines(), start=1):
        if line.strip() and not line.lstrip().startswith("#"):
            return number
    raise AssertionError("no content")


def last_line(text: str) -> int:
    """Number of the file's last line."""
    return len(text.splitlines())


@dataclass(frozen=True)
class Result:
    """What `catenary check` did with one file."""

    code: int
    out: str
    err: str
    file: str


Check = Callable[..., Result]


def assert_error(result: Result, line: int | None, path: str, *fragments: str) -> str:
    """Exit 2, nothing on stdout, and exactly ``error: FILE:LINE: path: …`` on stderr."""
    assert result.code == 2, (result.code, result.out, result.err)
    assert result.out == ""
    assert result.err.endswith("\n"), repr(result.err)
    lines = result.err.splitlines()
    assert len(lines) == 1, f"stderr is not one line: {result.err!r}"
    where = result.file if line is None else f"{result.file}:{line}"
    prefix = f"error: {where}: {path}: " if path else f"error: {where}: "
    assert lines[0].startswith(prefix), f"\n  got      {lines[0]!r}\n  expected {prefix!r}…"
    message = lines[0][len(prefix) :]
    assert message.strip(), "the error says nothing"
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"
    return message


def assert_warnings(result: Result, *expected: tuple[int, str, str]) -> None:
    """Exit 0 with exactly the expected ``warning: FILE:LINE: path: …`` lines, then ``ok:``."""
    assert result.code == 0, result.err
    assert result.err == ""
    lines = result.out.splitlines()
    warnings = [line for line in lines if line.startswith("warning:")]
    assert len(warnings) == len(expected), warnings
    for warning, (line, path, fragment) in zip(warnings, expected, strict=True):
        prefix = f"warning: {result.file}:{line}: {path}: "
        assert warning.startswith(prefix), f"\n  got      {warning!r}\n  expected {prefix!r}…"
        assert fragment in warning[len(prefix) :], warning
    count = f"{len(expected)} warning" + ("" if len(expected) == 1 else "s")
    assert lines[-1] == f"ok: {result.file} is valid ({count})"


def loaded(text: str) -> LoadedMission:
    """Parse mission text that must be valid."""
    return parse_mission(text, "test.yaml")


HOVER = mission_text("hover")
DRAG = mission_text("drag_semicircle")
DRAG_ROLL = mission_text("drag_then_roll")
ROLL = mission_text("roll")


class TooSlowError(AssertionError):
    """A mission took longer to answer than it may."""


@contextmanager
def time_limit(cpu_s: float = 2.0, wall_s: float = 10.0) -> Iterator[None]:
    """Fail the block if it uses more than ``cpu_s`` of CPU time or ``wall_s`` of wall time.

    CPU time is what a hostile file could waste and does not grow when other processes load
    the machine; the looser wall-time bound catches blocking (a FIFO with no writer). Interval
    timers interrupt either, so a regression fails the test instead of stalling the suite.
    """

    def expire(signum: int, frame: object) -> None:
        clock = "CPU" if signum == signal.SIGPROF else "wall"
        raise TooSlowError(f"no answer within {cpu_s if clock == 'CPU' else wall_s} s {clock}")

    previous = {sig: signal.signal(sig, expire) for sig in (signal.SIGPROF, signal.SIGALRM)}
    signal.setitimer(signal.ITIMER_PROF, cpu_s)
    signal.setitimer(signal.ITIMER_REAL, wall_s)
    start = time.process_time()
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0.0)
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    used = time.process_time() - start
    assert used < cpu_s, f"answered after {used:.1f} s of CPU time"


def answer(text: str, file: str = "hostile.yaml") -> MissionError | None:
    """Check mission text as ``catenary check`` does, within :func:`time_limit`.

    Returns the MissionError (None for a valid mission) after asserting it is one line naming
    the file; any other exception, or a longer answer, fails the test.
    """
    error = None
    with time_limit():
        try:
            loaded_mission = parse_mission(text, file)
            build_plan(loaded_mission.mission)
            physics_warnings(loaded_mission)
            list(describe_mission(loaded_mission.mission))
        except MissionError as exc:
            error = exc
    if error is not None:
        message = str(error)
        assert len(message.splitlines()) == 1, message
        assert message.startswith(file), message
    return error


def run_catenary(*args: str) -> subprocess.CompletedProcess[str]:
    """The `catenary` command in a fresh interpreter, killed after 20 s (a hang fails)."""
    return subprocess.run(
        [sys.executable, "-m", "groundstation.cli", *args],
        capture_output=True,
        text=True,
        timeout=20,
        cwd=ROOT,
        check=False,
    )
