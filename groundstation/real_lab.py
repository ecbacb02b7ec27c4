"""A real lab for `catenary fly --fleet crazyflie`: Crazyflies over cflib, mocap over
libmotioncapture.

The mission names the radios (``fleet.vehicles[].uri``, e.g. ``radio://0/80/2M/E7E7E7E701``)
and the mocap (``mocap.kind`` and ``mocap.host``). A mission written for the simulated lab —
``sim://`` URIs (or none) and ``mocap.kind: sim`` — flies the simulated lab that
``catenary sim serve`` puts on this machine instead: cf1 at ``udp://127.0.0.1:19850``, cf2 at
``:19851``, OptiTrack NatNet at 127.0.0.1. Either way the station talks to it through the
real drivers and the real protocols.
"""

from __future__ import annotations

import time

from drivers.base import DriverError, FleetDriver
from groundstation.mission.schema import Mission, MocapSpec, VehicleSpec
from groundstation.mocap.source import MocapSource

SERVED_HOST = "127.0.0.1"
SERVED_FIRST_PORT = 19850
SERVED_MOCAP = "optitrack"


def _served_uri(index: int) -> str:
    return f"udp://{SERVED_HOST}:{SERVED_FIRST_PORT + index}"


def lab_vehicles(mission: Mission) -> tuple[VehicleSpec, ...]:
    """The mission's vehicles, ``sim://`` or missing URIs replaced by the served lab's."""
    vehicles = []
    for index, vehicle in enumerate(mission.fleet.vehicles):
        uri = vehicle.uri
        if uri is None or uri.startswith("sim://"):
            vehicle = vehicle.model_copy(update={"uri": _served_uri(index)})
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
        if driver != "crazyflie":
            raise DriverError(
                f"--fleet {driver}: that driver is not available in this version (sim, crazyflie)"
            )
        from drivers.crazyflie import CrazyflieFleet
        from groundstation.mocap.motioncapture_source import MotionCaptureSource

        self.vehicles = lab_vehicles(mission)
        self.mocap_spec = lab_mocap(mission)
        self.fleet: FleetDriver = CrazyflieFleet(self.vehicles)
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
