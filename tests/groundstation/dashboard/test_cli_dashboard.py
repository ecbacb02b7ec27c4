"""`catenary fly` and `catenary replay` with the dashboard, through the real command line."""

from __future__ import annotations

import re
import signal
import socket
import subprocess
import sys
import urllib.request
from pathlib import Path

import pytest

from tests.groundstation.dashboard.browser_support import free_port, wait_until

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[3]
CATENARY = [sys.executable, "-m", "groundstation.cli"]


def _serves(port: int) -> bool:
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=1.0) as response:
            return response.status == 200
    except OSError:
        return False


def test_fly_serves_the_dashboard_on_loopback_and_prints_its_url() -> None:
    port = free_port()
    result = subprocess.run(
        [
            *CATENARY,
            "fly",
            "missions/hover.yaml",
            "--speed",
            "max",
            "--autostart",
            "--no-log",
            "--dashboard-port",
            str(port),
            "--quiet",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert _token_in(result.stdout, port)
    assert "warning" not in result.stderr
    assert not _serves(port), "the dashboard outlived the flight"


def _token_in(out: str, port: int) -> str:
    """The operator token of the dashboard address ``catenary fly`` printed."""
    page = f"http://127.0.0.1:{port}"
    found = re.search(
        rf"dashboard: {re.escape(page)}/\?websocket=ws://127\.0\.0\.1:{port}/\?token=([\w-]+) ",
        out,
    )
    assert found, out
    assert len(found[1]) >= 32
    return found[1]


def test_a_busy_port_is_an_error_naming_it() -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = subprocess.run(
            [*CATENARY, "fly", "missions/hover.yaml", "--dashboard-port", str(port)],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert str(port) in lines[0] and "busy" in lines[0]
    assert "Traceback" not in result.stderr


def test_any_address_is_served_only_with_a_warning() -> None:
    port = free_port()
    result = subprocess.run(
        [
            *CATENARY,
            "fly",
            "missions/hover.yaml",
            "--speed",
            "max",
            "--autostart",
            "--no-log",
            "--dashboard-host",
            "0.0.0.0",
            "--dashboard-port",
            str(port),
            "--quiet",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert "anyone" in result.stderr and "command the vehicles" in result.stderr


def test_replay_serves_a_log_until_ctrl_c(tmp_path: Path) -> None:
    log = tmp_path / "hover.mcap"
    flown = subprocess.run(
        [
            *CATENARY,
            "fly",
            "missions/hover.yaml",
            "--speed",
            "max",
            "--headless",
            "--quiet",
            "--log",
            str(log),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert flown.returncode == 0, flown.stderr
    port = free_port()
    process = subprocess.Popen(
        [*CATENARY, "replay", str(log), "--dashboard-port", str(port)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait_until(lambda: _serves(port), 30.0, "the replay dashboard")
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=30)
    finally:
        process.kill()
    assert process.returncode == 0, err
    assert f"http://127.0.0.1:{port}" in out and "replaying hover" in out
    assert not _serves(port)
