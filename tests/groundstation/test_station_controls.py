"""The operator's controls on a flying station: start, hold and resume, switch, land, stop.

Every control is requested from a tick subscriber (the loop's thread, between ticks, as the
dashboard does), and what it did is checked against the simulator's ground truth.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from groundstation.mission import load_mission
from groundstation.mission.plan import build_plan
from groundstation.mission.schema import Mission
from groundstation.reports import State, TickReport
from groundstation.station import Outcome
from groundstation.types import VEHICLES
from sim.lab import Truth
from tests.groundstation.station_flights import (
    MISSIONS,
    ON_FLOOR_M,
    RATE_HZ,
    TICK_S,
    Flight,
    heights,
    quad_positions,
)

pytestmark = pytest.mark.slow


def rotation_angle_rad(q0: np.ndarray, q1: np.ndarray) -> float:
    """Angle of the rotation between two attitudes (rad)."""
    return 2.0 * math.acos(min(1.0, abs(float(np.dot(q0, q1)))))


# --- start ----------------------------------------------------------------------------------

WAIT_S = 2.0


def test_waits_on_the_floor_until_started_then_flies_the_mission() -> None:
    def start_later(flight: Flight, report: TickReport, truth: Truth) -> None:
        if report.state == "waiting" and report.frame.time_s >= WAIT_S and flight.once("start"):
            flight.station.request_start()

    flight = Flight("hover", wait_for_start=True, during=start_later)
    assert flight.result.outcome is Outcome.COMPLETED, flight.result.reason

    states = [r.state for r in flight.reports]
    first_flying = next(i for i, s in enumerate(states) if s != "waiting")
    assert "waiting" not in states[first_flying:]  # waiting only before the flight
    waiting = flight.ticks(lambda r: r.state == "waiting")
    assert len(waiting) == first_flying >= WAIT_S * RATE_HZ
    assert waiting[-1][0].frame.time_s >= WAIT_S
    for report, truth in waiting:
        assert report.setpoints == {}
        assert report.step == 0 and report.action == "takeoff"
        assert not any(status.armed for status in report.statuses.values())
        assert max(heights(truth)) < ON_FLOOR_M
    # Nothing happened before the start: the take-off begins after it.
    assert flight.transitions[0].state is State.TAKING_OFF
    assert flight.transitions[0].time_s > flight.marks["start"]
    assert flight.reports[first_flying].frame.time_s > flight.marks["start"]
    assert max(max(heights(t)) for t in flight.truths) > 0.5
    assert [p.action for p in flight.result.metrics.phases] == [
        s.action for s in flight.station.plan
    ]
    assert all(p.success for p in flight.result.metrics.phases)
    assert max(heights(flight.truth)) < ON_FLOOR_M  # landed at the end


@pytest.mark.parametrize("control", ["land", "emergency stop"])
def test_stop_while_waiting_ends_without_taking_off(control: str) -> None:
    def stop(flight: Flight, report: TickReport, truth: Truth) -> None:
        if report.frame.time_s >= 1.0 and flight.once("stop"):
            if control == "land":
                flight.station.request_stop("land requested from the dashboard")
            else:
                flight.station.request_emergency_stop()

    flight = Flight("hover", wait_for_start=True, during=stop)
    assert flight.result.outcome is Outcome.INTERRUPTED
    expected = "land requested" if control == "land" else "emergency stop before take-off"
    assert expected in flight.result.reason
    assert flight.transitions == []  # no step ever began
    assert all(r.state == "waiting" and r.setpoints == {} for r in flight.reports)
    assert flight.reports[-1].frame.time_s < flight.marks["stop"] + 0.05  # returned at once
    assert max(max(heights(t)) for t in [*flight.truths, flight.truth]) < ON_FLOOR_M
    for status in flight.final_status.values():
        assert not status.armed and not status.flying
    assert flight.result.metrics.phases == ()


def test_start_refused_while_mocap_misses_a_body() -> None:
    hide_from, hide_until, first_try, second_try = 0.2, 2.0, 1.0, 2.5

    def operate(flight: Flight, report: TickReport, truth: Truth) -> None:
        t = report.frame.time_s
        if report.state == "waiting":
            if t >= hide_from and flight.once("hide"):
                flight.backend.lab.mocap.block("box", until_s=hide_until)
            if t >= first_try and flight.once("first try"):
                flight.station.request_start()
            if t >= second_try and flight.once("second try"):
                flight.station.request_start()
        elif report.step == 1 and flight.once("stop"):  # take-off done: seen enough
            flight.station.request_stop("seen enough")

    flight = Flight("hover", wait_for_start=True, during=operate)
    # The block really hid the box from the frames the first start saw.
    hidden = [r for r in flight.reports if hide_from + 0.05 < r.frame.time_s < hide_until]
    assert hidden and all("box" not in r.frame.poses for r in hidden)

    refusals = [t for t in flight.transitions if t.reason.startswith("cannot start")]
    assert len(refusals) == 1, flight.reasons()
    refusal = refusals[0]
    assert refusal.warning and refusal.state is State.WAITING
    assert "box" in refusal.reason and "cf1" not in refusal.reason
    assert flight.marks["first try"] < refusal.time_s < flight.marks["first try"] + 0.05
    # Still waiting (and on the floor) after the refusal, even once the box is seen again:
    # the refused start is not remembered.
    waiting = flight.ticks(lambda r: r.state == "waiting")
    assert waiting[-1][0].frame.time_s >= flight.marks["second try"]
    assert all(r.setpoints == {} and max(heights(t)) < ON_FLOOR_M for r, t in waiting)
    # The second start flew.
    takeoff_done = next(t for t in flight.transitions if t.state is State.DONE)
    assert takeoff_done.action == "takeoff" and takeoff_done.reason.startswith("hovering")
    assert takeoff_done.time_s > flight.marks["second try"] + 3.0
    assert max(max(heights(t)) for t in flight.truths) > 0.5
    assert flight.result.outcome is Outcome.INTERRUPTED and flight.result.reason == "seen enough"
    assert max(heights(flight.truth)) < ON_FLOOR_M


# --- hold and resume ------------------------------------------------------------------------

HOLD_AFTER_S = 2.0
HOLD_FOR_S = 2.0


def hold_once(step: int, state: str | None = None) -> Callable[[Flight, TickReport, Truth], None]:
    """Hold ``HOLD_AFTER_S`` into a step (or into one of its states), for ``HOLD_FOR_S``."""

    def operate(flight: Flight, report: TickReport, truth: Truth) -> None:
        t = report.frame.time_s
        if report.step == step and (state is None or report.state == state):
            flight.once("entered")
        entered = flight.marks.get("entered", math.inf)
        if t >= entered + HOLD_AFTER_S and flight.once("hold"):
            flight.station.request_hold(True)
        if t >= flight.marks.get("hold", math.inf) + HOLD_FOR_S and flight.once("release"):
            flight.station.request_hold(False)

    return operate


def held_span(flight: Flight, for_s: float = HOLD_FOR_S) -> tuple[int, int]:
    """Indices of the first and last held tick; the hold is one unbroken run."""
    held = [i for i, r in enumerate(flight.reports) if r.held]
    assert held, "never held"
    assert held == list(range(held[0], held[-1] + 1))
    assert flight.reports[held[-1]].frame.time_s - flight.reports[held[0]].frame.time_s >= (
        for_s - 2 * TICK_S
    )
    return held[0], held[-1]


def excursions(flight: Flight, first: int, last: int) -> np.ndarray:
    """Per held tick, how far the farther quad is from where both were at the first."""
    here = quad_positions(flight.truths[first])
    return np.array(
        [
            np.linalg.norm(quad_positions(t) - here, axis=1).max()
            for t in flight.truths[first : last + 1]
        ]
    )


def assert_still(flight: Flight, last: int) -> None:
    """Over the hold's last second, neither quad moves more than a centimetre."""
    settled = np.array([quad_positions(t) for t in flight.truths[last - RATE_HZ : last + 1]])
    assert np.ptp(settled, axis=0).max() < 0.01


def test_hold_stops_a_move_in_place_and_resume_finishes_it() -> None:
    flight = Flight("hover", during=hold_once(step=2))
    assert flight.result.outcome is Outcome.COMPLETED, flight.result.reason
    first, last = held_span(flight)
    assert all(r.step == 2 and r.action == "move" for r in flight.reports[first : last + 1])

    # They were moving when held (the quarter turn, mid-way) ...
    at_hold = flight.truths[first]
    assert min(np.linalg.norm(at_hold.vehicles[n].velocity) for n in VEHICLES) > 0.1
    # ... and stopped within a few cm of where they were, then stayed still. (Measured: 3.4 cm
    # at most, ~1.5 cm of it the cable pulling them inward: the hold feeds forward only the
    # cable's vertical pull; without the hold they would go 0.4 m on.)
    drift = excursions(flight, first, last)
    assert drift.max() < 0.04
    assert_still(flight, last)
    # One constant hold setpoint, at rest.
    held_setpoints = [r.setpoints for r in flight.reports[first : last + 1]]
    for setpoints in held_setpoints:
        for name in VEHICLES:
            assert np.array_equal(setpoints[name].position, held_setpoints[0][name].position)
            assert not setpoints[name].velocity.any()
    # At the held height: the feed-forward carries the cable's weight (measured: within 3 mm;
    # without it they sagged 1.7 cm).
    for name in VEHICLES:
        held_z = held_setpoints[-1][name].position[2]
        assert flight.truths[last].vehicles[name].position[2] == pytest.approx(held_z, abs=0.006)

    held = [t for t in flight.transitions if t.reason == "held by the operator"]
    resumed = [t for t in flight.transitions if t.reason == "resumed by the operator"]
    assert len(held) == len(resumed) == 1
    assert held[0].step == resumed[0].step == 2
    assert held[0].time_s < resumed[0].time_s
    # After the resume the move still reaches its goal: the cable plane across y, 0.6 m span.
    goal = next(t for r, t in zip(flight.reports, flight.truths, strict=True) if r.step == 3)
    cf1, cf2 = goal.vehicles["cf1"].position, goal.vehicles["cf2"].position
    delta = cf2 - cf1
    assert abs(math.remainder(math.atan2(delta[1], delta[0]) - math.pi / 2, math.pi)) < 0.05
    assert math.hypot(delta[0], delta[1]) == pytest.approx(0.6, abs=0.03)
    assert np.linalg.norm((cf1 + cf2)[:2] / 2) < 0.03
    assert all(p.success for p in flight.result.metrics.phases)


def test_hold_during_a_drag_freezes_the_box_and_resumes_along_the_path() -> None:
    flight = Flight("drag_semicircle", during=hold_once(step=1, state="action"))
    assert flight.result.outcome is Outcome.COMPLETED, flight.result.reason
    first, last = held_span(flight)
    held = flight.reports[first : last + 1]
    assert all(r.action == "drag" and r.state == "action" for r in held)

    # The quads and the box stop where they were (the path would have taken them 0.4 m on):
    # the reference freezes, and the quads come to rest at the places it puts them, which
    # are where they were but for the tracking error of that instant (the cable's pull puts
    # the quads 2-10 cm off their places while dragging). Measured: cf1, caught at 0.34 m/s
    # 5.6 cm ahead of its place, brakes within 5.8 cm and rests 1 cm from its place.
    drift = excursions(flight, first, last)
    assert drift.max() < 0.08
    held_places = np.array([held[0].setpoints[name].position for name in VEHICLES])
    assert all(np.array_equal(r.setpoints[n].position, held_places[i])
               for r in held for i, n in enumerate(VEHICLES))  # fmt: skip
    rest = np.array([quad_positions(t) for t in flight.truths[last - RATE_HZ : last + 1]])
    assert np.linalg.norm(rest - held_places, axis=2).max() < 0.03
    assert np.linalg.norm(held_places - quad_positions(flight.truths[first]), axis=1).max() < 0.08
    assert_still(flight, last)
    at_hold = flight.truths[first]
    box_drift = [
        np.linalg.norm((t.box.position - at_hold.box.position)[:2])
        for t in flight.truths[first : last + 1]
    ]
    assert max(box_drift) < 0.05
    box_end = np.array([t.box.position for t in flight.truths[last - RATE_HZ : last + 1]])
    assert np.ptp(box_end, axis=0).max() < 0.005
    # The reference is frozen during the hold and picks up where it stopped: no jump (had the
    # path time run on during the hold, it would have moved 0.4 m).
    before = flight.reports[first - 1]
    after = flight.reports[last + 1]
    assert not before.held and not after.held
    assert all(np.array_equal(r.desired_box[0], before.desired_box[0]) for r in held)
    assert np.linalg.norm(after.desired_box[0] - before.desired_box[0]) < 0.02
    assert abs(math.remainder(after.desired_box[1] - before.desired_box[1], 2 * math.pi)) < 0.02
    # The drag ran its whole path on top of the hold and left the box at the semicircle's end.
    states = [(t.action, t.state) for t in flight.transitions]
    action_start = flight.transitions[states.index(("drag", State.ACTION))].time_s
    drag_done = flight.transitions[states.index(("drag", State.DONE))].time_s
    assert drag_done - action_start >= 15.708 + HOLD_FOR_S
    tracking = [
        np.linalg.norm((r.desired_box[0] - t.box.position)[:2])
        for r, t in zip(flight.reports[last + 1 :], flight.truths[last + 1 :], strict=True)
        if r.desired_box is not None
    ]
    assert len(tracking) > 10 * RATE_HZ
    assert float(np.sqrt(np.mean(np.square(tracking)))) < 0.05
    end = flight.truth.box.position
    assert math.hypot(end[0] - 0.0, end[1] + 1.0) < 0.1


def test_hold_during_take_off_then_resume_climbs_on() -> None:
    def operate(flight: Flight, report: TickReport, truth: Truth) -> None:
        t = report.frame.time_s
        if t >= 1.5 and flight.once("hold"):
            flight.station.request_hold(True)
        if t >= 2.5 and flight.once("release"):
            flight.station.request_hold(False)
        if report.step == 2 and flight.once("stop"):
            flight.station.request_stop("seen enough")

    flight = Flight("hover", during=operate)
    first, last = held_span(flight, for_s=1.0)
    assert all(r.action == "takeoff" for r in flight.reports[first : last + 1])
    height_at_hold = min(heights(flight.truths[first]))
    assert height_at_hold > 0.2  # held in the air, mid-climb
    # Neither quad drops after the hold (until the landing asked for at the end).
    climbing = [t for r, t in zip(flight.reports, flight.truths, strict=True) if r.step <= 1]
    assert min(min(heights(t)) for t in climbing[first:]) > height_at_hold - 0.05
    phases = flight.result.metrics.phases
    assert phases[0].action == "takeoff" and phases[0].success, flight.reasons()
    assert flight.result.outcome is Outcome.INTERRUPTED, flight.result.reason
    assert not any(status.locked for status in flight.final_status.values())


# --- switch between drag and roll ------------------------------------------------------------


def rough_drag_mission(tmp_path: Path) -> Mission:
    """The roll mission's high-friction floor, with a drag along the roll's line instead."""
    text = (MISSIONS / "roll.yaml").read_text()
    start = text.index("  - action: roll")
    end = text.index("  - action: land")
    drag = (
        "  - action: drag\n"
        "    path: {type: line, end_m: [0.5, 0.5], duration_s: 5.5, timing: min_jerk}\n"
    )
    path = tmp_path / "rough_drag.yaml"
    path.write_text(text[:start] + drag + text[end:])
    return load_mission(path).mission


def test_switch_turns_a_drag_into_rolls_that_tip_the_box(tmp_path: Path) -> None:
    def operate(flight: Flight, report: TickReport, truth: Truth) -> None:
        if report.action == "drag" and report.state == "action":
            flight.once("action")
            if report.frame.time_s >= flight.marks["action"] + 1.0 and flight.once("switch"):
                flight.station.request_switch()
                flight.box_before = truth.box
        done = flight.transitions and flight.transitions[-1].reason.startswith("face 1 done")
        if done and flight.once("stop"):
            flight.station.request_stop("seen enough")  # the other two faces are the same

    flight = Flight(rough_drag_mission(tmp_path), during=operate)
    assert flight.result.outcome is Outcome.INTERRUPTED, flight.result.reason
    assert flight.result.reason == "seen enough"
    actions = [r.action for r in flight.reports if r.step == 1]
    switched_at = actions.index("roll")
    assert set(actions[:switched_at]) == {"drag"} and set(actions[switched_at:]) == {"roll"}
    first_roll = next(r for r in flight.reports if r.action == "roll")
    assert first_roll.frame.time_s - flight.marks["switch"] < 2.5 * TICK_S
    assert first_roll.step == 1 and flight.station.plan[1].action == "roll"
    switch_notes = [t for t in flight.transitions if "switch" in t.reason]
    assert len(switch_notes) == 1, flight.reasons()
    note = switch_notes[0]
    assert (note.step, note.action, note.warning) == (1, "drag", False)
    assert "roll" in note.reason
    # 0.47 m of the way left to (0.5, 0.5): three quarter turns of the 0.155 m cube.
    rolls = flight.station.plan[1].roll
    assert rolls.faces == 3 and rolls.heading_rad == pytest.approx(0.0, abs=0.05)
    roll_states = [t.state for t in flight.transitions if t.action == "roll"]
    assert roll_states[:4] == [State.FREE, State.INITIAL_CONTACT, State.ACTION, State.FREE]
    # The box really tipped a quarter turn forward over its edge and rests on its next face.
    before, box = flight.box_before, flight.truth.box
    assert math.degrees(rotation_angle_rad(before.quaternion_xyzw, box.quaternion_xyzw)) >= 85
    assert box.tilt_rad < math.radians(5)
    assert box.position[0] - before.position[0] == pytest.approx(0.155, abs=0.03)
    assert box.position[1] == pytest.approx(0.5, abs=0.03)
    phases = [(p.action, p.success) for p in flight.result.metrics.phases]
    assert phases == [("takeoff", True), ("drag", False), ("roll", False)]  # roll cut short
    assert max(heights(flight.truth)) < ON_FLOOR_M


def test_switch_outside_a_box_step_is_refused() -> None:
    def operate(flight: Flight, report: TickReport, truth: Truth) -> None:
        t = report.frame.time_s
        if report.action == "takeoff" and t >= 1.0 and flight.once("switch take-off"):
            flight.station.request_switch()
        if report.action == "move":
            flight.once("move")
            if t >= flight.marks["move"] + 1.0 and flight.once("switch move"):
                flight.station.request_switch()
            if t >= flight.marks["move"] + 2.0 and flight.once("stop"):
                flight.station.request_stop("seen enough")

    mission = load_mission(MISSIONS / "hover.yaml").mission
    flight = Flight(mission, during=operate)
    refusals = [t for t in flight.transitions if t.reason.startswith("cannot switch")]
    assert [(t.step, t.action, t.warning) for t in refusals] == [
        (0, "takeoff", True),
        (1, "move", True),
    ]
    assert refusals[0].reason == "cannot switch between drag and roll: this is a takeoff step"
    assert refusals[1].reason == "cannot switch between drag and roll: this is a move step"
    # Nothing changed: the same plan, each step flown as planned.
    assert [s.action for s in flight.station.plan] == [s.action for s in build_plan(mission)]
    for index, action in ((0, "takeoff"), (1, "move")):
        assert {r.action for r in flight.reports if r.step == index} == {action}
    takeoff = flight.result.metrics.phases[0]
    assert takeoff.action == "takeoff" and takeoff.success
    at_stop = next(t for t in flight.truths if t.time_s >= flight.marks["stop"])
    assert min(heights(at_stop)) > 0.4  # still flying the move when stopped
    assert flight.result.outcome is Outcome.INTERRUPTED


# --- land and emergency stop ----------------------------------------------------------------


def test_land_from_the_dashboard_mid_drag() -> None:
    reason = "land requested from the dashboard"

    def operate(flight: Flight, report: TickReport, truth: Truth) -> None:
        if report.action == "drag" and report.state == "action":
            flight.once("action")
            if report.frame.time_s >= flight.marks["action"] + 2.0 and flight.once("land"):
                flight.station.request_stop(reason)

    flight = Flight("drag_semicircle", during=operate)
    assert flight.result.outcome is Outcome.INTERRUPTED
    assert flight.result.reason == reason
    aborting = [t for t in flight.transitions if t.reason.startswith("aborting")]
    assert len(aborting) == 1 and reason in aborting[0].reason and aborting[0].warning
    after = [t for t in flight.truths if t.time_s > flight.marks["land"]]
    assert min(heights(after[0])) > 0.15  # in the air when asked to land
    # A controlled descent, not a fall, onto the floor.
    sink = [-min(t.vehicles[n].velocity[2] for n in VEHICLES) for t in after]
    assert max(sink) < 0.6
    assert max(heights(flight.truth)) < ON_FLOOR_M
    assert not any(status.locked for status in flight.final_status.values())
    # From the abort on, the reports say so: landing, no reference to track; then, landed,
    # the ticks on the ground until the vehicles report themselves disarmed.
    ending = [r for r in flight.reports if r.frame.time_s >= aborting[0].time_s]
    landing = [r for r in ending if r.state != "done"]
    assert landing and all(r.state == "landing" and r.desired_box is None for r in landing)
    assert ending[len(landing) :] and all(r.state == "done" for r in ending[len(landing) :])
    assert not any(r.in_contact or r.desired_box is not None for r in ending)


def test_emergency_stop_mid_flight_cuts_the_motors() -> None:
    def operate(flight: Flight, report: TickReport, truth: Truth) -> None:
        if report.step == 1:
            flight.once("move")
            if report.frame.time_s >= flight.marks["move"] + 1.0 and flight.once("stop"):
                flight.station.request_emergency_stop()

    flight = Flight("hover", during=operate)
    assert flight.result.outcome is Outcome.ABORTED
    assert "emergency stop" in flight.result.reason
    aborting = [t for t in flight.transitions if t.reason.startswith("aborting")]
    assert len(aborting) == 1 and aborting[0].warning and aborting[0].step == 1
    after = flight.ticks(lambda r: r.frame.time_s > flight.marks["stop"] + 2 * TICK_S)
    assert min(heights(after[0][1])) > 0.3  # in the air when stopped
    assert all(r.setpoints == {} for r, _ in after)
    assert all(t.vehicles[n].thrust_n == 0.0 for _, t in after for n in VEHICLES)
    assert max(-min(t.vehicles[n].velocity[2] for n in VEHICLES) for _, t in after) > 1.5
    assert max(heights(flight.truth)) < ON_FLOOR_M  # fell to the floor
    assert all(status.locked for status in flight.final_status.values())
    assert all(r.state == "stopped" for r, _ in after)


def test_switch_to_roll_on_a_slippery_floor_warns_that_the_box_slides_first() -> None:
    def operate(flight: Flight, report: TickReport, truth: Truth) -> None:
        if report.action == "drag" and report.state == "action":
            flight.once("action")
            if report.frame.time_s >= flight.marks["action"] + 0.5 and flight.once("switch"):
                flight.station.request_switch()
        if report.action == "roll" and flight.once("stop"):
            flight.station.request_stop("seen enough")

    flight = Flight("drag_semicircle", during=operate)
    switched = flight.station.plan[1]
    assert switched.action == "roll" and switched.budget is not None
    budget = switched.budget
    assert budget.to_slide_n < budget.to_tip_n  # μ = 0.2: the physics says it slides
    warnings = [t for t in flight.transitions if t.warning and "switched roll" in t.reason]
    assert len(warnings) == 1, flight.reasons()
    reason = warnings[0].reason
    assert f"slides ({budget.to_slide_n:.2f} N) before it tips ({budget.to_tip_n:.2f} N)" in reason
    assert f"μ = {switched.friction:g}" in reason and reason.endswith("drag it")


@pytest.mark.parametrize("ending", ["mission done", "land requested"])
def test_landed_vehicles_are_disarmed_and_the_reports_say_so(ending: str) -> None:
    def operate(flight: Flight, report: TickReport, truth: Truth) -> None:
        if ending == "land requested" and report.step == 1 and flight.once("land"):
            flight.station.request_stop("land requested from the dashboard")

    flight = Flight("hover", during=operate)
    expected = Outcome.COMPLETED if ending == "mission done" else Outcome.INTERRUPTED
    assert flight.result.outcome is expected
    assert max(heights(flight.truth)) < ON_FLOOR_M
    for status in flight.final_status.values():
        assert not status.armed and not status.locked
    last = flight.transitions[-1]
    assert last.reason == "landed and disarmed" and not last.warning
    # The flight's last ticks (the log's status channels, the dashboard) show it disarmed.
    assert flight.reports[-1].state == "done"
    assert not any(s.armed for s in flight.reports[-1].statuses.values())
    assert flight.reports[-1].frame.time_s - last.time_s < 2 * TICK_S
