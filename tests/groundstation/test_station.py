"""The station flying the shipped missions in the simulated lab, and its safety paths.

Errors are recomputed from the simulator's ground truth, not from the station's estimates.
"""

from __future__ import annotations

import asyncio
import math
from pathlib import Path

import numpy as np
import pytest

from drivers.sim import SimBackend
from groundstation.mission import load_mission
from groundstation.reports import TickReport
from groundstation.station import Outcome, Station
from tests.heap import is_walked

pytestmark = pytest.mark.slow

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


class Flight:
    """A mission flown at full speed, with ground truth sampled at every tick."""

    def __init__(self, name: str, seed: int = 1, during=None) -> None:
        self.mission = load_mission(MISSIONS / f"{name}.yaml").mission
        self.backend = SimBackend(self.mission, seed=seed, speed=None)
        self.station = Station(self.mission, self.backend.fleet, self.backend.mocap)
        self.errors: list[np.ndarray] = []
        self.yaw_errors: list[float] = []
        self.formation_errors: list[float] = []
        self.start_rotation = None
        self.transitions = []
        self._during = during
        self.station.tick_subscribers.append(self._tick)
        self.station.transition_subscribers.append(self.transitions.append)
        self.result = asyncio.run(self.station.run())
        self.truth = self.backend.lab.truth()
        self.backend.close()

    def _tick(self, report: TickReport) -> None:
        truth = self.backend.lab.truth()
        if self.start_rotation is None:
            self.start_rotation = truth.box.quaternion_xyzw
        if report.desired_box is not None:
            position, yaw = report.desired_box
            self.errors.append((position - truth.box.position)[:2])
            estimate = self.station.estimator.box(report.frame.time_s)
            self.yaw_errors.append(math.remainder(yaw - estimate.yaw_rad, 2 * math.pi))
        if report.action in ("move", "hold") and report.setpoints:
            for name, setpoint in report.setpoints.items():
                gap = np.linalg.norm(setpoint.position - truth.vehicles[name].position)
                self.formation_errors.append(float(gap))
        if self._during is not None:
            self._during(self, report)

    @property
    def position_rms_m(self) -> float:
        return float(np.sqrt(np.mean(np.sum(np.array(self.errors) ** 2, axis=1))))

    @property
    def yaw_rms_rad(self) -> float:
        return float(np.sqrt(np.mean(np.square(self.yaw_errors))))


def rotation_angle_rad(q0: np.ndarray, q1: np.ndarray) -> float:
    """Angle of the rotation between two attitudes (rad)."""
    return 2.0 * math.acos(min(1.0, abs(float(np.dot(q0, q1)))))


def test_drag_semicircle_tracks_the_papers_path() -> None:
    flight = Flight("drag_semicircle")
    assert flight.result.outcome is Outcome.COMPLETED, flight.result.reason
    assert len(flight.errors) > 15 * 120  # the whole 15.7 s path was tracked
    assert flight.position_rms_m <= 0.05
    assert flight.yaw_rms_rad <= 0.1
    end = flight.truth.box.position
    assert np.hypot(end[0] - 0.0, end[1] + 1.0) < 0.1  # at the end of the semicircle
    assert all(flight.truth.vehicles[n].position[2] < 0.1 for n in ("cf1", "cf2"))  # landed


def test_roll_tips_the_box_a_full_face() -> None:
    flight = Flight("roll")
    assert flight.result.outcome is Outcome.COMPLETED, flight.result.reason
    box = flight.truth.box
    assert math.degrees(rotation_angle_rad(flight.start_rotation, box.quaternion_xyzw)) >= 85
    assert box.tilt_rad < math.radians(5)  # at rest on its next face
    assert box.position[0] == pytest.approx(0.155, abs=0.04)


def test_drag_then_roll_performs_every_phase() -> None:
    flight = Flight("drag_then_roll")
    assert flight.result.outcome is Outcome.COMPLETED, flight.result.reason
    phases = flight.result.metrics.phases
    assert [p.action for p in phases] == ["takeoff", "move", "drag", "roll", "land"]
    assert all(p.success for p in phases)
    states = {(t.action, t.state.value) for t in flight.transitions}
    for action in ("drag", "roll"):
        for state in ("free", "initial_contact", "action", "done"):
            assert (action, state) in states


def test_hover_holds_the_formation() -> None:
    flight = Flight("hover")
    assert flight.result.outcome is Outcome.COMPLETED, flight.result.reason
    assert max(flight.formation_errors) < 0.02


def test_lost_mocap_lands_both_and_fails() -> None:
    def occlude(flight: Flight, report: TickReport) -> None:
        if report.action == "drag" and report.state == "action":
            flight.backend.lab.mocap.block("box", until_s=report.frame.time_s + 2.0)

    flight = Flight("drag_semicircle", during=occlude)
    assert flight.result.outcome is Outcome.ABORTED
    assert "box" in flight.result.reason
    assert all(flight.truth.vehicles[n].position[2] < 0.1 for n in ("cf1", "cf2"))


def test_lost_link_lands_the_other_vehicle() -> None:
    def cut(flight: Flight, report: TickReport) -> None:
        if report.frame.time_s > 5.0:
            flight.backend.fleet.lose_link("cf2")

    flight = Flight("hover", during=cut)
    assert flight.result.outcome is Outcome.ABORTED
    assert "cf2" in flight.result.reason
    assert flight.truth.vehicles["cf1"].position[2] < 0.1
    assert not flight.backend.lab.vehicle("cf1").status.flying
    assert not flight.backend.lab.vehicle("cf1").status.armed  # disarmed once landed
    # The vehicle the station cannot reach is not said to be disarmed.
    last = flight.transitions[-1]
    assert last.warning and last.reason.startswith("landed; cf2 not disarmed: its link is lost")


def test_stop_request_lands_before_returning() -> None:
    def interrupt(flight: Flight, report: TickReport) -> None:
        if report.frame.time_s > 6.0:
            flight.station.request_stop()

    flight = Flight("hover", during=interrupt)
    assert flight.result.outcome is Outcome.INTERRUPTED
    assert all(flight.truth.vehicles[n].position[2] < 0.1 for n in ("cf1", "cf2"))


def test_the_heap_of_before_the_flight_is_frozen_while_flying_and_only_then() -> None:
    """A full collection during the flight walks only what the flight made (a walk of the
    whole heap holds the loop for 20-30 ms): the station, the lab, the libraries are frozen
    from the first tick to the last, and walked again once the flight is over."""
    seen: list[tuple[bool, bool]] = []

    def look(flight: Flight, report: TickReport) -> None:
        made_in_flight = [report.frame.index]
        seen.append((is_walked(flight.station), is_walked(made_in_flight)))
        if report.frame.time_s > 4.0:
            flight.station.request_stop()

    flight = Flight("hover", during=look)
    assert flight.result.outcome is Outcome.INTERRUPTED
    assert len(seen) > 400 and set(seen) == {(False, True)}
    assert is_walked(flight.station)


def test_same_seed_same_flight() -> None:
    first = Flight("roll", seed=5).result.metrics
    again = Flight("roll", seed=5).result.metrics
    assert first.box_position_error_rms_m == again.box_position_error_rms_m
    assert first.ticks == again.ticks


def test_auto_step_rolls_on_high_friction(tmp_path: Path) -> None:
    text = (MISSIONS / "roll.yaml").read_text()
    start = text.index("  - action: roll")
    end = text.index("  - action: land")
    auto = "  - action: auto\n    target_m: [0.155, 0.5]\n    duration_s: 4.0\n"
    path = tmp_path / "auto.yaml"
    path.write_text(text[:start] + auto + text[end:])
    mission = load_mission(path).mission
    backend = SimBackend(mission, seed=2, speed=None)
    try:
        station = Station(mission, backend.fleet, backend.mocap)
        assert station.plan[1].action == "roll" and "tips" in station.plan[1].reason
        result = asyncio.run(station.run())
        box = backend.lab.truth().box
    finally:
        backend.close()
    assert result.outcome is Outcome.COMPLETED, result.reason
    assert box.position[0] == pytest.approx(0.155, abs=0.04)
