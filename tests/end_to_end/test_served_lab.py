"""The real drivers end to end: `catenary sim serve` in one process, `catenary fly --fleet
crazyflie` in another — unmodified cflib over CRTP/UDP, unmodified libmotioncapture over
NatNet, nothing shared but loopback sockets.

These fly in real time (a hover is ~25 s), so they are slow tests; they use the default
served ports (19850-19851, 1510-1511), so they must not run in parallel with each other.
"""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.end_to_end.log_check import assert_logged_every_tick

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
CATENARY = [sys.executable, "-m", "groundstation.cli"]
ON_FLOOR_M = 0.05


class ServedLab:
    """`catenary sim serve` running in a process of its own."""

    def __init__(self, mission: str, *extra: str) -> None:
        self.process = subprocess.Popen(
            [*CATENARY, "sim", "serve", f"missions/{mission}.yaml", *extra],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        deadline = time.monotonic() + 30.0
        lines = []
        assert self.process.stdout is not None
        while time.monotonic() < deadline:
            line = self.process.stdout.readline()
            assert line, f"sim serve ended: {self.process.stderr.read()}"  # type: ignore[union-attr]
            lines.append(line)
            if line.startswith("fly it:"):
                break
        self.banner = "".join(lines)
        self.output = ""

    def stop(self) -> str:
        """Ctrl-C it; what it printed after the banner."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
        out, err = self.process.communicate(timeout=30)
        assert self.process.returncode == 0, err
        self.output = out
        return out

    def final_height(self, name: str) -> float:
        match = re.search(rf"^{name}: .*ended at z (-?[\d.]+) m", self.output, re.MULTILINE)
        assert match, self.output
        return float(match.group(1))

    def ignored(self, name: str) -> int:
        match = re.search(rf"^{name}: \d+ datagrams in, (\d+) ignored", self.output, re.MULTILINE)
        assert match, self.output
        return int(match.group(1))


@pytest.fixture
def served() -> Iterator[list[ServedLab]]:
    labs: list[ServedLab] = []
    yield labs
    for lab in labs:
        if lab.process.poll() is None:
            lab.process.kill()
        lab.process.communicate(timeout=30)  # reaps it and closes its pipes


def _fly(mission: str, *extra: str, timeout: float) -> subprocess.CompletedProcess[str]:
    command = [*CATENARY, "fly", f"missions/{mission}.yaml", "--fleet", "crazyflie", "--headless"]
    return subprocess.run(
        [*command, *extra],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_hover_mission_succeeds_through_cflib_and_natnet(
    served: list[ServedLab], tmp_path: Path
) -> None:
    lab = ServedLab("hover")
    served.append(lab)
    assert "udp://127.0.0.1:19850" in lab.banner and "NatNet 4.1" in lab.banner
    metrics = tmp_path / "hover.json"
    flown = _fly("hover", "--metrics", str(metrics), "--no-log", timeout=120)
    lab.stop()
    assert flown.returncode == 0, flown.stdout[-2000:] + flown.stderr
    assert "udp://127.0.0.1:19850" in flown.stdout and "optitrack at 127.0.0.1" in flown.stdout
    data = json.loads(metrics.read_text())
    assert data["success"] is True
    assert [p["action"] for p in data["phases"]] == ["takeoff", "move", "move", "hold", "land"]
    assert all(p["success"] for p in data["phases"])
    assert data["ticks"] > 0.9 * 120 * data["duration_s"]  # clocked by the NatNet frames
    for name in ("cf1", "cf2"):
        assert lab.final_height(name) < ON_FLOOR_M
        assert lab.ignored(name) == 0


def test_a_lost_vehicle_makes_the_station_land_the_other_and_exit_1(
    served: list[ServedLab],
) -> None:
    lab = ServedLab("hover", "--close-link", "cf2@4")
    served.append(lab)
    flown = _fly("hover", "--no-log", timeout=120)
    lab.stop()
    assert flown.returncode == 1, flown.stdout[-2000:] + flown.stderr
    assert "link to cf2 lost" in flown.stdout
    assert "aborted by safety" in flown.stdout
    assert "cf2: " in lab.output and "link cut by the drill" in lab.output
    assert lab.final_height("cf1") < ON_FLOOR_M  # the station landed the one it still had


def test_drag_mission_completes_through_the_real_drivers(
    served: list[ServedLab], tmp_path: Path
) -> None:
    lab = ServedLab("drag_semicircle")
    served.append(lab)
    metrics = tmp_path / "drag.json"
    log = tmp_path / "drag.mcap"
    flown = _fly("drag_semicircle", "--metrics", str(metrics), "--log", str(log), timeout=180)
    lab.stop()
    assert flown.returncode == 0, flown.stdout[-3000:] + flown.stderr
    data = json.loads(metrics.read_text())
    assert data["success"] is True
    assert [p["action"] for p in data["phases"]] == ["takeoff", "drag", "land"]
    # The same controller as in-process (RMS ~0.03 m there), through radios and NatNet.
    assert data["box_position_error_rms_m"] < 0.1, data["box_position_error_rms_m"]
    # Every tick report of the Crazyflie driver reached the log (none failed to pack or encode).
    assert_logged_every_tick(flown.stdout, data)


def test_a_killed_lab_is_one_line_per_vehicle_never_a_cflib_traceback(
    served: list[ServedLab],
) -> None:
    # Before: cflib's link-error warning printed its receiver thread's traceback per vehicle.
    lab = ServedLab("hover")
    served.append(lab)
    command = [*CATENARY, "fly", "missions/hover.yaml", "--fleet", "crazyflie", "--headless"]
    fly = subprocess.Popen(
        [*command, "--no-log"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        assert fly.stdout is not None
        lines = []
        for line in fly.stdout:  # flying once the first move starts
            lines.append(line)
            if " move " in line:
                break
        assert lines and " move " in lines[-1], "".join(lines)
        lab.process.kill()  # the lab dies under the station: no goodbye on any socket
        out, err = fly.communicate(timeout=120)
    finally:
        fly.kill()
    assert fly.returncode == 1, out[-2000:] + err
    assert "aborted by safety" in out
    assert "Traceback" not in err and "Exception" not in err, err
    for name, port in (("cf1", 19850), ("cf2", 19851)):
        assert f"{name} (udp://127.0.0.1:{port}): link lost" in err, err
    assert all(line and not line[0].isspace() for line in err.splitlines()), err
