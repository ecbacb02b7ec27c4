"""Rolls: the tip the station reports is the box's own, and a box that slides is stopped."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from groundstation.mission import load_mission
from groundstation.reports import State, TickReport
from groundstation.state_machine import tip_since
from groundstation.station import Outcome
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
    done = [t for t in roll if t.state is State.DONE and "slides" in t.reason]
    assert len(done) == 1 and done[0].warning
    # Stopped within a few centimetres of sliding (each retry used to push it ~0.28 m on).
    assert flight.box_before is not None
    slid = np.linalg.norm((flight.truth.box.position - flight.box_before.position)[:2])
    assert slid < 0.1
    # The landing is announced like every other end, and happens.
    landing = [t for t in flight.transitions if t.time_s >= done[0].time_s and t.warning]
    assert any(t.state is State.LANDING and "landing" in t.reason for t in landing)
    assert max(heights(flight.truth)) < ON_FLOOR_M


@pytest.mark.parametrize("seed", [2, 5])
def test_the_roll_after_a_drag_starts_with_the_cable_at_its_contact_height(seed: int) -> None:
    # Before: closing in on a straight line from the approach lowered the cable's loop with
    # the quads, so it met the rear face 2.3 cm above the floor instead of at 12 cm; pulled
    # there, the box slid on these seeds and the roll was stopped.
    mission = load_mission(MISSIONS / "drag_then_roll.yaml").mission
    roll = mission.plan[3]
    assert roll.action == "roll"
    height = roll.contact.height_m
    box_height = mission.box.size_m[2]
    heights_at_start: list[float] = []

    def note_action(flight: Flight, report: TickReport, truth: Truth) -> None:
        if report.action == "roll" and report.state == "action" and flight.once("action"):
            heights_at_start.extend(float(c.position[2]) for c in truth.contacts)

    flight = Flight(mission, seed=seed, during=note_action)
    assert heights_at_start, "the cable touched the box nowhere when the roll began"
    assert height - 0.04 <= min(heights_at_start)
    assert max(heights_at_start) < box_height - 0.01  # on the rear face, not over its top
    assert flight.result.outcome is Outcome.COMPLETED, flight.result.reason


def test_the_reported_tip_is_the_boxs_rotation_about_its_pivot_edge() -> None:
    start: dict[str, np.ndarray] = {}
    reported: list[tuple[float, float]] = []
    true: list[tuple[float, float]] = []

    def compare(flight: Flight, report: TickReport, truth: Truth) -> None:
        rotation = Rotation.from_quat(truth.box.quaternion_xyzw).as_matrix()
        if report.action != "roll":
            start["rotation"] = rotation  # the box as the roll step finds it
            return
        if math.isfinite(report.desired_tip_rad):  # a face being tipped
            reported.append((report.frame.time_s, report.box_tip_rad))
        true.append((truth.time_s, tip_since(start["rotation"], rotation, 0.0)))

    flight = Flight("roll", during=compare)
    assert flight.result.outcome is Outcome.COMPLETED, flight.result.reason
    times, tips = np.array(reported).T
    # Against the truth when the frame was captured, apart from the mocap's attitude noise
    # (σ 1.15° = 0.020 rad a frame, raw: the tip is not smoothed, it would lag the fall).
    true_then = np.interp(times, *np.array(true).T)
    error = (tips - true_then)[times >= true[0][0]]
    assert np.sqrt(np.mean(error**2)) < 0.025
    assert np.max(np.abs(error)) < 5 * 0.020
    everything = np.array([r.box_tip_rad for r in flight.reports])
    assert np.nanmax(everything) == pytest.approx(math.pi / 2, abs=0.02)
    # Once the step is done the box settles onto its new face: a quarter turn to the end.
    after = np.array([r.box_tip_rad for r in flight.reports if r.step == 2])
    assert np.nanmax(np.abs(after - math.pi / 2)) < 0.01
    assert flight.reports[-1].faces_rolled == 1
    # Before the roll the parked box is not tipped: noise is not tipping.
    before = [r.box_tip_rad for r in flight.reports if r.step == 0]
    assert np.nanmax(before) < math.radians(1.0)
    # The profile's wanted tip, during the action only, rises from 0 toward a quarter turn.
    wanted = [r.desired_tip_rad for r in flight.reports if math.isfinite(r.desired_tip_rad)]
    assert wanted and all(r.state == "action" for r in flight.reports if r.desired_tip_rad >= 0)
    assert wanted[0] == pytest.approx(0.0, abs=0.02)
    assert np.all(np.diff(wanted) >= 0.0) and max(wanted) < math.pi / 2  # the box fell first
