"""Stations flown in the simulated lab at full speed, with every tick's report and truth kept.

Shared by the station tests: the operator's controls, the emergency stop in every state,
the pre-flight estimator check.
"""

from __future__ import annotations

import asyncio
import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np

from drivers.base import FleetDriver
from drivers.sim import SimBackend, SimFleet
from groundstation.mission import load_mission
from groundstation.mission.schema import Mission
from groundstation.reports import TickReport, Transition
from groundstation.station import Station
from groundstation.types import VEHICLES, MocapFrame, VehicleStatus
from sim.lab import BoxTruth, SimLab, Truth

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
RATE_HZ = 120
TICK_S = 1.0 / RATE_HZ
ON_FLOOR_M = 0.05
"""A quad's centre of mass stands 0.015 m up when on the floor."""


class Flight:
    """A mission flown at full speed; every tick's report and ground truth are kept."""

    def __init__(
        self,
        mission: str | Mission,
        *,
        seed: int = 1,
        wait_for_start: bool = False,
        during: Callable[[Flight, TickReport, Truth], None] | None = None,
        fleet: Callable[[SimLab], FleetDriver] | None = None,
    ) -> None:
        if isinstance(mission, str):
            mission = load_mission(MISSIONS / f"{mission}.yaml").mission
        self.mission = mission
        self.backend = SimBackend(mission, seed=seed, speed=None)
        self.fleet = self.backend.fleet if fleet is None else fleet(self.backend.lab)
        self.station = Station(
            mission, self.fleet, self.backend.mocap, wait_for_start=wait_for_start
        )
        self.reports: list[TickReport] = []
        self.truths: list[Truth] = []
        self.transitions: list[Transition] = []
        self.marks: dict[str, float] = {}
        self.box_before: BoxTruth | None = None
        self.now = 0.0
        self._during = during
        self.station.tick_subscribers.append(self._tick)
        self.station.transition_subscribers.append(self.transitions.append)
        try:
            self.result = asyncio.run(self.station.run())
            self.truth = self.backend.lab.truth()
            self.final_status = {n: self.backend.lab.vehicle(n).status for n in VEHICLES}
        finally:
            self.backend.close()

    def _tick(self, report: TickReport) -> None:
        truth = self.backend.lab.truth()
        self.reports.append(report)
        self.truths.append(truth)
        self.now = report.frame.time_s
        if self._during is not None:
            self._during(self, report, truth)

    def once(self, key: str) -> bool:
        """True the first time ``key`` is asked for (its time goes into ``marks``)."""
        if key in self.marks:
            return False
        self.marks[key] = self.now
        return True

    def ticks(self, keep: Callable[[TickReport], bool]) -> list[tuple[TickReport, Truth]]:
        return [(r, t) for r, t in zip(self.reports, self.truths, strict=True) if keep(r)]

    def reasons(self) -> list[str]:
        return [t.reason for t in self.transitions]


def heights(truth: Truth) -> list[float]:
    return [float(truth.vehicles[name].position[2]) for name in VEHICLES]


def quad_positions(truth: Truth) -> np.ndarray:
    return np.array([truth.vehicles[name].position for name in VEHICLES])


class SettlingFleet(SimFleet):
    """A simulated fleet whose estimators settle after ``frames`` forwarded frames since reset."""

    def __init__(self, lab: SimLab, frames: int | None) -> None:
        super().__init__(lab)
        self.frames_to_settle = frames
        self.forwarded_since_reset: int | None = None
        self.resets = 0
        self.calls: list[str] = []

    def reset_estimators(self) -> None:
        self.resets += 1
        self.calls.append("reset")
        self.forwarded_since_reset = 0

    def arm(self) -> None:
        self.calls.append("arm")
        super().arm()

    def forward_mocap(self, frame: MocapFrame) -> None:
        if self.forwarded_since_reset is not None:
            self.forwarded_since_reset += 1

    def status(self) -> dict[str, VehicleStatus]:
        count, needed = self.forwarded_since_reset, self.frames_to_settle
        ready = count is not None and needed is not None and count >= needed
        return {
            name: dataclasses.replace(status, estimator_ready=ready)
            for name, status in super().status().items()
        }
