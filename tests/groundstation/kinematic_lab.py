"""A kinematic lab for long flights of the real station: no physics, the simulated clock.

The PyBullet lab runs ~15× real time, too slow to fly half an hour in a test. Here the quads
are points that follow the station's commands exactly — a high-level take-off or landing is a
straight climb or descent over its duration, a streamed setpoint puts the quad at its position
— and the box stays where the mission parks it. :class:`KinematicMocap` stamps a frame every
1/120 s of simulated time with those poses plus 1 mm of seeded noise and yields to the loop
(no sleep), so the station, its estimator, safety monitor, state machine, recorder and any
subscriber run exactly as in a flight, as fast as the CPU allows.
"""

from __future__ import annotations

import asyncio
import random
from collections.abc import Mapping

import numpy as np

from drivers.base import FleetDriver
from groundstation.constants import GRAVITY_M_S2
from groundstation.mission.plan import vehicle_profiles
from groundstation.mission.schema import Mission
from groundstation.mocap.source import MocapSource
from groundstation.types import VEHICLES, MocapFrame, Pose, Setpoint, VehicleStatus, vector

_LEVEL = vector((0.0, 0.0, 0.0, 1.0), 4)
NOISE_STD_M = 0.001


class _Climb:
    """A straight vertical move from ``start_m`` to ``height_m`` over ``duration_s``."""

    def __init__(self, start_m: np.ndarray, height_m: float, now_s: float, duration_s: float):
        self.start_m, self.height_m = start_m, height_m
        self.start_s, self.duration_s = now_s, duration_s

    def at(self, now_s: float) -> np.ndarray:
        share = min(max((now_s - self.start_s) / self.duration_s, 0.0), 1.0)
        position = self.start_m.copy()
        position[2] += share * (self.height_m - self.start_m[2])
        return position


class KinematicFleet(FleetDriver):
    """cf1 and cf2 as points that do what they are told, on the mocap's clock."""

    def __init__(self, mission: Mission) -> None:
        self.now_s = 0.0
        """Set by the mocap source at each frame (s)."""
        self.positions = {
            spec.name: np.array([*spec.initial_position_m[:2], 0.0])
            for spec in mission.fleet.vehicles
        }
        self._weights_n = {
            name: profile.mass_kg * GRAVITY_M_S2
            for name, profile in zip(VEHICLES, vehicle_profiles(mission), strict=True)
        }
        self._climbs: dict[str, _Climb] = {}
        self._armed = False
        self._flying = False
        self.setpoints_sent = 0

    async def connect(self) -> None:
        """Nothing to open."""

    def reset_estimators(self) -> None:
        """Nothing onboard estimates."""

    def arm(self) -> None:
        self._armed = True

    def disarm(self) -> None:
        if not self._flying:
            self._armed = False

    def takeoff(self, height_m: float, duration_s: float) -> None:
        self._flying = True
        self._climb_all(height_m, duration_s)

    def land(self, duration_s: float) -> None:
        self._climb_all(0.0, duration_s)

    def _climb_all(self, height_m: float, duration_s: float) -> None:
        self.move(self.now_s)
        for name, position in self.positions.items():
            self._climbs[name] = _Climb(position, height_m, self.now_s, duration_s)

    def send_setpoints(self, setpoints: Mapping[str, Setpoint]) -> None:
        for name, setpoint in setpoints.items():
            self._climbs.pop(name, None)
            self.positions[name] = np.array(setpoint.position, dtype=float)
        self.setpoints_sent += 1

    def forward_mocap(self, frame: MocapFrame) -> None:
        """Nothing onboard estimates."""

    def emergency_stop(self) -> None:
        self._armed = self._flying = False

    def move(self, now_s: float) -> None:
        """Advance the high-level climbs and descents to ``now_s``."""
        self.now_s = now_s
        for name, climb in self._climbs.items():
            self.positions[name] = climb.at(now_s)

    def status(self) -> dict[str, VehicleStatus]:
        return {
            name: VehicleStatus(
                armed=self._armed,
                flying=self._flying,
                battery_v=3.9,
                link_quality=1.0,
                thrust_n=self._weights_n[name] if self._flying else float("nan"),
            )
            for name in VEHICLES
        }

    async def close(self) -> None:
        """Nothing to close."""


class KinematicMocap(MocapSource):
    """Frames of the kinematic lab at ``rate_hz`` of simulated time, never late."""

    def __init__(self, mission: Mission, fleet: KinematicFleet, seed: int = 0) -> None:
        self._fleet = fleet
        self._period_s = 1.0 / mission.mocap.rate_hz
        self._index = 0
        self._random = random.Random(seed)
        size_z = mission.box.size_m[2]
        box_x, box_y = mission.box.initial_position_m[:2]
        self._box = Pose(vector((box_x, box_y, size_z / 2.0)), _LEVEL)
        self.missed_frames = 0

    @property
    def time_s(self) -> float:
        """Capture time of the last frame (s)."""
        return (self._index - 1) * self._period_s

    async def next_frame(self) -> MocapFrame:
        await asyncio.sleep(0)
        now = self._index * self._period_s
        self._fleet.move(now)
        gauss = self._random.gauss
        poses = {
            name: Pose(vector([value + gauss(0.0, NOISE_STD_M) for value in position]), _LEVEL)
            for name, position in self._fleet.positions.items()
        }
        poses["box"] = self._box
        frame = MocapFrame(self._index, now, poses, now)
        self._index += 1
        return frame

    async def close(self) -> None:
        """Nothing to stop."""
