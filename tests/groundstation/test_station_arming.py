"""The station arms and waits on the ground until every vehicle says it is armed; a vehicle's
fault (an autopilot refusing, or leaving its mode in flight) ends the flight in its words.

The simulated lab's fleet is wrapped so that arming takes some frames, is refused, or a
vehicle reports a fault while flying, as a PX4 over MAVLink can.
"""

from __future__ import annotations

import asyncio
import dataclasses

import pytest

from drivers.sim import SimBackend, SimFleet
from groundstation.mission import load_mission
from groundstation.reports import State, TickReport
from groundstation.station import Outcome, Station
from groundstation.types import VehicleStatus
from sim.lab import SimLab
from tests.groundstation.station_flights import MISSIONS

pytestmark = pytest.mark.slow

REFUSAL = "arming refused by the vehicle: temporarily rejected (arming denied: no local position)"


class AutopilotFleet(SimFleet):
    """Arms ``frames`` forwarded frames after the request, or refuses; can fault in flight."""

    def __init__(self, lab: SimLab, frames: int | None) -> None:
        super().__init__(lab)
        self.frames = frames
        self.since_arm: int | None = None
        self.fault = {"cf1": "", "cf2": ""}
        self.calls: list[str] = []

    def arm(self) -> None:
        self.calls.append("arm")
        self.since_arm = 0
        if self.frames is None:
            self.fault["cf2"] = REFUSAL

    def disarm(self) -> None:
        self.calls.append("disarm")
        super().disarm()

    def forward_mocap(self, frame: object) -> None:
        if self.since_arm is not None:
            self.since_arm += 1
            if self.frames is not None and self.since_arm == self.frames:
                super().arm()

    def status(self) -> dict[str, VehicleStatus]:
        return {
            name: dataclasses.replace(status, fault=self.fault[name])
            for name, status in super().status().items()
        }


def fly(frames: int | None, during=None) -> tuple[Station, AutopilotFleet, list[TickReport]]:
    mission = load_mission(MISSIONS / "hover.yaml").mission
    backend = SimBackend(mission, seed=3, speed=None)
    fleet = AutopilotFleet(backend.lab, frames)
    station = Station(mission, fleet, backend.mocap)
    reports: list[TickReport] = []

    def tick(report: TickReport) -> None:
        reports.append(report)
        if during is not None:
            during(fleet, report)

    station.tick_subscribers.append(tick)
    try:
        station.result = asyncio.run(station.run())
    finally:
        backend.close()
    return station, fleet, reports


def test_the_station_waits_on_the_ground_until_the_vehicles_report_armed() -> None:
    station, _, reports = fly(frames=25)
    ground = [r for r in reports if r.state == State.PREFLIGHT.value]
    assert len(ground) == 25  # up to the tick whose forwarded frame armed them
    assert all(r.setpoints == {} and r.flight_start_s is None for r in ground)
    assert station.result.outcome is Outcome.COMPLETED


def test_a_refused_arming_ends_the_flight_before_take_off_in_the_vehicles_words() -> None:
    station, fleet, reports = fly(frames=None)
    assert station.result.outcome is Outcome.FAILED
    assert station.result.reason == f"cf2: {REFUSAL}"
    assert fleet.calls == ["arm", "disarm"]
    assert all(r.setpoints == {} for r in reports)
    assert not any(s.armed for r in reports for s in r.statuses.values())


def test_a_fault_in_flight_lands_both() -> None:
    def leave_offboard(fleet: AutopilotFleet, report: TickReport) -> None:
        if report.action == "move":
            fleet.fault["cf1"] = "not in OFFBOARD but in AUTO.LOITER, not asked for"

    station, _, reports = fly(frames=1, during=leave_offboard)
    assert station.result.outcome is Outcome.ABORTED
    assert station.result.reason == (
        "cf1: not in OFFBOARD but in AUTO.LOITER, not asked for: landing"
    )
    assert reports[-1].state == State.DONE.value
