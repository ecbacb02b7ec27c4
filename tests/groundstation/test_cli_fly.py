"""`catenary fly` end to end through the real command line: exit codes, metrics, Ctrl-C."""

from __future__ import annotations

import json
import math
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
CATENARY = [sys.executable, "-m", "groundstation.cli"]

KEYS = {
    "success",
    "duration_s",
    "phases",
    "box_position_error_rms_m",
    "box_position_error_mean_m",
    "box_yaw_error_rms_rad",
    "box_tilt_max_rad",
    "box_faces_rolled",
    "ticks",
    "missed_ticks",
    "tick_compute_p50_ms",
    "tick_compute_p99_ms",
    "real_time_factor",
}


def fly(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*CATENARY, "fly", *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout
    )


def test_fly_roll_writes_metrics_and_exits_0(tmp_path: Path) -> None:
    metrics = tmp_path / "metrics.json"
    log = tmp_path / "roll.mcap"
    result = fly(
        "missions/roll.yaml",
        "--speed",
        "max",
        "--headless",
        "--metrics",
        str(metrics),
        "--log",
        str(log),
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "step 2/3 roll" in result.stdout and "mission succeeded" in result.stdout
    data = json.loads(metrics.read_text())
    assert set(data) >= KEYS
    assert data["success"] is True
    assert [p["action"] for p in data["phases"]] == ["takeoff", "roll", "land"]
    assert data["ticks"] > 1000 and data["missed_ticks"] == 0
    # One face rolled: a quarter turn about the pivot edge, as the paper reports it.
    assert data["box_faces_rolled"] == 1
    assert data["box_tilt_max_rad"] == pytest.approx(math.pi / 2, abs=0.03)
    assert re.search(r"^faces rolled +1$", result.stdout, re.MULTILINE)
    assert data["tick_compute_p99_ms"] < 8.3
    assert log.exists() and not log.with_name(log.name + ".part").exists()
    assert f"log: {log}" in result.stdout


def test_metrics_go_into_a_directory_made_for_them(tmp_path: Path) -> None:
    # The flag check accepts a parent still to be made, so the writer must make it: it used to
    # fly the whole mission and then fail (exit 2) on the missing directory.
    metrics = tmp_path / "new" / "dir" / "hover.json"
    result = fly("missions/hover.yaml", "--speed", "max", "--headless", "--no-log",
                 "--metrics", str(metrics))  # fmt: skip
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr
    assert json.loads(metrics.read_text())["success"] is True


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["missing.yaml"], "error: missing.yaml: no such file"),
        # No `catenary sim serve` (nor a lab) listening: the mocap is named, nothing is armed.
        (
            ["missions/roll.yaml", "--fleet", "crazyflie"],
            "error: optitrack at 127.0.0.1: connection refused",
        ),
        (
            ["missions/roll.yaml", "--fleet", "mavlink"],
            "error: optitrack at 127.0.0.1: connection refused",
        ),
        (["missions/roll.yaml", "--speed", "fast"], "'fast' is not realtime, max or a number"),
    ],
)
def test_bad_input_exits_2_with_one_line(args: list[str], message: str) -> None:
    result = fly(*args, "--headless", "--no-log")
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr


def test_ctrl_c_lands_then_exits_130_with_a_finished_log(tmp_path: Path) -> None:
    log = tmp_path / "hover.mcap"
    process = subprocess.Popen(
        [*CATENARY, "fly", "missions/hover.yaml", "--headless", "--log", str(log)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert process.stdout is not None
        seen = []
        for line in process.stdout:  # wait for the flight, not for the clock (a loaded CI)
            seen.append(line)
            if "taking_off" in line:
                break
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=60)
        out = "".join(seen) + out
    finally:
        process.kill()
    assert process.returncode == 130, out + err
    assert "aborting: interrupted by the user" in out
    assert next(line for line in out.splitlines() if line.startswith("interrupted"))
    info = subprocess.run(
        [*CATENARY, "log", "info", str(log)], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert info.returncode == 0 and "CRASHED" not in info.stdout
    assert "aborting: interrupted by the user" in info.stdout
