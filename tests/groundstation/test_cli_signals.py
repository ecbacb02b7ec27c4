"""Ctrl-C and SIGTERM at every stage of `catenary fly` and `catenary sim serve`, through the
real command line: exit 130 (0 for a serving lab asked to stop) with one line, never a
traceback or a death by signal, and whatever log exists closed readable.

"Right after the start" is observed, not slept for: the test waits until the process catches
SIGTERM (``SigCgt`` in /proc), which it does only once :func:`groundstation.cli.main` runs.
"""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc (Linux)"),
]

ROOT = Path(__file__).resolve().parents[2]
CATENARY = [sys.executable, "-m", "groundstation.cli"]


def catches_sigterm(pid: int) -> bool:
    """Whether process ``pid`` has a handler for SIGTERM (Python's default leaves none)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) & (1 << (signal.SIGTERM - 1)))
    return False


class Command:
    """`catenary ARGS` in a process of its own, read line by line."""

    def __init__(self, *args: str) -> None:
        self.process = subprocess.Popen(
            [*CATENARY, *args],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.lines: list[str] = []

    def wait_until_handled(self, timeout_s: float = 30.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not catches_sigterm(self.process.pid):
            assert self.process.poll() is None, self.process.communicate()
            assert time.monotonic() < deadline, "never caught SIGTERM"
            time.sleep(0.002)

    def wait_for_line(self, start: str, timeout_s: float = 60.0) -> None:
        """Read stdout until a line starting with ``start`` (a flight is tens of seconds)."""
        deadline = time.monotonic() + timeout_s
        assert self.process.stdout is not None
        while time.monotonic() < deadline:
            line = self.process.stdout.readline()
            assert line, f"ended early: {''.join(self.lines)}"
            self.lines.append(line)
            if line.startswith(start) or start in line:
                return
        raise AssertionError(f"no line with {start!r}: {''.join(self.lines)}")

    def signal(self, sig: int) -> tuple[int, str, str]:
        self.process.send_signal(sig)
        out, err = self.process.communicate(timeout=60)
        return self.process.returncode, "".join(self.lines) + out, err


@pytest.fixture
def commands() -> Iterator[list[Command]]:
    started: list[Command] = []
    yield started
    for command in started:
        if command.process.poll() is None:
            command.process.kill()
        command.process.communicate(timeout=30)


def log_is_readable(log: Path) -> str:
    info = subprocess.run(
        [*CATENARY, "log", "info", str(log)], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert info.returncode == 0, info.stderr
    assert "CRASHED" not in info.stdout
    return info.stdout


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("importing", [False, True], ids=["at-once", "while-importing"])
def test_an_early_signal_exits_130_with_one_line(
    sig: int, importing: bool, commands: list[Command], tmp_path: Path
) -> None:
    # Before: a KeyboardInterrupt traceback and death by SIGINT (-2), or -15 and no line.
    log = tmp_path / "early.mcap"
    fly = Command("fly", "missions/hover.yaml", "--headless", "--log", str(log))
    commands.append(fly)
    fly.wait_until_handled()
    if importing:
        # The first line comes once the mission is loaded, before the flight's heavy imports
        # (the station, PyBullet) and the lab's building: a sleep of a fixed time stopped
        # hitting them once start-up got faster.
        fly.wait_for_line("flying")
    code, out, err = fly.signal(sig)
    name = signal.Signals(sig).name
    assert code == 130, out + err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.startswith("interrupted")]
    assert lines and lines[0].startswith(f"interrupted by {name}"), err
    assert "takeoff" not in out  # nothing flew
    if log.exists():  # opened before the signal: closed readable
        log_is_readable(log)
    assert not log.with_name(log.name + ".part").exists()


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def test_sigterm_while_waiting_for_start_exits_130_with_a_closed_log(
    commands: list[Command], tmp_path: Path
) -> None:
    log = tmp_path / "waiting.mcap"
    port = str(_free_port())
    fly = Command("fly", "missions/hover.yaml", "--dashboard-port", port, "--log", str(log))
    commands.append(fly)
    fly.wait_for_line("dashboard: ")
    code, out, err = fly.signal(signal.SIGTERM)
    assert code == 130, out + err
    assert "Traceback" not in err
    assert "takeoff  takeoff" not in out  # never took off
    log_is_readable(log)


def test_sigterm_in_flight_lands_then_exits_130_with_a_closed_log(
    commands: list[Command], tmp_path: Path
) -> None:
    log = tmp_path / "flying.mcap"
    fly = Command("fly", "missions/hover.yaml", "--headless", "--log", str(log))
    commands.append(fly)
    fly.wait_for_line("move")  # the take-off is done, the first move under way
    code, out, err = fly.signal(signal.SIGTERM)
    assert code == 130, out + err
    assert "aborting: interrupted by the user" in out
    assert "Traceback" not in err
    assert "aborting: interrupted by the user" in log_is_readable(log)


def test_sim_serve_beyond_loopback_warns_and_stops_on_sigterm(commands: list[Command]) -> None:
    crtp, natnet = _free_port(), _free_port()
    serve = Command(
        "sim", "serve", "missions/hover.yaml", "--host", "0.0.0.0",
        "--crtp-port", str(crtp), "--natnet-command-port", str(natnet),
    )  # fmt: skip
    commands.append(serve)
    serve.wait_for_line("fly it:")
    code, out, err = serve.signal(signal.SIGTERM)
    assert code == 0, err
    assert "served " in out
    assert (
        "warning: the simulated lab listens on 0.0.0.0: anyone who can reach this machine on "
        "that network can fly the simulated vehicles" in err
    )


def test_sim_serve_on_loopback_does_not_warn(commands: list[Command]) -> None:
    crtp, natnet = _free_port(), _free_port()
    serve = Command(
        "sim", "serve", "missions/hover.yaml",
        "--crtp-port", str(crtp), "--natnet-command-port", str(natnet),
    )  # fmt: skip
    commands.append(serve)
    serve.wait_for_line("fly it:")
    code, _, err = serve.signal(signal.SIGINT)
    assert code == 0, err
    assert "warning" not in err


def test_sim_serve_interrupted_before_serving_exits_130(commands: list[Command]) -> None:
    serve = Command("sim", "serve", "missions/hover.yaml", "--crtp-port", str(_free_port()))
    commands.append(serve)
    serve.wait_until_handled()
    code, _, err = serve.signal(signal.SIGTERM)
    assert code == 130, err
    assert "Traceback" not in err
    assert "interrupted by SIGTERM" in err
