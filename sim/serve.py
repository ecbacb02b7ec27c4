"""`catenary sim serve`: the simulated lab in real time, as a lab on the network.

Each simulated quad is a Crazyflie answering CRTP over UDP (cflib's ``udp://`` driver) on
ports 19850, 19851, ... — or, with the MAVLink protocol, a PX4 autopilot answering MAVLink 2
over UDP (pymavlink's ``udpout:``) on ports 14540, 14541, ... (:mod:`sim.mavlink`); the
mocap is an OptiTrack Motive server (NatNet 4.1: command port 1510, frames unicast to the
client's data port 1511) streaming cf1, cf2 and the box at the mission's rate. The real
drivers connect to it unmodified — the station cannot tell it from a lab, which is the point.

One asyncio loop does everything, on one thread: it steps the physics to each mocap frame
at the wall-clock time the frame is due, publishes the frame, lets each emulated vehicle
run its periodic work (log data, telemetry, failsafes), and answers datagrams in between.
Nothing is shared across threads.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Literal

from groundstation.mission.plan import vehicle_profiles
from groundstation.mission.schema import Mission
from sim.crtp.emulator import CrazyflieEmulator
from sim.lab import VEHICLES, SimLab, Truth
from sim.mavlink.emulator import DRILL_KINDS, Px4Emulator
from sim.natnet import NatNetServer

CRTP_FIRST_PORT = 19850
MAVLINK_FIRST_PORT = 14540
NATNET_COMMAND_PORT = 1510
NATNET_DATA_PORT = 1511

Protocol = Literal["crtp", "mavlink"]


@dataclass(frozen=True, slots=True)
class LinkCut:
    """Close one vehicle's socket once it has flown for a while (a failure drill)."""

    vehicle: str
    after_flying_s: float


@dataclass(slots=True)
class HostStats:
    """What the lab host did."""

    frames: int = 0
    late_frames: int = 0
    """Frames published more than one frame period after they were due."""
    worst_lateness_s: float = 0.0
    links_cut: list[str] = field(default_factory=list)


class LabHost:
    """A simulated lab served on the network in real time.

    Args:
        mission: the lab to build (its vehicles, cable, box, floor, mocap rate and body names).
        seed: the mocap noise seed.
        host: the address every endpoint binds (loopback by default).
        crtp_first_port: cf1's UDP port with the CRTP protocol; cf2 gets the next one.
        natnet_ports: the NatNet command and data ports.
        speed: pace as a multiple of real time.
        cut: a link to close mid-flight, if any.
        protocol: ``crtp`` (Crazyflies for cflib) or ``mavlink`` (PX4 for pymavlink).
        mavlink_first_port: cf1's UDP port with the MAVLink protocol (system id 1); cf2 the
            next one (system id 2).
        drops: MAVLink only: per vehicle, the message types its link loses (a drill).
    """

    def __init__(
        self,
        mission: Mission,
        *,
        seed: int = 0,
        host: str = "127.0.0.1",
        crtp_first_port: int = CRTP_FIRST_PORT,
        natnet_ports: tuple[int, int] = (NATNET_COMMAND_PORT, NATNET_DATA_PORT),
        speed: float = 1.0,
        cut: LinkCut | None = None,
        protocol: Protocol = "crtp",
        mavlink_first_port: int = MAVLINK_FIRST_PORT,
        drops: Mapping[str, frozenset[str]] | None = None,
    ) -> None:
        self.mission = mission
        self.lab = SimLab(mission, seed=seed)
        self._truth_cache: Truth | None = None
        self.host = host
        self.speed = speed
        self.cut = cut
        self.protocol = protocol
        first = crtp_first_port if protocol == "crtp" else mavlink_first_port
        self.ports = {name: first + i for i, name in enumerate(VEHICLES)}
        self.natnet = NatNetServer(
            dict(mission.mocap.bodies),
            host=host,
            command_port=natnet_ports[0],
            data_port=natnet_ports[1],
            clock=lambda: self.lab.time_s,
        )
        profiles = dict(zip(VEHICLES, vehicle_profiles(mission), strict=True))
        self.emulators: dict[str, CrazyflieEmulator | Px4Emulator] = {}
        for index, (name, profile) in enumerate(profiles.items()):
            if protocol == "crtp":
                self.emulators[name] = CrazyflieEmulator(
                    name,
                    self.lab.vehicle(name),
                    clock=lambda: self.lab.time_s,
                    state=self._state_of(name),
                    mass_kg=profile.mass_kg,
                )
            else:
                px4 = Px4Emulator(
                    name,
                    self.lab.vehicle(name),
                    clock=lambda: self.lab.time_s,
                    state=self._state_of(name),
                    max_thrust_n=profile.max_thrust_n,
                    system_id=index + 1,
                )
                px4.drop = (drops or {}).get(name, frozenset())
                px4.on_text = lambda text, name=name: self.events.append((name, text))
                self.emulators[name] = px4
        self.stats = HostStats()
        self.events: list[tuple[str, str]] = []
        """What the vehicles said (MAVLink: their STATUSTEXTs) not yet taken by ``on_events``."""
        self.on_events: Callable[[list[tuple[str, str]]], None] | None = None
        self._flying_since: dict[str, float] = {}
        self._closed = False
        self.final_truth: Truth | None = None
        """The lab's exact state when it was closed."""

    def _state_of(self, name: str) -> Callable[[], object]:
        return lambda: self._truth().vehicles[name]

    def _truth(self) -> Truth:
        """The lab's exact state now, computed once per simulation instant (it costs ~0.4 ms
        and every emulator asks for it several times a frame)."""
        cached = self._truth_cache
        if cached is None or cached.time_s != self.lab.time_s:
            cached = self._truth_cache = self.lab.truth()
        return cached

    async def start(self) -> None:
        """Bind every endpoint (raises OSError naming nothing: the caller says which)."""
        loop = asyncio.get_running_loop()
        for name, emulator in self.emulators.items():
            await loop.create_datagram_endpoint(
                lambda emulator=emulator: emulator, local_addr=(self.host, self.ports[name])
            )
        await self.natnet.start(loop)

    async def run(self, stop: asyncio.Event) -> None:
        """Step the lab in real time until ``stop`` is set."""
        period = 1.0 / self.mission.mocap.rate_hz / self.speed
        wall_start = time.perf_counter()
        sim_start = self.lab.time_s
        while not stop.is_set():
            frame = self.lab.step_to_next_frame()
            due = wall_start + (frame.time_s - sim_start) / self.speed
            lateness = time.perf_counter() - due
            if lateness < 0:
                await asyncio.sleep(-lateness)
            else:
                await asyncio.sleep(0)  # let the datagrams in
                if lateness > period:
                    self.stats.late_frames += 1
                self.stats.worst_lateness_s = max(self.stats.worst_lateness_s, lateness)
            self.natnet.publish_frame(frame)
            now = self.lab.time_s
            for emulator in self.emulators.values():
                if emulator.is_open:
                    emulator.poll(now)
            self.stats.frames += 1
            self._drill(now)
            if self.events and self.on_events is not None:
                events, self.events = self.events, []
                self.on_events(events)

    def _drill(self, now: float) -> None:
        """Close the drilled vehicle's socket once it has flown long enough."""
        cut = self.cut
        if cut is None or cut.vehicle in self.stats.links_cut:
            return
        if not self.lab.vehicle(cut.vehicle).status.flying:
            return
        since = self._flying_since.setdefault(cut.vehicle, now)
        if now - since >= cut.after_flying_s:
            self.emulators[cut.vehicle].close()
            self.stats.links_cut.append(cut.vehicle)

    def close(self) -> None:
        """Close every endpoint and the lab (on the loop's thread); idempotent."""
        if self._closed:
            return
        self._closed = True
        self.final_truth = self.lab.truth()
        for emulator in self.emulators.values():
            emulator.close()
        self.natnet.close()
        self.lab.close()


def parse_cut(text: str) -> LinkCut:
    """``--close-link NAME@SECONDS`` → a :class:`LinkCut` (ValueError for people)."""
    name, _, seconds = text.partition("@")
    if name not in VEHICLES or not seconds:
        raise ValueError(f"'{text}' is not NAME@SECONDS with NAME cf1 or cf2")
    try:
        after = float(seconds)
    except ValueError:
        raise ValueError(f"'{seconds}' in '{text}' is not a number of seconds") from None
    if not after >= 0.0:
        raise ValueError(f"'{text}': the seconds must not be negative")
    return LinkCut(name, after)


def parse_drop(text: str) -> tuple[str, frozenset[str]]:
    """``--drop NAME:WHAT`` (WHAT setpoints or mocap) → the vehicle and the message types its
    MAVLink link loses (ValueError for people)."""
    name, _, what = text.partition(":")
    kinds = DRILL_KINDS.get(what)
    if name not in VEHICLES or kinds is None:
        raise ValueError(
            f"'{text}' is not NAME:WHAT with NAME cf1 or cf2 and WHAT {' or '.join(DRILL_KINDS)}"
        )
    return name, kinds


async def serve(host: LabHost, ready: Callable[[LabHost], None], stop: asyncio.Event) -> None:
    """Start the endpoints, call ``ready``, run until ``stop`` is set, close everything.

    The caller sets ``stop`` (on SIGINT/SIGTERM: the command line owns the signals).
    """
    try:
        await host.start()
        ready(host)
        await host.run(stop)
    finally:
        host.close()
