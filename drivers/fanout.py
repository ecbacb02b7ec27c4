"""A fleet that is one link per vehicle: every call of the contract passed on to each vehicle.

The real drivers (cflib, pymavlink) keep their vehicles in ``_vehicles`` (by name, empty
before ``connect`` and after ``close``); this class turns the station's fleet-wide calls into
per-vehicle ones, none of which blocks. A vehicle object offers ``reset_estimator``, ``arm``,
``disarm``, ``takeoff``, ``land``, ``send_setpoint``, ``send_pose``, ``emergency_stop`` and
``status``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Self

from drivers.base import DriverError, FleetDriver, closed_status
from groundstation.mission.schema import Mission
from groundstation.types import VEHICLES, MocapFrame, Pose, Setpoint, VehicleStatus


class VehicleFleet(FleetDriver):
    """The fan-out; subclasses open and close the links (``connect``, ``close``)."""

    _vehicles: dict[str, Any]
    _closed: bool

    @classmethod
    def from_mission(cls, mission: Mission, **options: Any) -> Self:
        """The fleet a mission describes (its ``fleet``); ``options`` as for the constructor."""
        return cls(mission.fleet, **options)  # type: ignore[call-arg]

    def _check_unopened(self, what: str) -> None:
        """Raise DriverError unless ``connect`` may open the links now."""
        if self._vehicles:
            raise DriverError(f"{what}: already connected")
        if self._closed:
            raise DriverError(f"{what}: closed")

    def reset_estimators(self) -> None:
        for vehicle in self._vehicles.values():
            vehicle.reset_estimator()

    def arm(self) -> None:
        for vehicle in self._vehicles.values():
            vehicle.arm()

    def disarm(self) -> None:
        for vehicle in self._vehicles.values():
            vehicle.disarm()

    def takeoff(self, height_m: float, duration_s: float) -> None:
        for vehicle in self._vehicles.values():
            vehicle.takeoff(height_m, duration_s)

    def land(self, duration_s: float) -> None:
        for vehicle in self._vehicles.values():
            vehicle.land(duration_s)

    def send_setpoints(self, setpoints: Mapping[str, Setpoint]) -> None:
        vehicles = self._vehicles
        for name, setpoint in setpoints.items():
            vehicle = vehicles.get(name)
            if vehicle is not None:
                vehicle.send_setpoint(setpoint)

    def forward_mocap(self, frame: MocapFrame) -> None:
        """Each vehicle's pose (its body carries the vehicle's name) to its onboard estimator."""
        poses = frame.poses
        for name, vehicle in self._vehicles.items():
            pose = poses.get(name)
            if pose is not None:
                self._send_pose(vehicle, pose, frame.time_s)

    def _send_pose(self, vehicle: Any, pose: Pose, time_s: float) -> None:
        """One vehicle's pose of a frame captured at ``time_s`` (s)."""
        vehicle.send_pose(pose)

    def emergency_stop(self) -> None:
        for vehicle in self._vehicles.values():
            vehicle.emergency_stop()

    def status(self) -> dict[str, VehicleStatus]:
        """Latest telemetry per vehicle; CLOSED for a fleet not connected or closed."""
        vehicles = self._vehicles
        return {
            name: vehicles[name].status() if name in vehicles else closed_status()
            for name in VEHICLES
        }


def connect_failure(results: Sequence[object]) -> BaseException | None:
    """What a concurrent connect of every vehicle raises: None if all opened; a bug (not a
    DriverError) as it is; else one DriverError with each vehicle's line, joined by "; "."""
    errors = [r for r in results if isinstance(r, BaseException)]
    if not errors:
        return None
    bug = next((e for e in errors if not isinstance(e, DriverError)), None)
    return bug or DriverError("; ".join(str(e) for e in errors))
