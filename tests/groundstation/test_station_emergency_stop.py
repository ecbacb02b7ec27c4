"""The emergency stop wins in every state: motors off within one tick of the request.

Each case flies a shipped mission in the simulated lab, brings the station into one state
(waiting for Start, pre-flight, taking off, flying, held by the operator, held by stale mocap,
the mission's own landing, and the landings of an abort: Land, Ctrl-C, a lost link, a failed
step) and requests the emergency stop from a tick subscriber, as the dashboard does. The
simulator's truth must show the motors of every reachable vehicle off from the next tick on.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import pytest

from drivers.sim import SimFleet
from groundstation.reports import TickReport
from groundstation.station import Outcome
from groundstation.types import VEHICLES
from sim.lab import SimLab, Truth
from tests.groundstation.station_flights import ON_FLOOR_M, TICK_S, Flight, SettlingFleet, heights

pytestmark = pytest.mark.slow

Trigger = Callable[[Flight, TickReport, Truth], bool]
"""Called every tick before the stop: may act on the flight; True once the state is reached."""


@dataclass(frozen=True)
class Case:
    mission: str
    state: str
    """The reported state at the request."""
    trigger: Trigger
    outcome: Outcome
    airborne: bool = True
    """Whether the quads are in the air when the stop is requested."""
    wait_for_start: bool = False
    fleet: Callable[[SimLab], SimFleet] | None = None
    held_by: str | None = None
    """Who holds the vehicles at the request: the operator, or the safety monitor."""


def _after(state: str, seconds: float = 0.0, step: int | None = None) -> Trigger:
    """True ``seconds`` after the reports first say ``state`` (in ``step``, if given)."""

    def trigger(flight: Flight, report: TickReport, truth: Truth) -> bool:
        if report.state != state or (step is not None and report.step != step):
            return False
        key = f"{state}@{step}"
        flight.once(key)
        return report.frame.time_s >= flight.marks[key] + seconds

    return trigger


def _then(first: Callable[[Flight, TickReport, Truth], bool], act: Callable[[Flight], None],
          state: str, seconds: float) -> Trigger:  # fmt: skip
    """Once ``first`` holds, ``act`` once; then ``seconds`` into ``state``."""
    later = _after(state, seconds)

    def trigger(flight: Flight, report: TickReport, truth: Truth) -> bool:
        if "acted" not in flight.marks and first(flight, report, truth):
            flight.once("acted")
            act(flight)
            return False
        return "acted" in flight.marks and later(flight, report, truth)

    return trigger


def _moving(flight: Flight, report: TickReport, truth: Truth) -> bool:
    return report.step == 1 and min(heights(truth)) > 0.4


def _dragging(flight: Flight, report: TickReport, truth: Truth) -> bool:
    return report.action == "drag" and report.state == "action"


def _block_cf1(flight: Flight) -> None:
    flight.backend.lab.mocap.block("cf1", flight.now + 0.5)


def _lose_cf2(flight: Flight) -> None:
    flight.fleet.lose_link("cf2")  # type: ignore[attr-defined]


CASES = {
    "waiting": Case(
        "hover", "waiting", _after("waiting", 0.5), Outcome.INTERRUPTED, airborne=False,
        wait_for_start=True,
    ),
    "preflight": Case(
        "hover", "preflight", _after("preflight", 0.2), Outcome.INTERRUPTED, airborne=False,
        fleet=lambda lab: SettlingFleet(lab, frames=None),
    ),
    "taking off": Case("hover", "taking_off", _after("taking_off", 1.0), Outcome.ABORTED),
    "flying": Case("hover", "flying", _after("flying", 1.0, step=1), Outcome.ABORTED),
    "held by the operator": Case(
        "hover", "flying",
        _then(_moving, lambda f: f.station.request_hold(), "flying", 1.5),
        Outcome.ABORTED, held_by="operator",
    ),
    "held for stale mocap": Case(
        "drag_semicircle", "action", _then(_dragging, _block_cf1, "action", 0.3), Outcome.ABORTED,
        held_by="safety monitor",
    ),
    "the mission's landing": Case("hover", "landing", _after("landing", 0.5), Outcome.ABORTED),
    "landing after Land": Case(
        "drag_semicircle", "landing",
        _then(_dragging, lambda f: f.station.request_stop("land requested from the dashboard"),
              "landing", 1.0),
        Outcome.INTERRUPTED,
    ),
    "landing after Ctrl-C": Case(
        "hover", "landing",
        _then(_moving, lambda f: f.station.request_stop(), "landing", 0.5),
        Outcome.INTERRUPTED,
    ),
    "landing after a lost link": Case(
        "hover", "landing", _then(_moving, _lose_cf2, "landing", 1.0), Outcome.ABORTED
    ),
}  # fmt: skip


@pytest.mark.parametrize("name", list(CASES))
def test_emergency_stop_cuts_the_motors_within_one_tick(name: str) -> None:
    case = CASES[name]

    def operate(flight: Flight, report: TickReport, truth: Truth) -> None:
        if "stop" not in flight.marks and case.trigger(flight, report, truth):
            assert report.state == case.state
            flight.once("stop")
            flight.marks["airborne"] = min(heights(truth))
            holds = [t for t in flight.transitions if "holding position" in t.reason]
            held_by = "operator" if report.held else "safety monitor" if holds else None
            assert held_by == case.held_by
            flight.station.request_emergency_stop()

    flight = Flight(
        case.mission,
        wait_for_start=case.wait_for_start,
        during=operate,
        fleet=case.fleet,
    )
    assert "stop" in flight.marks, f"never reached {case.state}"
    assert (flight.marks["airborne"] > ON_FLOOR_M) == case.airborne
    assert flight.result.outcome is case.outcome
    assert "emergency stop" in flight.result.reason
    for vehicle in VEHICLES:  # locked: nothing restarts the motors but a reset
        assert flight.final_status[vehicle].locked, vehicle
        assert not flight.final_status[vehicle].flying, vehicle
    if not case.airborne:  # on the ground the station returns at the next tick
        assert flight.reports[-1].frame.time_s < flight.marks["stop"] + 1.5 * TICK_S
        assert all(flight.truth.vehicles[v].thrust_n == 0.0 for v in VEHICLES)
        return
    # The tick after the request cuts the motors: from the physics after it, no thrust.
    after = flight.ticks(lambda r: r.frame.time_s > flight.marks["stop"] + 1.5 * TICK_S)
    assert after, "the flight ended without a tick after the stop"
    for report, truth in after:
        assert report.setpoints == {} and report.state == "stopped"
        for vehicle in VEHICLES:
            assert truth.vehicles[vehicle].thrust_n == 0.0, (vehicle, report.frame.time_s)
    assert max(heights(flight.truth)) < ON_FLOOR_M  # fell to the floor


def test_an_emergency_stop_during_a_landing_is_announced_once() -> None:
    def operate(flight: Flight, report: TickReport, truth: Truth) -> None:
        if _dragging(flight, report, truth) and flight.once("land"):
            flight.station.request_stop("land requested from the dashboard")
        if report.state == "landing" and report.frame.time_s > flight.marks["land"] + 1.0:
            flight.station.request_emergency_stop()  # pressed again and again

    flight = Flight("drag_semicircle", during=operate)
    stops = [t for t in flight.transitions if "emergency stop" in t.reason]
    assert len(stops) == 1 and stops[0].warning
    assert "during the landing" in stops[0].reason
    assert flight.result.reason == (
        "land requested from the dashboard; then emergency stop requested during the "
        "landing: motors off"
    )
