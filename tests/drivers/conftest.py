"""A real-time simulated lab whose two quads speak CRTP over UDP, for the cflib driver tests.

:class:`EmulatedLab` steps the hover mission's lab in real time on an asyncio loop thread and
binds one :class:`sim.crtp.CrazyflieEmulator` per quad to a free UDP port (the same pattern as
``tests/sim/crtp/conftest.py``). Everything touching the lab or an emulator runs on that
thread; the test thread goes through :meth:`EmulatedLab.call`.
"""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

import pytest

from groundstation.mission import load_mission
from groundstation.mission.schema import Mission

HOVER = Path(__file__).resolve().parents[2] / "missions" / "hover.yaml"
BOOT_MASS_KG = 0.1
"""The emulators boot with this ``ctrlMel.mass``, unlike the profile's, so a write shows."""

T = TypeVar("T")


class EmulatedLab:
    """The hover lab in real time, cf1 and cf2 as emulated Crazyflies (or, with ``protocol``
    ``mavlink``, PX4 autopilots with system ids 1 and 2 and the parameters ``px4_params``) on
    free UDP ports."""

    def __init__(self, protocol: str = "crtp", px4_params: dict[str, float] | None = None) -> None:
        from sim.lab import SimLab

        self.protocol = protocol
        self.px4_params = px4_params or {}
        self.mission: Mission = load_mission(HOVER).mission
        self.lab = SimLab(self.mission, seed=1)
        self.loop = asyncio.new_event_loop()
        self.emulators: dict[str, Any] = {}
        self.ports: dict[str, int] = {}
        self.frames = 0
        self.max_lateness_s = 0.0
        self._silent: set[str] = set()
        self._spoke_s: dict[str, float] = {}
        self._stop = False
        self._ready = threading.Event()
        self._failure: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="emulated-lab", daemon=True)
        self._thread.start()
        if not self._ready.wait(10.0):
            raise RuntimeError(f"emulated lab did not start: {self._failure!r}")
        if self._failure is not None:
            raise self._failure

    def uri(self, name: str) -> str:
        """The ``udp://`` URI of a quad's emulator."""
        return f"udp://127.0.0.1:{self.ports[name]}"

    def call(self, fn: Callable[..., T], *args: Any) -> T:
        """Run ``fn(*args)`` on the lab's thread between frames; its result."""

        async def run() -> T:
            return fn(*args)

        return asyncio.run_coroutine_threadsafe(run(), self.loop).result(timeout=5.0)

    def truth(self) -> Any:
        """The lab's exact state now."""
        return self.call(self.lab.truth)

    def silence(self, name: str) -> float:
        """Make a quad's emulator deaf and mute with its socket still open (a radio out of
        range: nothing comes back, not even a refusal); the wall time it last spoke (s) —
        its last telemetry may be a frame older than the muting, and the station's silence
        counts from what it last heard."""

        def mute() -> float:
            emulator = self.emulators[name]
            emulator.datagram_received = lambda data, addr: None
            self._silent.add(name)
            return self._spoke_s[name]

        return self.call(mute)

    def stop(self) -> None:
        self._stop = True
        self._thread.join(timeout=5.0)
        self.lab.close()
        if self._failure is not None:
            raise self._failure

    def _run(self) -> None:
        try:
            self.loop.run_until_complete(self._main())
        except BaseException as exc:
            self._failure = exc
            self._ready.set()
        finally:
            self.loop.run_until_complete(asyncio.sleep(0))
            self.loop.close()

    async def _main(self) -> None:
        lab = self.lab
        for index, spec in enumerate(self.mission.fleet.vehicles):
            emulator = self._emulator(spec.name, index)
            transport, _ = await self.loop.create_datagram_endpoint(
                lambda emulator=emulator: emulator, local_addr=("127.0.0.1", 0)
            )
            transport.sendto = self._clocked(spec.name, transport.sendto)
            self.emulators[spec.name] = emulator
            self.ports[spec.name] = emulator.address[1]
        self._ready.set()
        start = self.loop.time() - lab.time_s
        while not self._stop:
            due = start + lab.mocap.next_frame_time_s
            await asyncio.sleep(max(0.0, due - self.loop.time()))
            self.max_lateness_s = max(self.max_lateness_s, self.loop.time() - due)
            lab.step_to_next_frame()
            self.frames += 1
            for name, emulator in self.emulators.items():
                if name not in self._silent:
                    emulator.poll(lab.time_s)
        for emulator in self.emulators.values():
            emulator.close()

    def _clocked(self, name: str, sendto: Callable[..., None]) -> Callable[..., None]:
        """``sendto`` that notes when the quad last spoke (every datagram, replies included)."""

        def send(data: bytes, addr: Any = None) -> None:
            self._spoke_s[name] = time.monotonic()
            sendto(data, addr)

        return send

    def _emulator(self, name: str, index: int) -> Any:
        from sim.crtp import CrazyflieEmulator
        from sim.mavlink import Px4Emulator

        lab = self.lab
        state = lambda name=name: lab.truth().vehicles[name]  # noqa: E731
        if self.protocol == "mavlink":
            return Px4Emulator(
                name,
                lab.vehicle(name),
                clock=lambda: lab.time_s,
                state=state,
                max_thrust_n=1.0,
                system_id=index + 1,
                params=self.px4_params,
            )
        return CrazyflieEmulator(
            name, lab.vehicle(name), clock=lambda: lab.time_s, state=state, mass_kg=BOOT_MASS_KG
        )


@pytest.fixture
def emulated_lab() -> Iterator[EmulatedLab]:
    """The hover lab with two emulated Crazyflies, running in real time."""
    lab = EmulatedLab()
    yield lab
    lab.stop()
