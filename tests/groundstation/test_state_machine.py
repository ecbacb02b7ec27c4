"""The step runners' own decisions, fed mocap poses directly (no lab)."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import pytest

from groundstation.estimation import Estimator
from groundstation.mission import load_mission
from groundstation.mission.plan import box_geometry, build_plan, vehicle_profiles
from groundstation.reports import State
from groundstation.state_machine import (
    LANDED_DRIFT_M,
    LANDED_HOLD_S,
    LANDED_TIMEOUT_S,
    Flight,
    LandRunner,
    make_runner,
)
from groundstation.types import VEHICLES, Pose, vector

MISSION = Path(__file__).parents[2] / "missions" / "hover.yaml"
FRAME_S = 1.0 / 120.0

Point = tuple[float, float, float]
Positions = Callable[[float], tuple[Point, Point]]
"""Each quad's position (m) at a time since the landing began (s)."""


def fly_landing(positions: Positions, until_s: float = 10.0) -> tuple[LandRunner, float]:
    """Run the hover mission's land step on poses at the given positions, frame by frame,
    until it finishes. Returns the runner and the time it finished (s since it began)."""
    mission = load_mission(MISSION).mission
    step = next(step for step in build_plan(mission) if step.action == "land")
    profiles = vehicle_profiles(mission)
    masses = (profiles[0].mass_kg, profiles[1].mass_kg)
    runner = make_runner(step, Flight(mission, box_geometry(mission), masses))
    assert isinstance(runner, LandRunner)
    estimator = Estimator(dict(zip(VEHICLES, masses, strict=True)), 0.0)
    level = vector((0.0, 0.0, 0.0, 1.0), 4)

    def see(now_s: float) -> None:
        poses = {
            name: Pose(vector(point), level)
            for name, point in zip(VEHICLES, positions(now_s), strict=True)
        }
        estimator.update(now_s, poses, {name: math.nan for name in VEHICLES})

    see(0.0)
    command = runner.begin(0.0, estimator)
    assert command.high_level is not None and command.high_level.kind == "land"
    frame = 0
    while not runner.finished:
        frame += 1
        now = frame * FRAME_S
        assert now < until_s, "the landing never finished"
        see(now)
        runner.tick(now, estimator)
    return runner, now


FLOOR_M = 0.02


def height(t: float, duration_s: float) -> float:
    """From 0.6 m down to the floor at a constant speed in ``duration_s``, then standing."""
    return FLOOR_M + (0.6 - FLOOR_M) * max(0.0, 1.0 - t / duration_s)


def descent(duration_s: float) -> Positions:
    """Both quads straight down (:func:`height`)."""

    def positions(t: float) -> tuple[Point, Point]:
        z = height(t, duration_s)
        return (-0.3, 0.0, z), (0.3, 0.0, z)

    return positions


def test_a_landing_is_done_once_both_quads_have_stood_still_for_the_hold() -> None:
    # Down 1 s before the landing's 3 s: done as its duration ends, not a second later.
    runner, done_s = fly_landing(descent(2.0))
    assert runner.success and runner.reason == "landed"
    assert runner.state is State.DONE
    assert done_s == pytest.approx(3.0, abs=1.5 * FRAME_S)


def test_a_landing_waits_for_quads_still_coming_down() -> None:
    # Down only at 3.4 s: the hold runs from when both are down and still. The last 1 cm of
    # the descent (at 0.17 m/s) may count as standing.
    runner, done_s = fly_landing(descent(3.4))
    assert runner.success and runner.reason == "landed"
    speed = (0.6 - FLOOR_M) / 3.4
    assert 3.4 - LANDED_DRIFT_M / speed + LANDED_HOLD_S <= done_s <= 3.4 + LANDED_HOLD_S


def test_one_quad_still_in_the_air_fails_the_landing_at_the_timeout() -> None:
    def stuck(t: float) -> tuple[Point, Point]:
        return (-0.3, 0.0, height(t, 2.0)), (0.3, 0.0, 0.3)

    runner, done_s = fly_landing(stuck)
    assert not runner.success
    assert runner.reason == "still in the air at 0.02, 0.30 m"
    assert done_s == pytest.approx(3.0 + LANDED_TIMEOUT_S, abs=1.5 * FRAME_S)


def test_a_quad_down_but_never_still_lands_at_the_timeout_and_says_so() -> None:
    def sliding(t: float) -> tuple[Point, Point]:  # cf2 dragged along the floor at 10 cm/s
        z = height(t, 2.0)
        return (-0.3, 0.0, z), (0.3 + 0.1 * max(0.0, t - 2.0), 0.0, z)

    runner, done_s = fly_landing(sliding)
    assert runner.success and runner.reason == "landed, still moving"
    assert done_s == pytest.approx(3.0 + LANDED_TIMEOUT_S, abs=1.5 * FRAME_S)
