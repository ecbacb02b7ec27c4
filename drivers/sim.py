"""The in-process simulated lab as a fleet and a mocap source (the only importer of ``sim``).

One :class:`SimBackend` owns a :class:`sim.lab.SimLab`; its ``fleet`` forwards commands to the
simulated firmware, its ``mocap`` steps the physics to each next frame. Pacing: with a finite
``speed`` the source sleeps until ``frame time / speed`` of wall time has passed since the start
(``1.0`` is real time); with ``speed=None`` it runs as fast as the CPU allows, and the station's
clock is the simulator's.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Mapping

from drivers.base import FleetDriver
from groundstation.mission.schema import Mission
from groundstation.mocap.source import MocapSource
from groundstation.types import (
    VEHICLES,
    LinkState,
    MocapFrame,
    Pose,
    Setpoint,
    VehicleStatus,
    vector,
)
from sim.lab import SimLab
from sim.onboard import FullState

_SIM_BATTERY_V = 3.9


class SimFleet(FleetDriver):
    """cf1 and cf2 of a simulated lab."""

    def __init__(self, lab: SimLab) -> None:
        self._lab = lab
        self._vehicles = {name: lab.vehicle(name) for name in VEHICLES}
        self._lost: set[str] = set()

    async def connect(self) -> None:
        """Nothing to open in-process."""

    def reset_estimators(self) -> None:
        """The simulated firmware estimates from the exact state: nothing to reset."""

    def arm(self) -> None:
        for name in VEHICLES:
            self._lab.vehicle(name).arm()

    def disarm(self) -> None:
        for name in VEHICLES:
            if name not in self._lost:
                self._lab.vehicle(name).arm(False)

    def takeoff(self, height_m: float, duration_s: float) -> None:
        for name in VEHICLES:
            self._lab.vehicle(name).takeoff(height_m, duration_s)

    def land(self, duration_s: float) -> None:
        for name in VEHICLES:
            vehicle = self._lab.vehicle(name)
            vehicle.notify_setpoint_stop()
            vehicle.land(0.0, duration_s)

    def send_setpoints(self, setpoints: Mapping[str, Setpoint]) -> None:
        for name, sp in setpoints.items():
            if name in self._lost:
                continue
            self._vehicles[name].send_full_state(
                FullState(
                    tuple(sp.position.tolist()),
                    tuple(sp.velocity.tolist()),
                    tuple(sp.acceleration.tolist()),
                    float(sp.yaw_rad),
                    float(sp.yaw_rate_rad_s),
                )
            )

    def forward_mocap(self, frame: MocapFrame) -> None:
        """The simulated firmware estimates from the exact state: nothing to forward."""

    def emergency_stop(self) -> None:
        for name in VEHICLES:
            self._lab.vehicle(name).emergency_stop()

    def lose_link(self, name: str) -> None:
        """Emulate a dead radio link to one vehicle (for safety tests): it stops listening."""
        self._lost.add(name)

    def status(self) -> dict[str, VehicleStatus]:
        result = {}
        for name, vehicle in self._vehicles.items():
            firmware = vehicle.status
            lost = name in self._lost
            result[name] = VehicleStatus(
                armed=firmware.armed,
                flying=firmware.flying,
                battery_v=_SIM_BATTERY_V,
                link_quality=0.0 if lost else 1.0,
                thrust_n=firmware.thrust_n,
                link=LinkState.LOST if lost else LinkState.CONNECTED,
                locked=firmware.locked,
            )
        return result

    async def close(self) -> None:
        """Nothing to close in-process (the backend closes the lab)."""


class SimMocap(MocapSource):
    """Frames of the simulated mocap, produced by stepping the lab."""

    def __init__(self, lab: SimLab, speed: float | None) -> None:
        self._lab = lab
        self._speed = speed
        self._wall_start: float | None = None
        self.missed_frames = 0

    async def next_frame(self) -> MocapFrame:
        frame = self._lab.step_to_next_frame()
        if self._speed is None:
            await asyncio.sleep(0)
        else:
            now = time.perf_counter()
            if self._wall_start is None:  # the first frame sets the clock: due now
                self._wall_start = now - frame.time_s / self._speed
            lateness = now - (self._wall_start + frame.time_s / self._speed)
            if lateness > 0:
                # The station was still busy when this frame was due; no sleep until caught up.
                self.missed_frames += 1
                await asyncio.sleep(0)
            else:
                await asyncio.sleep(-lateness)
        poses = {
            name: Pose(vector(pose.position), vector(pose.quaternion_xyzw, 4))
            for name, pose in frame.poses.items()
        }
        return MocapFrame(frame.index, frame.time_s, poses, self._lab.time_s)

    async def close(self) -> None:
        """Nothing to stop."""


class SimBackend:
    """A simulated lab with its fleet and mocap.

    Args:
        mission: the mission whose lab to build.
        seed: seeds the mocap noise.
        speed: pacing, as a multiple of real time; None: as fast as possible.
    """

    def __init__(self, mission: Mission, *, seed: int = 0, speed: float | None = None) -> None:
        if speed is not None and not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed must be positive, got {speed}")
        self.lab = SimLab(mission, seed=seed)
        self.fleet = SimFleet(self.lab)
        self.mocap = SimMocap(self.lab, speed)

    def close(self) -> None:
        """Release the physics client."""
        self.lab.close()
