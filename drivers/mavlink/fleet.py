"""The two PX4 vehicles of a mission as one :class:`~drivers.base.FleetDriver`, over pymavlink.

Threading: each vehicle has a receiver and a worker thread (:mod:`.vehicle`); every call the
station makes on its tick only puts mail or reads a snapshot. ``connect`` opens both links at
once (``asyncio.to_thread``) within the mission's ``fleet.mavlink.connect_timeout_s``;
``close`` closes them the same way.

Arming is the PX4 offboard sequence, run in a thread of its own so the tick never waits: both
vehicles already stream setpoints (a hold where they are) from the connect on; first each is
switched to OFFBOARD, then — only if both accepted — each is armed; every step is checked by
its COMMAND_ACK and then by the vehicle's heartbeat. A refusal leaves a fault on the vehicle
(``VehicleStatus.fault``) and arms nothing more: a vehicle already armed is disarmed again.
The station waits on the ground for both to report armed, or ends the flight on the fault.

Take-off and landing are the driver's own offboard ramps (min-jerk, straight up or down from
where the vehicle's estimate is, over the asked duration, then held), not PX4's AUTO.TAKEOFF
and AUTO.LAND: the two vehicles share a cable and must climb and descend together, in the
asked time; AUTO modes need a global position a mocap lab does not have. The emergency stop
is a forced disarm (COMPONENT_ARM_DISARM param2 21196).
"""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

from drivers.base import DriverError
from drivers.fanout import VehicleFleet, connect_failure
from drivers.mavlink.messages import Target
from drivers.mavlink.vehicle import LinkSettings, MavlinkVehicle, open_connection
from drivers.parallel import close_all
from groundstation.mission.links import MavlinkAddress, parse_mavlink_address
from groundstation.mission.schema import FleetSpec, MavlinkSpec, VehicleSpec
from groundstation.mission.semantics import mavlink_system_ids
from groundstation.types import VEHICLES, Pose
from groundstation.vehicles import get_profile

ARM_SEQUENCE_S = 10.0
"""Longest the OFFBOARD-then-arm sequence may take for both vehicles (s)."""


class MavlinkFleet(VehicleFleet):
    """cf1 and cf2 as PX4 vehicles (real, SITL, or the simulated lab's).

    Args:
        fleet: the mission's fleet (vehicles with connection strings, ``mavlink`` settings).
        settings: link options beyond the mission's (tests).
        connect: opens a pymavlink connection (tests).
        clock: monotonic time (s).

    Raises:
        DriverError: a vehicle is missing or its connection string is not one.
    """

    def __init__(
        self,
        fleet: FleetSpec,
        *,
        settings: LinkSettings | None = None,
        connect: Callable[[MavlinkAddress, int | None, LinkSettings], Any] = open_connection,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        spec = fleet.mavlink
        self._timeout_s = spec.connect_timeout_s
        self._settings = settings or settings_of(spec)
        self._connect = connect
        self._clock = clock
        self._specs = _check_specs(fleet.vehicles)
        self._ids = dict(zip(VEHICLES, mavlink_system_ids(self._specs), strict=True))
        self._vehicles: dict[str, MavlinkVehicle] = {}
        self._arming: threading.Thread | None = None
        self._closed = False

    # --- lifecycle ------------------------------------------------------------------------

    async def connect(self) -> None:
        """Open both links concurrently.

        Raises:
            DriverError: one line per failed vehicle (joined by "; "), naming its address.
        """
        self._check_unopened("mavlink fleet")
        deadline_s = self._clock() + self._timeout_s
        vehicles = {
            spec.name: MavlinkVehicle(
                spec.name,
                parse_mavlink_address(str(spec.uri)),
                spec.baud,
                Target(self._ids[spec.name], spec.component_id),
                get_profile(spec.profile),
                self._settings,
                self._connect,
                self._clock,
            )
            for spec in self._specs
        }
        results = await asyncio.gather(
            *(asyncio.to_thread(v.open, deadline_s) for v in vehicles.values()),
            return_exceptions=True,
        )
        error = connect_failure(results)
        if error is not None:
            await asyncio.to_thread(close_all, vehicles.values(), "mav")
            raise error
        self._vehicles = vehicles

    async def close(self) -> None:
        """Stop the threads and close both links; idempotent."""
        self._closed = True
        vehicles, self._vehicles = list(self._vehicles.values()), {}
        if vehicles:
            await asyncio.to_thread(close_all, vehicles, "mav")

    # --- commands (non-blocking) ----------------------------------------------------------

    def arm(self) -> None:
        """Start the OFFBOARD-then-arm sequence (see the module docstring)."""
        if self._arming is not None and self._arming.is_alive():
            return
        vehicles = list(self._vehicles.values())
        self._arming = threading.Thread(
            target=_arm_sequence, args=(vehicles, self._clock), name="mav-arm", daemon=True
        )
        self._arming.start()

    def _send_pose(self, vehicle: Any, pose: Pose, time_s: float) -> None:
        vehicle.send_pose(pose, time_s)  # time-stamped: forwarded at most mocap_rate_hz

    def vehicle(self, name: str) -> MavlinkVehicle:
        """One vehicle's link (diagnostics, tests)."""
        return self._vehicles[name]


def settings_of(spec: MavlinkSpec) -> LinkSettings:
    """The link settings a mission's ``fleet.mavlink`` asks for."""
    return LinkSettings(
        gcs_system_id=spec.gcs_system_id,
        gcs_component_id=spec.gcs_component_id,
        mocap_message=spec.mocap_message,
        mocap_rate_hz=spec.mocap_rate_hz,
    )


def _arm_sequence(vehicles: Sequence[MavlinkVehicle], clock: Callable[[], float]) -> None:
    """OFFBOARD for every vehicle, then arm every vehicle; stop at the first refusal."""
    deadline_s = clock() + ARM_SEQUENCE_S
    if not all(vehicle.enter_offboard(deadline_s) for vehicle in vehicles):
        return
    armed = []
    for vehicle in vehicles:
        if not vehicle.arm_motors(deadline_s):
            for other in armed:
                other.disarm()
            return
        armed.append(vehicle)


def _check_specs(specs: Sequence[VehicleSpec]) -> tuple[VehicleSpec, ...]:
    names = sorted(spec.name for spec in specs)
    if names != sorted(VEHICLES):
        raise DriverError(f"mavlink fleet: needs vehicles {', '.join(VEHICLES)}, got {names}")
    for spec in specs:
        try:
            parse_mavlink_address(spec.uri or "")
        except ValueError as exc:
            raise DriverError(f"{spec.name}: {exc}") from None
        get_profile(spec.profile)
    return tuple(specs)
