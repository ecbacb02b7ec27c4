"""Before arming, the station resets the onboard estimators and waits on the ground for them.

The simulated lab's fleet estimates from the exact state; here it is wrapped so that its
vehicles report their estimators settled only after some forwarded mocap frames (or never),
as a Crazyflie's Kalman filter does. The time spent on the ground is not the flight's: the
real-time factor counts from the arming.
"""

from __future__ import annotations

import asyncio
import time

import pytest

from drivers.sim import SimBackend
from groundstation.mission import load_mission
from groundstation.reports import State, TickReport
from groundstation.station import ESTIMATOR_SETTLE_TIMEOUT_S, Outcome, Station
from tests.groundstation.station_flights import MISSIONS, SettlingFleet

pytestmark = pytest.mark.slow


def fly(frames: int | None, during=None) -> tuple[Station, SettlingFleet, list[TickReport]]:
    mission = load_mission(MISSIONS / "hover.yaml").mission
    backend = SimBackend(mission, seed=3, speed=None)
    fleet = SettlingFleet(backend.lab, frames)
    station = Station(mission, fleet, backend.mocap)
    reports: list[TickReport] = []

    def tick(report: TickReport) -> None:
        reports.append(report)
        if during is not None:
            during(station, fleet, report)

    station.tick_subscribers.append(tick)
    try:
        station.result = asyncio.run(station.run())
    finally:
        backend.close()
    return station, fleet, reports


def preflight(reports: list[TickReport]) -> list[TickReport]:
    return [r for r in reports if r.state == State.PREFLIGHT.value]


def test_arms_only_once_the_estimators_have_settled():
    station, fleet, reports = fly(frames=30)
    assert fleet.calls[:2] == ["reset", "arm"] and fleet.resets == 1
    ground = preflight(reports)
    assert len(ground) == 30  # one tick per forwarded frame until the 30th
    assert reports[: len(ground)] == ground  # the first ticks of the flight
    for report in ground:
        assert not any(s.armed for s in report.statuses.values())
        assert report.setpoints == {}
    assert station.result.outcome is Outcome.COMPLETED


def test_an_estimator_that_never_settles_ends_the_flight_before_take_off():
    station, fleet, reports = fly(frames=None)
    result = station.result
    assert result.outcome is Outcome.FAILED
    assert "onboard estimator of cf1, cf2 did not settle" in result.reason
    assert "arm" not in fleet.calls
    ground = preflight(reports)
    assert len(ground) == len(reports)
    rate_hz = 120
    assert len(ground) == pytest.approx(ESTIMATOR_SETTLE_TIMEOUT_S * rate_hz, abs=2)
    assert not any(s.armed for r in reports for s in r.statuses.values())


def test_a_stop_or_a_lost_link_during_preflight_ends_it():
    def stop(station: Station, _fleet: SettlingFleet, report: TickReport) -> None:
        if report.frame.index == 10:
            station.request_stop("interrupted by the user")

    station, fleet, _ = fly(frames=None, during=stop)
    assert station.result.outcome is Outcome.INTERRUPTED and "arm" not in fleet.calls

    def lose(_station: Station, fleet: SettlingFleet, report: TickReport) -> None:
        if report.frame.index == 10:
            fleet.lose_link("cf2")

    station, fleet, _ = fly(frames=None, during=lose)
    assert station.result.outcome is Outcome.ABORTED
    assert station.result.reason == "link lost before take-off: cf2"
    assert "arm" not in fleet.calls


def test_the_real_time_factor_counts_the_flight_not_the_wait_on_the_ground():
    speed, start_at_s = 1.2, 6.0  # (on the ground the lab runs at about 2x real time)
    mission = load_mission(MISSIONS / "hover.yaml").mission
    backend = SimBackend(mission, seed=3, speed=speed)
    station = Station(mission, backend.fleet, backend.mocap, wait_for_start=True)
    flying_since: list[float] = []  # wall time of the first tick off the ground's wait

    def operate(report: TickReport) -> None:
        if report.state == State.WAITING.value:
            if report.frame.time_s >= start_at_s:
                station.request_start()
        elif not flying_since:
            flying_since.append(time.perf_counter())
        if report.step == 1:  # take-off done: land
            station.request_stop("seen enough")

    station.tick_subscribers.append(operate)
    started = time.perf_counter()
    try:
        result = asyncio.run(station.run())
    finally:
        backend.close()
    ended = time.perf_counter()
    assert result.outcome is Outcome.INTERRUPTED
    metrics = result.metrics
    # The factor is the flight's simulated time over the flight's own wall time (whatever the
    # machine's load made of the pace), not over the whole run with its wait for Start.
    flight_wall_s, whole_wall_s = ended - flying_since[0], ended - started
    assert whole_wall_s > flight_wall_s + 4.0  # waited at least 6 s of lab time at 1.2x
    assert metrics.real_time_factor == pytest.approx(metrics.duration_s / flight_wall_s, rel=0.1)
    assert metrics.real_time_factor > 1.5 * metrics.duration_s / whole_wall_s
