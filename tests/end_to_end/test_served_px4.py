"""The MAVLink driver end to end: `catenary sim serve --protocol mavlink` in one process,
`catenary fly` with the mission's `driver: mavlink` in another — unmodified pymavlink over
UDP, unmodified libmotioncapture over NatNet, nothing shared but loopback sockets.

Every port is chosen free at run time (bound to port 0 and released), so these run beside the
CRTP tests and each other. They fly in real time, so they are slow tests. They wait on what the
processes print (a phase, a vehicle's words), never on a fixed sleep.
"""

from __future__ import annotations

import json
import queue
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from tests.end_to_end.log_check import assert_logged_every_tick
from tests.end_to_end.px4_lab import free_udp_port, px4_mission

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
CATENARY = [sys.executable, "-m", "groundstation.cli"]
ON_FLOOR_M = 0.05


class Px4Lab:
    """`catenary sim serve --protocol mavlink` on free ports, and the mission that flies it."""

    def __init__(self, mission: str, tmp_path: Path, *extra: str) -> None:
        self.vehicle_port = free_udp_port(2)
        self.command_port = free_udp_port()
        self.data_port = free_udp_port()
        out = tmp_path / f"{mission}-px4.yaml"
        self.mission = px4_mission(mission, out, self.vehicle_port, self.command_port)
        self.process = subprocess.Popen(
            [
                *CATENARY, "sim", "serve", str(self.mission), "--protocol", "mavlink",
                "--mavlink-port", str(self.vehicle_port),
                "--natnet-command-port", str(self.command_port),
                "--natnet-data-port", str(self.data_port), *extra,
            ],
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        self.lines: list[str] = []
        self._queue: queue.Queue[str] = queue.Queue()
        self._pumping = threading.Thread(target=self._pump, daemon=True)
        self._pumping.start()
        self.read_until(lambda line: line.startswith("fly it:"), 60.0)
        self.output = ""

    def _pump(self) -> None:
        """Its stdout, line by line, into the queue (a blocking read must not hang a test)."""
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self._queue.put(line)
        self._queue.put("")  # it ended

    def read_until(self, done: Callable[[str], bool], timeout_s: float) -> str:
        """Read its stdout until a line satisfies ``done``; that line."""
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            try:
                line = self._queue.get(timeout=left)
            except queue.Empty:
                break
            assert line, f"sim serve ended: {''.join(self.lines)}"
            self.lines.append(line)
            if done(line):
                return line
        raise AssertionError(f"not printed within {timeout_s} s: {''.join(self.lines)}")

    def fly(self, *extra: str, timeout: float = 180) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [*CATENARY, "fly", str(self.mission), "--headless", *extra],
            cwd=ROOT, capture_output=True, text=True, timeout=timeout,
        )  # fmt: skip

    def stop(self) -> str:
        """Ctrl-C it; everything it printed."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
        self.process.wait(timeout=30)
        err = self.process.stderr.read()  # type: ignore[union-attr]
        assert self.process.returncode == 0, err
        while (line := self._queue.get(timeout=10)) != "":
            self.lines.append(line)
        self.close_pipes()
        self.output = "".join(self.lines)
        return self.output

    def close_pipes(self) -> None:
        """Once it has ended: the reader thread done, both pipes closed."""
        self._pumping.join(timeout=10)
        for pipe in (self.process.stdout, self.process.stderr):
            if pipe is not None:
                pipe.close()

    def final(self, name: str) -> tuple[float, bool, int]:
        """Where a vehicle ended (z, m), whether still armed, and the datagrams it ignored."""
        pattern = rf"^{name}: \d+ datagrams in, (\d+) ignored as unusable, (armed|disarmed); "
        match = re.search(pattern + r"ended at z (-?[\d.]+) m", self.output, re.MULTILINE)
        assert match, self.output
        return float(match.group(3)), match.group(2) == "armed", int(match.group(1))

    def said(self, name: str, words: str) -> bool:
        return f"{name}: {words}" in self.output


@pytest.fixture
def labs() -> Iterator[list[Px4Lab]]:
    started: list[Px4Lab] = []
    yield started
    for lab in started:
        if lab.process.poll() is None:
            lab.process.kill()
        lab.process.wait(timeout=30)
        lab.close_pipes()


def test_hover_flies_over_mavlink_with_the_crazyflie_paths_figures(
    labs: list[Px4Lab], tmp_path: Path
) -> None:
    lab = Px4Lab("hover", tmp_path)
    labs.append(lab)
    assert f"udpout:127.0.0.1:{lab.vehicle_port}  (PX4, MAVLink 2" in "".join(lab.lines)
    metrics = tmp_path / "hover.json"
    flown = lab.fly("--metrics", str(metrics), "--no-log")
    lab.stop()
    assert flown.returncode == 0, flown.stdout[-2000:] + flown.stderr
    assert f"udpout:127.0.0.1:{lab.vehicle_port}" in flown.stdout
    data = json.loads(metrics.read_text())
    assert data["success"] is True
    assert [p["action"] for p in data["phases"]] == ["takeoff", "move", "move", "hold", "land"]
    assert all(p["success"] for p in data["phases"])
    assert data["ticks"] > 0.9 * 120 * data["duration_s"]  # clocked by the NatNet frames
    for name in ("cf1", "cf2"):
        height, armed, ignored = lab.final(name)
        assert height < ON_FLOOR_M and not armed and ignored == 0
        assert lab.said(name, "armed by command")


def test_drag_semicircle_completes_over_mavlink(labs: list[Px4Lab], tmp_path: Path) -> None:
    lab = Px4Lab("drag_semicircle", tmp_path)
    labs.append(lab)
    metrics = tmp_path / "drag.json"
    log = tmp_path / "drag.mcap"
    flown = lab.fly("--metrics", str(metrics), "--log", str(log), timeout=240)
    lab.stop()
    assert flown.returncode == 0, flown.stdout[-3000:] + flown.stderr
    data = json.loads(metrics.read_text())
    assert data["success"] is True
    assert [p["action"] for p in data["phases"]] == ["takeoff", "drag", "land"]
    # The figure the Crazyflie path meets (tests/end_to_end/test_served_lab.py).
    assert data["box_position_error_rms_m"] < 0.1, data["box_position_error_rms_m"]
    # Every tick report of the PX4 driver reached the log (none failed to pack or encode).
    assert_logged_every_tick(flown.stdout, data)


def test_a_cut_link_makes_the_station_land_the_other_and_exit_1(
    labs: list[Px4Lab], tmp_path: Path
) -> None:
    lab = Px4Lab("hover", tmp_path, "--close-link", "cf2@1.5")  # in the climb
    labs.append(lab)
    flown = lab.fly("--no-log")
    lab.stop()
    assert flown.returncode == 1, flown.stdout[-2000:] + flown.stderr
    assert "link to cf2 lost" in flown.stdout and "aborted by safety" in flown.stdout
    assert f"cf2 (udpout:127.0.0.1:{lab.vehicle_port + 1}): link lost" in flown.stderr
    assert "link cut by the drill" in lab.output
    height, armed, _ = lab.final("cf1")
    assert height < ON_FLOOR_M and not armed  # the station landed the one it still had


def test_a_killed_station_leaves_the_vehicles_to_their_failsafe_which_lands_them(
    labs: list[Px4Lab], tmp_path: Path
) -> None:
    lab = Px4Lab("hover", tmp_path)
    labs.append(lab)
    fly = subprocess.Popen(
        [*CATENARY, "fly", str(lab.mission), "--headless", "--no-log"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert fly.stdout is not None
        for line in fly.stdout:  # flying once the first move starts
            if " move " in line:
                break
        fly.kill()  # SIGKILL: no landing, no goodbye
        fly.communicate(timeout=30)
        landed: set[str] = set()  # each vehicle's own words, in whichever order they come
        while landed != {"cf1", "cf2"}:
            line = lab.read_until(lambda line: line.endswith(": landed: disarmed\n"), 60.0)
            landed.add(line.split(":", 1)[0])
    finally:
        fly.kill()
    lab.stop()
    for name in ("cf1", "cf2"):  # hold first, then land: PX4's order
        said = lab.output
        holding = said.index(f"{name}: failsafe: offboard signal lost, holding")
        assert holding < said.index(f"{name}: failsafe: landing")
        height, armed, _ = lab.final(name)
        assert height < ON_FLOOR_M and not armed


@pytest.mark.parametrize(
    ("drop", "words"),
    [
        (
            "cf1:setpoints",
            "failed before take-off: cf1: OFFBOARD refused by the vehicle: temporarily "
            "rejected (mode change denied: no offboard signal); nothing flew",
        ),
        (
            "cf1:mocap",
            "failed before take-off: the onboard estimator of cf1 did not settle on the mocap",
        ),
    ],
    ids=["offboard-refused-no-stream", "no-estimate-no-arming"],
)
def test_a_refusal_before_take_off_is_one_line_exit_1_and_nothing_armed(
    labs: list[Px4Lab], tmp_path: Path, drop: str, words: str
) -> None:
    lab = Px4Lab("hover", tmp_path, "--drop", drop)
    labs.append(lab)
    flown = lab.fly("--no-log", timeout=120)
    lab.stop()
    assert flown.returncode == 1, flown.stdout[-2000:] + flown.stderr
    assert words in flown.stdout, flown.stdout[-2000:]
    assert "Traceback" not in flown.stderr
    for name in ("cf1", "cf2"):
        assert not lab.said(name, "armed by command"), lab.output
        assert not lab.final(name)[1]
