"""A real lab for `catenary fly --fleet crazyflie|mavlink`: Crazyflies over cflib or PX4
vehicles over pymavlink, mocap over libmotioncapture.

The mission names the vehicles' links (``fleet.vehicles[].uri``: ``radio://0/80/2M/E7E7E7E701``
for cflib, ``udpout:10.0.0.7:14540`` or ``/dev/ttyACM0`` for MAVLink) and the mocap
(``mocap.kind`` and ``mocap.host``). A mission written for the simulated lab — ``sim://`` URIs
(or none) and ``mocap.kind: sim`` — flies the simulated lab that ``catenary sim serve`` puts on
this machine instead: cf1 at ``udp://127.0.0.1:19850`` (``--protocol crtp``) or
``udpout:127.0.0.1:14540`` (``--protocol mavlink``), cf2 at the next port, OptiTrack NatNet at
127.0.0.1. Either way the station talks to it through the real drivers and the real protocols.
"""

from __future__ import annotations

import time

from drivers.base import DriverError, FleetDriver
from groundstation.mission.schema import Mission, MocapSpec, VehicleSpec
from groundstation.mocap.source import MocapSource

SERVED_HOST = "127.0.0.1"
SERVED_FIRST_PORTS = {"crazyflie": 19850, "mavlink": 14540}
SERVED_MOCAP = "optitrack"
DRIVERS = ("crazyflie", "mavlink")


def _served_uri(driver: str, index: int) -> str:
    port = SERVED_FIRST_PORTS[driver] + index
    if driver == "mavlink":
        return f"udpout:{SERVED_HOST}:{port}"
    return f"udp://{SERVED_HOST}:{port}"


def lab_vehicles(mission: Mission, driver: str = "crazyflie") -> tuple[VehicleSpec, ...]:
    """The mission's vehicles, ``sim://`` or missing URIs replaced by the served lab's."""
    vehicles = []
    for index, vehicle in enumerate(mission.fleet.vehicles):
        uri = vehicle.uri
        if uri is None or uri.startswith("sim://"):
            vehicle = vehicle.model_copy(update={"uri": _served_uri(driver, index)})
        vehicles.append(vehicle)
    return tuple(vehicles)


def lab_mocap(mission: Mission) -> MocapSpec:
    """The mission's mocap, or the served lab's OptiTrack for ``kind: sim``."""
    spec = mission.mocap
    if spec.kind == "sim":
        return spec.model_copy(update={"kind": SERVED_MOCAP, "host": SERVED_HOST})
    return spec


class RealLab:
    """The fleet and mocap source of a real (or served simulated) lab.

    Raises:
        DriverError: the fleet driver is not available.
    """

    def __init__(self, mission: Mission, driver: str) -> None:
        if driver not in DRIVERS:
            raise DriverError(f"--fleet {driver}: no such driver (sim, {', '.join(DRIVERS)})")
        from groundstation.mocap.motioncapture_source import MotionCaptureSource

        self.vehicles = lab_vehicles(mission, driver)
        self.mocap_spec = lab_mocap(mission)
        self.fleet: FleetDriver
        if driver == "mavlink":
            from drivers.mavlink import MavlinkFleet

            fleet = mission.fleet.model_copy(update={"vehicles": self.vehicles})
            self.fleet = MavlinkFleet(fleet)
        else:
            from drivers.crazyflie import CrazyflieFleet

            self.fleet = CrazyflieFleet(self.vehicles)
        started = time.perf_counter()
        self.mocap: MocapSource = MotionCaptureSource.from_spec(
            self.mocap_spec, clock=lambda: time.perf_counter() - started
        )
        """Frames on a clock that starts when the lab is set up (s): logs start near 0."""

    def describe(self) -> list[str]:
        """Where each vehicle and the mocap are, for the operator."""
        lines = [f"  {vehicle.name}    {vehicle.uri}" for vehicle in self.vehicles]
        spec = self.mocap_spec
        lines.append(f"  mocap  {spec.kind} at {spec.host}, {spec.rate_hz:g} Hz")
        return lines

    async def start(self) -> None:
        """Connect the mocap (the station opens the fleet's links itself)."""
        start = getattr(self.mocap, "start", None)
        if start is not None:
            await start()

    async def close(self) -> None:
        """Close the links and the mocap; idempotent."""
        await self.fleet.close()
        await self.mocap.close()
