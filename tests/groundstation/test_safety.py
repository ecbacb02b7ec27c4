"""Safety layer: clamped setpoints always fly inside the limits; the supervisor's verdicts."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from groundstation.mission import load_mission
from groundstation.safety import (
    SafetyAction,
    SafetyLimits,
    SafetyMonitor,
    SafetyVerdict,
    clamp_setpoints,
    hold_setpoints,
)
from groundstation.types import LinkState, Setpoint, vector

MISSIONS = Path(__file__).resolve().parents[2] / "missions"

LIMITS = SafetyLimits(
    min_altitude_m=0.15,
    fence_min_m=(-2.0, -2.0, 0.0),
    fence_max_m=(2.0, 2.0, 2.0),
    cable_length_m=1.0,
    max_span_ratio=0.95,
    mocap_timeout_s=0.1,
    land_after_s=0.5,
)
CONNECTED = {"cf1": LinkState.CONNECTED, "cf2": LinkState.CONNECTED}
SPAN_TOLERANCE_M = 1e-9


Vec = tuple[float, float, float]


def setpoint(position: Vec, velocity: Vec = (0.0, 0.0, 0.0), acceleration: Vec = (0, 0, 0)):
    """A setpoint with a fixed, nonzero yaw and yaw rate (so dropping them would show)."""
    return Setpoint(
        position=vector(position),
        velocity=vector(velocity),
        acceleration=vector(acceleration),
        yaw_rad=0.3,
        yaw_rate_rad_s=0.1,
    )


def fields(limits: SafetyLimits) -> dict[str, object]:
    """The limits' constructor arguments."""
    return {name: getattr(limits, name) for name in SafetyLimits.__dataclass_fields__}


def same(a: Setpoint, b: Setpoint) -> bool:
    """Equal vectors, yaw and yaw rate."""
    return (
        np.array_equal(a.position, b.position)
        and np.array_equal(a.velocity, b.velocity)
        and np.array_equal(a.acceleration, b.acceleration)
        and a.yaw_rad == b.yaw_rad
        and a.yaw_rate_rad_s == b.yaw_rate_rad_s
    )


# --------------------------------------------------------------------------------------------
# limits


def test_limits_from_mission() -> None:
    mission = load_mission(MISSIONS / "hover.yaml").mission
    limits = SafetyLimits.from_mission(mission)
    assert limits.min_altitude_m == 0.15
    assert limits.fence_min_m == (-2.0, -2.0, 0.0)
    assert limits.fence_max_m == (2.0, 2.0, 2.0)
    assert limits.cable_length_m == 1.0
    assert limits.max_span_ratio == mission.safety.max_span_ratio
    assert limits.mocap_timeout_s == mission.safety.mocap_timeout_s
    assert limits.land_after_s == mission.safety.land_after_s
    assert limits.lower_m == (-2.0, -2.0, 0.15)
    assert limits.max_span_m == pytest.approx(0.95)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"min_altitude_m": 2.0}, "min below max"),
        ({"fence_min_m": (3.0, -2.0, 0.0)}, "min below max"),
        ({"cable_length_m": 0.0}, "cable length"),
        ({"max_span_ratio": 1.0}, "span ratio"),
        ({"mocap_timeout_s": 0.6}, "timeouts"),
        ({"mocap_timeout_s": 0.0}, "timeouts"),
    ],
)
def test_limits_reject_impossible_values(change: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        SafetyLimits(**(fields(LIMITS) | change))


# --------------------------------------------------------------------------------------------
# clamping: properties

coordinate = st.floats(-20.0, 20.0, allow_nan=False)
motion = st.floats(-5.0, 5.0, allow_nan=False)
triples = st.tuples(coordinate, coordinate, coordinate)
motions = st.tuples(motion, motion, motion)
setpoints = st.builds(setpoint, triples, motions, motions)


@st.composite
def limits_strategy(draw: st.DrawFn) -> SafetyLimits:
    """Random fences (some lower than the minimum altitude), cables and span ratios."""
    lower = [draw(st.floats(-5.0, 1.0)) for _ in range(3)]
    min_altitude = draw(st.floats(0.0, 2.0))
    floor = (lower[0], lower[1], max(lower[2], min_altitude))
    upper = [lo + draw(st.floats(0.3, 6.0)) for lo in floor]
    return SafetyLimits(
        min_altitude_m=min_altitude,
        fence_min_m=(lower[0], lower[1], lower[2]),
        fence_max_m=(upper[0], upper[1], upper[2]),
        cable_length_m=draw(st.floats(0.2, 3.0)),
        max_span_ratio=draw(st.floats(0.05, 0.99)),
        mocap_timeout_s=0.1,
        land_after_s=0.5,
    )


def assert_safe(safe: dict[str, Setpoint], limits: SafetyLimits) -> None:
    """Inside the fence, at or above min altitude, no motion out past a bound, span in limit."""
    for sp in safe.values():
        for axis, (lo, hi) in enumerate(zip(limits.lower_m, limits.fence_max_m, strict=True)):
            p, v, a = sp.position[axis], sp.velocity[axis], sp.acceleration[axis]
            assert lo <= p <= hi
            if p == lo:
                assert v >= 0.0
                assert a >= 0.0
            if p == hi:
                assert v <= 0.0
                assert a <= 0.0
        assert sp.position[2] >= limits.min_altitude_m
    if "cf1" in safe and "cf2" in safe:
        span = math.dist(safe["cf1"].position, safe["cf2"].position)
        assert span <= limits.max_span_m + SPAN_TOLERANCE_M


@given(setpoints, setpoints)
def test_any_pair_is_made_safe(cf1: Setpoint, cf2: Setpoint) -> None:
    safe, _ = clamp_setpoints({"cf1": cf1, "cf2": cf2}, LIMITS)
    assert set(safe) == {"cf1", "cf2"}
    assert_safe(safe, LIMITS)


@given(limits_strategy(), setpoints, setpoints)
def test_any_pair_is_made_safe_under_any_limits(
    limits: SafetyLimits, cf1: Setpoint, cf2: Setpoint
) -> None:
    safe, _ = clamp_setpoints({"cf1": cf1, "cf2": cf2}, limits)
    assert_safe(safe, limits)


@given(setpoints, setpoints)
def test_reasons_exactly_when_something_changed(cf1: Setpoint, cf2: Setpoint) -> None:
    given_setpoints = {"cf1": cf1, "cf2": cf2}
    safe, reasons = clamp_setpoints(given_setpoints, LIMITS)
    unchanged = all(same(safe[name], given_setpoints[name]) for name in given_setpoints)
    assert unchanged == (reasons == ())
    for name in given_setpoints:
        if same(safe[name], given_setpoints[name]):
            assert safe[name] is given_setpoints[name]
        assert safe[name].yaw_rad == given_setpoints[name].yaw_rad
        assert safe[name].yaw_rate_rad_s == given_setpoints[name].yaw_rate_rad_s


@given(setpoints, setpoints)
def test_clamping_twice_changes_nothing(cf1: Setpoint, cf2: Setpoint) -> None:
    once, _ = clamp_setpoints({"cf1": cf1, "cf2": cf2}, LIMITS)
    twice, reasons = clamp_setpoints(once, LIMITS)
    assert reasons == ()
    assert twice["cf1"] is once["cf1"]
    assert twice["cf2"] is once["cf2"]


inside = st.tuples(st.floats(-1.9, 1.9), st.floats(-1.9, 1.9), st.floats(0.2, 1.9))
well_inside = st.tuples(st.floats(-1.6, 1.6), st.floats(-1.6, 1.6), st.floats(0.5, 1.6))
nearby = st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3))


@given(well_inside, nearby)
def test_setpoints_inside_the_limits_are_unchanged(start: Vec, offset: Vec) -> None:
    end = (start[0] + offset[0], start[1] + offset[1], start[2] + offset[2])
    given_setpoints = {
        "cf1": setpoint(start, (0.5, -0.5, -1.0), (1.0, 1.0, -2.0)),
        "cf2": setpoint(end, (-0.5, 0.5, 1.0), (-1.0, -1.0, 2.0)),
    }
    safe, reasons = clamp_setpoints(given_setpoints, LIMITS)
    assert reasons == ()
    assert safe == given_setpoints  # Setpoint compares by identity: the very same objects
    assert safe is not given_setpoints


@given(inside, inside)
def test_span_clamp_keeps_the_midpoint_and_direction(first: Vec, second: Vec) -> None:
    p1, p2 = np.array(first), np.array(second)
    distance = float(np.linalg.norm(p2 - p1))
    safe, reasons = clamp_setpoints({"cf1": setpoint(first), "cf2": setpoint(second)}, LIMITS)
    q1, q2 = safe["cf1"].position, safe["cf2"].position
    if distance <= LIMITS.max_span_m + SPAN_TOLERANCE_M:
        assert reasons == ()
        return
    assert reasons == (f"span clamped to 0.95 m (was {distance:.2f} m)",)
    np.testing.assert_allclose((q1 + q2) / 2.0, (p1 + p2) / 2.0, atol=1e-12)
    assert math.dist(q1, q2) == pytest.approx(LIMITS.max_span_m, abs=1e-12)
    np.testing.assert_allclose((q2 - q1) / LIMITS.max_span_m, (p2 - p1) / distance, atol=1e-9)


# --------------------------------------------------------------------------------------------
# clamping: examples


def test_low_setpoint_is_raised_and_stops_descending() -> None:
    low = setpoint((0.0, 0.0, 0.05), velocity=(0.2, 0.0, -0.5), acceleration=(0.0, 0.0, -1.0))
    safe, reasons = clamp_setpoints({"cf1": low}, LIMITS)
    assert reasons == ("cf1 z raised to min altitude 0.15 m",)
    np.testing.assert_array_equal(safe["cf1"].position, [0.0, 0.0, 0.15])
    np.testing.assert_array_equal(safe["cf1"].velocity, [0.2, 0.0, 0.0])
    np.testing.assert_array_equal(safe["cf1"].acceleration, [0.0, 0.0, 0.0])
    assert not safe["cf1"].position.flags.writeable


def test_inward_motion_survives_a_clamp() -> None:
    outside = setpoint((2.5, -3.0, 2.2), velocity=(-0.1, 0.2, -0.3), acceleration=(-1, 1, -1))
    safe, reasons = clamp_setpoints({"cf2": outside}, LIMITS)
    assert reasons == (
        "cf2 x clamped to fence max 2.00 m",
        "cf2 y clamped to fence min -2.00 m",
        "cf2 z lowered to fence ceiling 2.00 m",
    )
    np.testing.assert_array_equal(safe["cf2"].position, [2.0, -2.0, 2.0])
    np.testing.assert_array_equal(safe["cf2"].velocity, [-0.1, 0.2, -0.3])
    np.testing.assert_array_equal(safe["cf2"].acceleration, [-1.0, 1.0, -1.0])


def test_outward_motion_on_a_bound_is_zeroed() -> None:
    on_floor = setpoint((0.0, 0.0, 0.15), velocity=(0.0, 0.0, -0.4))
    safe, reasons = clamp_setpoints({"cf1": on_floor}, LIMITS)
    assert reasons == ("cf1 z motion beyond min altitude 0.15 m zeroed",)
    np.testing.assert_array_equal(safe["cf1"].velocity, [0.0, 0.0, 0.0])


def test_fence_floor_above_min_altitude_is_named() -> None:
    limits = SafetyLimits(**{**fields(LIMITS), "fence_min_m": (-2.0, -2.0, 0.3)})
    safe, reasons = clamp_setpoints({"cf1": setpoint((0.0, 0.0, 0.2))}, limits)
    assert reasons == ("cf1 z raised to fence floor 0.30 m",)
    assert safe["cf1"].position[2] == 0.3


def test_span_clamp_scales_relative_motion_along_the_line() -> None:
    cf1 = setpoint((-0.6, 0.0, 1.0), velocity=(-0.2, 0.3, 0.0), acceleration=(-1.0, 0.0, 0.5))
    cf2 = setpoint((0.6, 0.0, 1.0), velocity=(0.4, 0.1, 0.0), acceleration=(1.0, 0.0, 0.5))
    safe, reasons = clamp_setpoints({"cf1": cf1, "cf2": cf2}, LIMITS)
    assert reasons == ("span clamped to 0.95 m (was 1.20 m)",)
    np.testing.assert_allclose(safe["cf1"].position, [-0.475, 0.0, 1.0])
    np.testing.assert_allclose(safe["cf2"].position, [0.475, 0.0, 1.0])
    shrink = 0.95 / 1.2
    # Along x the relative velocity 0.6 m/s shrinks to 0.6 · shrink; the mean 0.1 m/s stays.
    v1, v2 = safe["cf1"].velocity, safe["cf2"].velocity
    assert v2[0] - v1[0] == pytest.approx(0.6 * shrink)
    assert (v1[0] + v2[0]) / 2.0 == pytest.approx(0.1)
    np.testing.assert_allclose([v1[1], v2[1]], [0.3, 0.1])
    a1, a2 = safe["cf1"].acceleration, safe["cf2"].acceleration
    assert a2[0] - a1[0] == pytest.approx(2.0 * shrink)
    np.testing.assert_allclose([a1[2], a2[2]], [0.5, 0.5])


def test_span_is_measured_in_three_dimensions() -> None:
    cf1 = setpoint((0.0, 0.0, 0.5))
    cf2 = setpoint((0.0, 0.0, 1.5))  # straight above: 1 m apart, taut cable
    safe, reasons = clamp_setpoints({"cf1": cf1, "cf2": cf2}, LIMITS)
    assert reasons == ("span clamped to 0.95 m (was 1.00 m)",)
    np.testing.assert_allclose(safe["cf1"].position, [0.0, 0.0, 0.525])
    np.testing.assert_allclose(safe["cf2"].position, [0.0, 0.0, 1.475])


def test_span_clamp_leaves_no_motion_out_through_a_bound() -> None:
    # cf1 sits on the min altitude, cf2 one ulp above it: pulling them together leaves cf1 on
    # the bound, and slowing cf2's approach hands cf1 a (tiny) downward velocity.
    cf1 = setpoint((-0.6, 0.0, 0.15))
    cf2 = setpoint((0.6, 0.0, math.nextafter(0.15, 1.0)), velocity=(-1.0, 0.0, 0.0))
    safe, reasons = clamp_setpoints({"cf1": cf1, "cf2": cf2}, LIMITS)
    assert reasons == (
        "span clamped to 0.95 m (was 1.20 m)",
        "cf1 z motion beyond min altitude 0.15 m zeroed",
    )
    assert safe["cf1"].position[2] == 0.15
    assert safe["cf1"].velocity[2] == 0.0
    assert_safe(safe, LIMITS)


def test_non_finite_setpoint_is_refused() -> None:
    with pytest.raises(ValueError, match="cf2 setpoint is not finite"):
        clamp_setpoints({"cf2": setpoint((0.0, math.nan, 1.0))}, LIMITS)


def test_hold_setpoints_keep_position_and_yaw_without_motion() -> None:
    last = {"cf1": setpoint((0.1, 0.2, 0.3), (1, 2, 3), (4, 5, 6)), "cf2": setpoint((1, 1, 1))}
    held = hold_setpoints(last)
    assert set(held) == {"cf1", "cf2"}
    for name, sp in held.items():
        np.testing.assert_array_equal(sp.position, last[name].position)
        assert sp.yaw_rad == last[name].yaw_rad
        np.testing.assert_array_equal(sp.velocity, [0.0, 0.0, 0.0])
        np.testing.assert_array_equal(sp.acceleration, [0.0, 0.0, 0.0])
        assert sp.yaw_rate_rad_s == 0.0


def test_hold_setpoints_carry_only_the_cable_feedforward_given() -> None:
    last = {"cf1": setpoint((0.1, 0.2, 0.3), (1, 2, 3), (4, 5, 6)), "cf2": setpoint((1, 1, 1))}
    held = hold_setpoints(last, {"cf1": np.array([0.5, 0.0, 1.2])})
    np.testing.assert_array_equal(held["cf1"].acceleration, [0.5, 0.0, 1.2])  # not (4, 5, 6)
    np.testing.assert_array_equal(held["cf1"].velocity, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(held["cf2"].acceleration, [0.0, 0.0, 0.0])


# --------------------------------------------------------------------------------------------
# supervisor


def seen(at: float, **overrides: float | None) -> dict[str, float | None]:
    """Every body last seen at ``at``, except the overrides."""
    return {"cf1": at, "cf2": at, "box": at} | overrides


def test_fresh_inputs_are_ok() -> None:
    monitor = SafetyMonitor(LIMITS)
    assert monitor.update(0.0, seen(0.0), CONNECTED, False) == SafetyVerdict(SafetyAction.OK)
    verdict = monitor.update(1.0, seen(0.95), CONNECTED, False)
    assert verdict.action is SafetyAction.OK
    assert verdict.reason == ""


def test_stale_body_holds_then_recovers() -> None:
    monitor = SafetyMonitor(LIMITS)
    assert monitor.update(1.0, seen(1.0), CONNECTED, False).action is SafetyAction.OK
    assert monitor.update(1.05, seen(1.05, cf1=1.0), CONNECTED, False).action is SafetyAction.OK
    verdict = monitor.update(1.25, seen(1.25, cf1=1.0), CONNECTED, False)
    assert verdict == SafetyVerdict(
        SafetyAction.HOLD, "mocap lost cf1 for 0.25 s (> 0.10 s): holding position"
    )
    assert monitor.update(1.3, seen(1.3), CONNECTED, False).action is SafetyAction.OK


def test_long_lost_body_lands_and_latches() -> None:
    monitor = SafetyMonitor(LIMITS)
    monitor.update(0.0, seen(0.0), CONNECTED, False)
    assert monitor.update(0.4, seen(0.4, box=0.0), CONNECTED, False).action is SafetyAction.HOLD
    verdict = monitor.update(0.62, seen(0.62, box=0.0), CONNECTED, False)
    assert verdict == SafetyVerdict(
        SafetyAction.LAND, "mocap lost box for 0.62 s (> 0.50 s): landing"
    )
    assert monitor.update(0.7, seen(0.7), CONNECTED, False) == verdict
    assert monitor.update(5.0, seen(5.0), CONNECTED, False) == verdict


def test_landing_names_the_stalest_body() -> None:
    monitor = SafetyMonitor(LIMITS)
    verdict = monitor.update(1.0, seen(1.0, cf1=0.8, cf2=0.3), CONNECTED, False)
    assert verdict.action is SafetyAction.LAND
    assert verdict.reason == "mocap lost cf2 for 0.70 s (> 0.50 s): landing"


def test_lost_link_lands_naming_the_vehicle() -> None:
    monitor = SafetyMonitor(LIMITS)
    links = {"cf1": LinkState.CONNECTED, "cf2": LinkState.LOST}
    verdict = monitor.update(0.0, seen(0.0), links, False)
    assert verdict == SafetyVerdict(SafetyAction.LAND, "link to cf2 lost: landing")
    assert monitor.update(0.1, seen(0.1), CONNECTED, False) == verdict


def test_closed_link_is_not_lost() -> None:
    monitor = SafetyMonitor(LIMITS)
    links = {"cf1": LinkState.CLOSED, "cf2": LinkState.CONNECTED}
    assert monitor.update(0.0, seen(0.0), links, False).action is SafetyAction.OK


def test_never_seen_body_lands_after_land_after_from_first_update() -> None:
    monitor = SafetyMonitor(LIMITS)
    never = seen(100.0, box=None)
    assert monitor.update(100.0, never, CONNECTED, False).action is SafetyAction.OK
    verdict = monitor.update(100.3, seen(100.3, box=None), CONNECTED, False)
    assert verdict.action is SafetyAction.HOLD
    assert "box" in verdict.reason
    verdict = monitor.update(100.5, seen(100.5, box=None), CONNECTED, False)
    assert verdict.action is SafetyAction.HOLD  # exactly land_after_s: not yet
    verdict = monitor.update(100.6, {"cf1": 100.6, "cf2": 100.6}, CONNECTED, False)
    assert verdict == SafetyVerdict(
        SafetyAction.LAND, "mocap has not seen box in 0.60 s (> 0.50 s): landing"
    )


def test_emergency_stop_latches_and_overrides_landing() -> None:
    monitor = SafetyMonitor(LIMITS)
    assert monitor.update(0.0, seen(0.0), {"cf1": LinkState.LOST}, False).action is (
        SafetyAction.LAND
    )
    stop = SafetyVerdict(SafetyAction.EMERGENCY_STOP, "emergency stop requested")
    assert monitor.update(0.1, seen(0.1), CONNECTED, True) == stop
    assert monitor.update(0.2, seen(0.2), CONNECTED, False) == stop
    assert monitor.update(9.0, seen(9.0), CONNECTED, False) == stop


def test_emergency_stop_from_ok() -> None:
    monitor = SafetyMonitor(LIMITS)
    assert monitor.update(0.0, seen(0.0), CONNECTED, True).action is SafetyAction.EMERGENCY_STOP
    assert monitor.update(0.1, seen(0.1), CONNECTED, False).action is (SafetyAction.EMERGENCY_STOP)


def test_required_override_ignores_the_box() -> None:
    monitor = SafetyMonitor(LIMITS)
    stale_box = seen(2.0, box=0.0)
    verdict = monitor.update(2.0, stale_box, CONNECTED, False, required=("cf1", "cf2"))
    assert verdict.action is SafetyAction.OK
    verdict = monitor.update(
        2.01, seen(2.01, box=0.0, cf1=1.9), CONNECTED, False, required=("cf1", "cf2")
    )
    assert verdict.action is SafetyAction.HOLD
    assert "cf1" in verdict.reason
    # Without the override the constructor's bodies count again: the box has been gone 2 s.
    assert monitor.update(2.02, stale_box, CONNECTED, False).action is SafetyAction.LAND


def test_bodies_chosen_at_construction() -> None:
    monitor = SafetyMonitor(LIMITS, bodies=("cf1", "cf2"))
    verdict = monitor.update(3.0, {"cf1": 3.0, "cf2": 3.0}, CONNECTED, False)
    assert verdict.action is SafetyAction.OK
    verdict = monitor.update(3.15, {"cf1": 3.15, "cf2": 3.15}, CONNECTED, False, required=("box",))
    assert verdict == SafetyVerdict(
        SafetyAction.HOLD, "mocap has not seen box in 0.15 s (> 0.10 s): holding position"
    )


def test_a_vehicle_fault_lands_and_latches() -> None:
    monitor = SafetyMonitor(LIMITS)
    seen = {name: 0.0 for name in ("cf1", "cf2", "box")}
    links = {"cf1": LinkState.CONNECTED, "cf2": LinkState.CONNECTED}
    assert monitor.update(0.0, seen, links, False).action is SafetyAction.OK
    verdict = monitor.update(0.01, seen, links, False, faults={"cf2": "disarmed in the air"})
    assert verdict.action is SafetyAction.LAND
    assert verdict.reason == "cf2: disarmed in the air: landing"
    assert monitor.update(0.02, seen, links, False).action is SafetyAction.LAND  # latched
