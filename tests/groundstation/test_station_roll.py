"""A roll whose box slides instead of tipping is stopped, not retried into the distance."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from groundstation.mission import load_mission
from groundstation.state_machine import State
from groundstation.station import Outcome, TickReport
from sim.lab import Truth
from tests.groundstation.station_flights import MISSIONS, ON_FLOOR_M, Flight, heights

pytestmark = pytest.mark.slow


def test_a_roll_on_a_slippery_floor_is_stopped_when_the_box_slides(tmp_path: Path) -> None:
    text = (MISSIONS / "roll.yaml").read_text().replace("friction: 1.0", "friction: 0.2")
    path = tmp_path / "slippery_roll.yaml"
    path.write_text(text)
    mission = load_mission(path).mission
    assert mission.surface.friction == 0.2

    def note_action(flight: Flight, report: TickReport, truth: Truth) -> None:
        if report.action == "roll" and report.state == "action" and flight.once("action"):
            flight.box_before = truth.box

    flight = Flight(mission, during=note_action)
    assert flight.result.outcome is Outcome.FAILED
    assert "the box slides instead of tipping" in flight.result.reason
    roll = [t for t in flight.transitions if t.action == "roll"]
    assert not any("retrying" in t.reason for t in roll)
    assert [t.state for t in roll].count(State.ACTION) == 1
    done = [t for t in roll if t.state is State.DONE]
    assert len(done) == 1 and done[0].warning
    # Stopped within a few centimetres of sliding (each retry used to push it ~0.28 m on).
    assert flight.box_before is not None
    slid = np.linalg.norm((flight.truth.box.position - flight.box_before.position)[:2])
    assert slid < 0.1
    # The landing is announced like every other end, and happens.
    landing = [t for t in flight.transitions if t.time_s >= done[0].time_s and t.warning]
    assert any(t.state is State.LANDING and "landing" in t.reason for t in landing)
    assert max(heights(flight.truth)) < ON_FLOOR_M
