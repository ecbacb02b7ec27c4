"""Fixtures for the CRTP emulator tests.

* ``cflib_encoder``: cflib's own encoders (Commander, HighLevelCommander, Localization,
  Param.set_value_raw) writing into a list instead of a link, so unit tests decode exactly the
  bytes cflib 0.1.34 puts on the wire.
* ``rig``: an emulator bound to a fake transport in front of a lab that the test steps by hand
  (fast, deterministic).
* ``harness``: the hover mission's lab stepped in real time by an asyncio loop on a background
  thread, with both quads' emulators on free UDP ports, for tests that connect real cflib.
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

import pytest

from groundstation.mission import load_mission
from sim.crtp import CrazyflieEmulator
from sim.crtp.packets import decode, encode
from sim.lab import VEHICLES, SimLab, Truth

HOVER = Path(__file__).resolve().parents[3] / "missions" / "hover.yaml"
MASS_KG = 0.13

T = TypeVar("T")


def wait_until(predicate: Callable[[], bool], timeout_s: float, interval_s: float = 0.01) -> bool:
    """Poll ``predicate`` until true or ``timeout_s`` passes; its last value."""
    deadline = time.monotonic() + timeout_s
    while True:
        if predicate():
            return True
        if time.monotonic() > deadline:
            return False
        time.sleep(interval_s)


def hover_lab() -> SimLab:
    """The hover mission's lab (both quads on the floor, 0.6 m apart)."""
    return SimLab(load_mission(HOVER).mission)


# --- cflib's encoders -------------------------------------------------------------------------


class _Platform:
    def get_protocol_version(self) -> int:
        return 12


class RecordingCrazyflie:
    """Enough of ``cflib.crazyflie.Crazyflie`` for its encoders: records sent packets."""

    def __init__(self) -> None:
        self.platform = _Platform()
        self.sent: list[bytes] = []

    def send_packet(self, pk: Any, expected_reply: tuple = ()) -> None:
        self.sent.append(bytes([pk.header]) + bytes(pk.data))

    def add_port_callback(self, port: int, cb: Callable) -> None:
        pass

    def last(self) -> bytes:
        return self.sent[-1]


@pytest.fixture
def cflib_encoder() -> RecordingCrazyflie:
    """A recording stand-in for a connected Crazyflie."""
    return RecordingCrazyflie()


# --- the hand-stepped rig ---------------------------------------------------------------------


class FakeTransport:
    """Records ``sendto``; enough of a datagram transport for the emulator."""

    def __init__(self) -> None:
        self.sent: list[tuple[bytes, Any]] = []
        self.closed = False

    def sendto(self, data: bytes, addr: Any) -> None:
        self.sent.append((bytes(data), addr))

    def is_closing(self) -> bool:
        return self.closed

    def close(self) -> None:
        self.closed = True

    def get_extra_info(self, name: str) -> Any:
        return ("127.0.0.1", 19850) if name == "sockname" else None


CLIENT = ("127.0.0.1", 50000)

Reply = tuple[int, int, bytes]
"""A reply as (port, channel, payload)."""


class Rig:
    """An emulator for cf1 of a hand-stepped lab, talking through a :class:`FakeTransport`."""

    def __init__(self) -> None:
        self.lab = hover_lab()
        self.transport = FakeTransport()
        self.emulator = CrazyflieEmulator(
            "cf1",
            self.lab.vehicle("cf1"),
            clock=lambda: self.lab.time_s,
            state=lambda: self.lab.truth().vehicles["cf1"],
            mass_kg=MASS_KG,
        )
        self.emulator.connection_made(self.transport)  # type: ignore[arg-type]

    def send(self, datagram: bytes, addr: Any = CLIENT) -> list[bytes]:
        """Deliver one datagram; the datagrams sent in reply (to any address)."""
        before = len(self.transport.sent)
        self.emulator.datagram_received(datagram, addr)
        return [data for data, _ in self.transport.sent[before:]]

    def request(self, port: int, channel: int, payload: bytes = b"") -> list[Reply]:
        """Send one packet; the replies as (port, channel, payload)."""
        return [
            (packet.port, packet.channel, packet.payload)
            for packet in map(decode, self.send(encode(port, channel, payload)))
        ]

    def run_for(self, duration_s: float) -> None:
        """Step the lab frame by frame, polling the emulator after each."""
        end = self.lab.time_s + duration_s
        while self.lab.time_s < end - 1e-9:
            self.lab.step_to_next_frame()
            self.emulator.poll(self.lab.time_s)


@pytest.fixture
def rig() -> Iterator[Rig]:
    """A fresh hand-stepped rig."""
    rig = Rig()
    yield rig
    rig.lab.close()


# --- the real-time harness --------------------------------------------------------------------


class LabHarness:
    """A lab stepped in real time on an asyncio loop thread, one emulator per quad.

    Every frame: sleep until the frame's (wall-clock) time, step the lab to it, then poll each
    emulator. Use :meth:`call` to touch the lab or the emulators from the test thread.
    """

    def __init__(self) -> None:
        self.lab = hover_lab()
        self.loop = asyncio.new_event_loop()
        self.emulators: dict[str, CrazyflieEmulator] = {}
        self.ports: dict[str, int] = {}
        self.frames = 0
        self._stop = False
        self._ready = threading.Event()
        self._failure: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="lab-harness", daemon=True)
        self._thread.start()
        if not self._ready.wait(5.0):
            raise RuntimeError(f"harness did not start: {self._failure!r}")

    def uri(self, name: str) -> str:
        return f"udp://127.0.0.1:{self.ports[name]}"

    def _run(self) -> None:
        try:
            self.loop.run_until_complete(self._main())
        except BaseException as exc:
            self._failure = exc
            self._ready.set()
            raise
        finally:
            self.loop.run_until_complete(asyncio.sleep(0))  # let transports finish closing
            self.loop.close()

    async def _main(self) -> None:
        lab = self.lab
        for name in VEHICLES:
            emulator = CrazyflieEmulator(
                name,
                lab.vehicle(name),
                clock=lambda: lab.time_s,
                state=lambda name=name: lab.truth().vehicles[name],
                mass_kg=MASS_KG,
            )
            await self.loop.create_datagram_endpoint(
                lambda emulator=emulator: emulator, local_addr=("127.0.0.1", 0)
            )
            self.emulators[name] = emulator
            address = emulator.address
            assert address is not None
            self.ports[name] = address[1]
        self._ready.set()
        start = self.loop.time() - lab.time_s
        while not self._stop:
            await asyncio.sleep(max(0.0, start + lab.mocap.next_frame_time_s - self.loop.time()))
            lab.step_to_next_frame()
            self.frames += 1
            for emulator in self.emulators.values():
                emulator.poll(lab.time_s)
        for emulator in self.emulators.values():
            emulator.close()

    def call(self, fn: Callable[..., T], *args: Any) -> T:
        """Run ``fn(*args)`` on the loop thread, between frames; its result."""

        async def run() -> T:
            return fn(*args)

        return asyncio.run_coroutine_threadsafe(run(), self.loop).result(timeout=5.0)

    def truth(self) -> Truth:
        return self.call(self.lab.truth)

    def stop(self) -> None:
        self._stop = True
        self._thread.join(timeout=5.0)
        self.lab.close()
        if self._failure is not None:
            raise self._failure


@pytest.fixture
def harness() -> Iterator[LabHarness]:
    """The hover lab with two emulators, running in real time."""
    harness = LabHarness()
    yield harness
    harness.stop()


# --- cflib ------------------------------------------------------------------------------------


class CflibLog(logging.Handler):
    """Collects cflib's log records at WARNING and above."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.records: list[logging.LogRecord] = []
        self.allowed: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)

    def unexpected(self) -> list[str]:
        messages = [record.getMessage() for record in self.records]
        return [m for m in messages if not any(a in m for a in self.allowed)]


@pytest.fixture
def cflib_log() -> Iterator[CflibLog]:
    """cflib's warnings and errors during the test; none may be unexpected."""
    handler = CflibLog()
    logger = logging.getLogger("cflib")
    logger.addHandler(handler)
    yield handler
    logger.removeHandler(handler)
    assert handler.unexpected() == []


@pytest.fixture
def connect(tmp_path: Path, cflib_log: CflibLog) -> Iterator[Callable[..., Any]]:
    """Open SyncCrazyflie links (with a TOC cache dir) and wait until fully connected.

    ``connect(uri, cache=None)``; every link still open is closed at teardown.
    """
    import cflib.crtp
    from cflib.crazyflie import Crazyflie
    from cflib.crazyflie.syncCrazyflie import SyncCrazyflie

    cflib.crtp.init_drivers()
    links: list[SyncCrazyflie] = []

    def open_link(uri: str, cache: Path | None = None) -> SyncCrazyflie:
        cache = cache or tmp_path / "toc-cache"
        scf = SyncCrazyflie(uri, cf=Crazyflie(rw_cache=str(cache)))
        # open_link() and wait_for_params() wait without a timeout: bound them here.
        opener = threading.Thread(target=scf.open_link, daemon=True)
        opener.start()
        opener.join(timeout=10.0)
        assert not opener.is_alive(), f"open_link({uri}) hung"
        assert scf.is_link_open(), f"connection to {uri} failed"
        links.append(scf)
        assert wait_until(scf.is_params_updated, 10.0), "never fully connected"
        return scf

    yield open_link
    for scf in links:
        scf.close_link()
