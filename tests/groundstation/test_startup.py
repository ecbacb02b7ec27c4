"""What `catenary` imports before it answers: its start-up (the issue asks for the first line
within 0.3 s).

Each command runs in a fresh interpreter under a probe that writes the heavy modules loaded
so far to a report file, either at the command's first write to stdout (and ends the process
there: a flight is not flown) or when the command returns. No wall time is asserted — a loaded
CI machine has none to spare — but the import set is what the time is made of: PyBullet, scipy
and viser alone take a second or more to import. bench/startup.py measures the time.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from tests.groundstation.logs.test_recover import write_flight

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("pybullet", "scipy", "viser", "cflib", "pymavlink", "motioncapture", "matplotlib", "dask")
"""Third-party modules that take long to import and that only some commands need."""
SIMULATOR = ("sim",)
"""The simulated lab (its world is built with PyBullet)."""
MISSION_FILES = ("numpy", "pydantic", "yaml")
"""What reading a mission file needs; ``--version`` needs none of it."""
MISSIONS = sorted(path.name for path in (ROOT / "missions").glob("*.yaml"))

PROBE = """
import json, os, sys

report, at, watched, argv = sys.argv[1], sys.argv[2], json.loads(sys.argv[3]), sys.argv[4:]
first_line = None


def dump():
    loaded = sorted(name for name in watched if name in sys.modules)
    with open(report, "w") as file:
        json.dump({"first_line": first_line, "loaded": loaded}, file)


class FirstLine:
    def write(self, text):
        global first_line
        first_line = text
        dump()
        os._exit(0)

    def flush(self):
        pass


if at == "first-line":
    sys.stdout = FirstLine()
from groundstation.cli import main

try:
    code = main(argv)
finally:
    dump()
sys.exit(code)
"""


def loaded_by(argv: list[str], at: str, watched: tuple[str, ...], tmp_path: Path) -> dict[str, Any]:
    """``catenary ARGV`` in a fresh interpreter: which of ``watched`` it had imported ``at``
    its first line on stdout or at its end, and that first line."""
    report = tmp_path / "report.json"
    result = subprocess.run(
        [sys.executable, "-c", PROBE, str(report), at, json.dumps(watched), *argv],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert report.exists(), result.stdout + result.stderr
    return json.loads(report.read_text())


@pytest.mark.parametrize("flags", [["--headless"], []], ids=["headless", "dashboard"])
def test_fly_says_what_flies_before_importing_the_simulator(
    flags: list[str], tmp_path: Path
) -> None:
    # Before: the line came after PyBullet, scipy and the lab's world (and viser, with the
    # dashboard), about a second after the command started.
    argv = ["fly", "missions/drag_semicircle.yaml", "--speed", "max", "--no-log", *flags]
    report = loaded_by(argv, "first-line", HEAVY + SIMULATOR, tmp_path)
    assert report["first_line"] == "flying drag_semicircle in the simulated lab (speed max, seed 0)"
    assert report["loaded"] == []


@pytest.mark.slow
def test_a_headless_flight_in_the_simulated_lab_imports_only_pybullet(tmp_path: Path) -> None:
    # Before: scipy too, for the rotations that lay the cable along its first shape.
    argv = ["fly", "missions/hover.yaml", "--headless", "--speed", "max", "--quiet", "--no-log"]
    report = loaded_by(argv, "end", HEAVY, tmp_path)
    assert report["loaded"] == ["pybullet"]


@pytest.mark.parametrize("mission", MISSIONS)
def test_check_imports_nothing_heavy(mission: str, tmp_path: Path) -> None:
    report = loaded_by(["check", f"missions/{mission}"], "end", HEAVY + SIMULATOR, tmp_path)
    assert report["loaded"] == []


def test_version_imports_not_even_the_mission_files_modules(tmp_path: Path) -> None:
    report = loaded_by(["--version"], "end", HEAVY + SIMULATOR + MISSION_FILES, tmp_path)
    assert report["loaded"] == []


def test_log_info_imports_nothing_heavy(tmp_path: Path) -> None:
    log = tmp_path / "flight.mcap"
    write_flight(log)
    report = loaded_by(["log", "info", str(log)], "end", HEAVY + SIMULATOR, tmp_path)
    assert report["loaded"] == []


THREADS_AFTER = """
import os, sys
from groundstation import cli

cli.main(sys.argv[1:])
import numpy  # loaded by reading the mission already; here to say what the count is after
print(len(os.listdir("/proc/self/task")), os.environ["OPENBLAS_NUM_THREADS"])
"""


def _threads_after_check(environment: dict[str, str]) -> tuple[int, str]:
    """The process's threads after `catenary check`, and OPENBLAS_NUM_THREADS then."""
    done = subprocess.run(
        [sys.executable, "-c", THREADS_AFTER, "check", "missions/hover.yaml"],
        cwd=ROOT,
        env=environment,
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    threads, setting = done.stdout.split()[-2:]
    return int(threads), setting


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="counts threads in /proc")
def test_numpy_s_blas_runs_no_threads_of_its_own(monkeypatch: pytest.MonkeyPatch) -> None:
    # Each extra OpenBLAS thread spins ~0.1 s of CPU once numpy loads, never given work.
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    assert _threads_after_check(dict(os.environ)) == (1, "1")


def test_a_user_s_blas_thread_count_is_kept(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    assert _threads_after_check(dict(os.environ))[1] == "2"
