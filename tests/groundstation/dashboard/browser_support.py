"""Support for the browser tests: a real Chromium (Debian's package) driven by Playwright,
and a simulated flight served by the live dashboard in the test process.

No browser is downloaded: Playwright's driver comes with its pip package and the browser is
the system's ``chromium`` (``CATENARY_CHROMIUM`` names another binary).
"""

from __future__ import annotations

import asyncio
import io
import os
import shutil
import socket
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from PIL import Image

from drivers.sim import SimBackend
from groundstation.dashboard.access import new_token, operator_url
from groundstation.dashboard.live import LiveDashboard
from groundstation.dashboard.server import start_server, stop_server
from groundstation.mission import load_mission
from groundstation.station import FlightResult, Station

MISSIONS = Path(__file__).resolve().parents[3] / "missions"
CHROMIUM_FLAGS = [
    "--no-sandbox",
    # WebGL on the CPU through SwiftShader: with --disable-gpu the page's main thread is so
    # busy drawing that a click takes seconds to land.
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-quic",
    "--no-first-run",
]
VIEWPORT = {"width": 1400, "height": 900}


def chromium_path() -> str:
    """The Chromium binary, or an AssertionError saying how to install it."""
    path = os.environ.get("CATENARY_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
    assert Path(path).exists(), (
        "the browser tests need Chromium: `apt-get install chromium` (Debian), "
        "or set CATENARY_CHROMIUM to a Chromium binary"
    )
    return path


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def wait_until(condition: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out after {timeout_s} s waiting for {what}"
        time.sleep(0.05)


def pixels(png: bytes) -> np.ndarray:
    """A screenshot as an (H, W, 3) int array."""
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=int)


def changed_pixels(before: bytes, after: bytes, threshold: int = 40) -> int:
    """How many pixels differ by more than ``threshold`` (sum over RGB) between two shots."""
    return int((np.abs(pixels(before) - pixels(after)).sum(axis=2) > threshold).sum())


class LiveFlight:
    """A mission flown in real time in a thread, with its live dashboard on a free port.

    The dashboard has an operator token, as ``catenary fly``'s: :attr:`url` is the
    operator's address, :attr:`page` the page's own (view only).
    """

    def __init__(self, mission: str, *, wait_for_start: bool, speed: float = 1.0) -> None:
        self.mission = load_mission(MISSIONS / f"{mission}.yaml").mission
        self.backend = SimBackend(self.mission, seed=0, speed=speed)
        self.station = Station(
            self.mission, self.backend.fleet, self.backend.mocap, wait_for_start=wait_for_start
        )
        self.port = free_port()
        self.token = new_token()
        self.server = start_server("127.0.0.1", self.port, self.token)
        self.dashboard = LiveDashboard(self.server, self.station, self.mission)
        self.states: list[str] = []
        self._ticks = 0
        self.station.tick_subscribers.append(self._tick)
        self.result: FlightResult | None = None
        self._thread = threading.Thread(target=self._fly, daemon=True)
        self._thread.start()

    @property
    def page(self) -> str:
        return f"http://127.0.0.1:{self.port}/"

    @property
    def url(self) -> str:
        return operator_url(self.page, self.token)

    @property
    def ticks(self) -> int:
        """How many ticks the station has run (its clock: one per mocap frame)."""
        return self._ticks

    def _tick(self, report) -> None:  # type: ignore[no-untyped-def]
        self._ticks += 1
        if not self.states or self.states[-1] != report.state:
            self.states.append(report.state)

    def _fly(self) -> None:
        async def fly() -> FlightResult:
            self.dashboard.start(asyncio.get_running_loop())
            result = await self.station.run()
            self.dashboard.finish(result)
            return result

        self.result = asyncio.run(fly())

    def heights(self) -> list[float]:
        truth = self.backend.lab.truth()
        return [float(truth.vehicles[name].position[2]) for name in ("cf1", "cf2")]

    def join(self, timeout_s: float) -> FlightResult:
        self._thread.join(timeout_s)
        assert not self._thread.is_alive(), f"the flight did not end within {timeout_s} s"
        assert self.result is not None
        return self.result

    def close(self) -> None:
        if self._thread.is_alive():
            self.station.request_stop("test over")
            self._thread.join(20.0)
        self.dashboard.close()
        stop_server(self.server)
        self.backend.close()
