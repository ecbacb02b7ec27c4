"""Tests for the reference trajectories in groundstation.trajectories."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from groundstation.trajectories import (
    AngleSample,
    Arc,
    Hold,
    Line,
    TimeScaled,
    Timing,
    TipProfile,
    Trajectory,
    TrajectorySample,
    Waypoints,
    time_scaling,
)

STEP_S = 1e-6
"""Finite-difference step (s)."""

_examples = settings(max_examples=40, deadline=None)
"""Keeps the property tests quick (and free of timing flakes on a loaded machine)."""


def _floats(low: float, high: float) -> st.SearchStrategy[float]:
    return st.floats(low, high, allow_nan=False, allow_infinity=False)


_coordinates = _floats(-5.0, 5.0)
_points = st.tuples(_coordinates, _coordinates, _coordinates)
_durations = _floats(0.5, 10.0)
_angles = _floats(-math.pi, math.pi)
_timings: st.SearchStrategy[Timing] = st.sampled_from(["linear", "min_jerk"])
_optional_yaws = st.none() | _angles
_sweeps = _floats(-4.0 * math.pi, -0.1) | _floats(0.1, 4.0 * math.pi)

_holds = st.builds(Hold, _points, _angles, _durations)
_lines = st.builds(Line, _points, _points, _durations, _timings, _optional_yaws)
_arcs = st.builds(
    Arc, _points, _floats(0.1, 3.0), _angles, _sweeps, _durations, _timings, _optional_yaws
)


@st.composite
def _waypoint_paths(draw: st.DrawFn, with_yaws: bool | None = None) -> Waypoints:
    count = draw(st.integers(2, 6))
    points = draw(st.lists(_points, min_size=count, max_size=count))
    gaps = draw(st.lists(_floats(0.5, 3.0), min_size=count - 1, max_size=count - 1))
    if with_yaws is None:
        with_yaws = draw(st.booleans())
    yaws = draw(st.lists(_angles, min_size=count, max_size=count)) if with_yaws else None
    return Waypoints(points, np.concatenate([[0.0], np.cumsum(gaps)]), yaws)


_base_trajectories = st.one_of(_holds, _lines, _arcs, _waypoint_paths())
_trajectories = _base_trajectories | st.builds(TimeScaled, _base_trajectories, _floats(0.25, 4.0))


def _central_difference(f: Callable[[float], float | np.ndarray], t_s: float) -> np.ndarray:
    return (np.asarray(f(t_s + STEP_S)) - np.asarray(f(t_s - STEP_S))) / (2.0 * STEP_S)


def _assert_derivative(analytic: float | np.ndarray, numeric: np.ndarray) -> None:
    scale = 1.0 + float(np.max(np.abs(analytic)))
    np.testing.assert_allclose(analytic, numeric, rtol=0.0, atol=1e-5 * scale)


def _assert_at_rest(sample: TrajectorySample, pose: TrajectorySample) -> None:
    np.testing.assert_allclose(sample.position, pose.position, rtol=0.0, atol=1e-9)
    assert sample.yaw_rad == pytest.approx(pose.yaw_rad, abs=1e-9)
    assert not np.any(sample.velocity)
    assert not np.any(sample.acceleration)
    assert sample.yaw_rate_rad_s == 0.0
    assert sample.yaw_acceleration_rad_s2 == 0.0


# --- timing law -----------------------------------------------------------------------------


@pytest.mark.parametrize("timing", ["linear", "min_jerk"])
def test_time_scaling_runs_from_zero_to_one(timing: Timing) -> None:
    assert time_scaling(0.0, timing)[0] == 0.0
    assert time_scaling(1.0, timing)[0] == 1.0


@_examples
@given(timing=_timings, tau=_floats(0.001, 0.999))
def test_time_scaling_derivatives_match_finite_differences(timing: Timing, tau: float) -> None:
    step = 1e-6
    s, ds, d2s = time_scaling(tau, timing)
    below, above = time_scaling(tau - step, timing), time_scaling(tau + step, timing)
    assert ds == pytest.approx((above[0] - below[0]) / (2 * step), abs=1e-6)
    assert d2s == pytest.approx((above[1] - below[1]) / (2 * step), abs=1e-6)
    assert 0.0 < s < 1.0
    assert ds > 0.0


@_examples
@given(tau=_floats(0.0, 1.0))
def test_min_jerk_is_symmetric(tau: float) -> None:
    s, ds, d2s = time_scaling(tau, "min_jerk")
    mirrored = time_scaling(1.0 - tau, "min_jerk")
    assert s + mirrored[0] == pytest.approx(1.0, abs=1e-12)
    assert ds == pytest.approx(mirrored[1], abs=1e-12)
    assert d2s == pytest.approx(-mirrored[2], abs=1e-12)


def test_min_jerk_never_passes_its_end() -> None:
    """Just short of τ = 1 the polynomial rounds past 1 (at 25 of 200 001 points between 0.99
    and 1); a roll's tip sampled there ended beyond π/2 and the mission check raised."""
    taus = np.linspace(0.99, 1.0, 200_001)
    assert max(time_scaling(float(tau), "min_jerk")[0] for tau in taus) == 1.0
    profile = TipProfile(math.pi / 2, 0.5000000000000001)
    assert profile.sample(0.5).angle_rad <= math.pi / 2  # τ = 1 − 2e-16


@pytest.mark.parametrize("tau", [0.0, 1.0])
def test_min_jerk_rests_at_both_ends(tau: float) -> None:
    assert time_scaling(tau, "min_jerk")[1:] == (0.0, 0.0)


# --- properties shared by every trajectory --------------------------------------------------


@_examples
@given(trajectory=_trajectories, fraction=_floats(0.01, 0.99))
def test_derivatives_match_finite_differences(trajectory: Trajectory, fraction: float) -> None:
    t_s = fraction * trajectory.duration_s
    here = trajectory.sample(t_s)
    _assert_derivative(
        here.velocity, _central_difference(lambda t: trajectory.sample(t).position, t_s)
    )
    _assert_derivative(
        here.acceleration, _central_difference(lambda t: trajectory.sample(t).velocity, t_s)
    )
    _assert_derivative(
        here.yaw_rate_rad_s, _central_difference(lambda t: trajectory.sample(t).yaw_rad, t_s)
    )
    _assert_derivative(
        here.yaw_acceleration_rad_s2,
        _central_difference(lambda t: trajectory.sample(t).yaw_rate_rad_s, t_s),
    )


@_examples
@given(trajectory=_trajectories, extra_s=_floats(1e-6, 100.0))
def test_rests_at_the_ends_outside_the_duration(trajectory: Trajectory, extra_s: float) -> None:
    _assert_at_rest(trajectory.sample(-extra_s), trajectory.sample(0.0))
    _assert_at_rest(
        trajectory.sample(trajectory.duration_s + extra_s), trajectory.sample(trajectory.duration_s)
    )


@_examples
@given(trajectory=_trajectories)
def test_samples_are_read_only(trajectory: Trajectory) -> None:
    sample = trajectory.sample(0.5 * trajectory.duration_s)
    with pytest.raises(ValueError, match="read-only"):
        sample.position[0] = 1.0


# --- Hold and Line --------------------------------------------------------------------------


@_examples
@given(hold=_holds, t_s=_floats(-1.0, 20.0))
def test_hold_stays_put(hold: Hold, t_s: float) -> None:
    _assert_at_rest(
        hold.sample(t_s),
        TrajectorySample(hold.position, np.zeros(3), np.zeros(3), hold.yaw_rad, 0.0, 0.0),
    )


@_examples
@given(line=_lines)
def test_line_reaches_its_endpoints_exactly(line: Line) -> None:
    assert np.array_equal(line.sample(0.0).position, line.start)
    assert np.array_equal(line.sample(line.duration_s).position, line.end)


@_examples
@given(line=st.builds(Line, _points, _points, _durations, st.just("min_jerk")))
def test_min_jerk_line_starts_and_ends_at_rest(line: Line) -> None:
    for t_s in (0.0, line.duration_s):
        sample = line.sample(t_s)
        assert not np.any(sample.velocity)
        assert not np.any(sample.acceleration)


@_examples
@given(line=_lines, fraction=_floats(0.0, 1.0))
def test_line_stays_on_its_segment_with_constant_yaw(line: Line, fraction: float) -> None:
    sample = line.sample(fraction * line.duration_s)
    offset, chord = sample.position - line.start, line.end - line.start
    np.testing.assert_allclose(np.cross(offset, chord), 0.0, atol=1e-9)
    if line.yaw_rad is not None:
        expected_yaw = line.yaw_rad
    elif math.hypot(chord[0], chord[1]) > 1e-9:
        expected_yaw = math.atan2(chord[1], chord[0])
    else:
        expected_yaw = 0.0
    assert sample.yaw_rad == pytest.approx(expected_yaw, abs=1e-12)


def test_vertical_line_faces_world_x() -> None:
    assert Line((1.0, 2.0, 0.0), (1.0, 2.0, 1.5), 2.0).sample(1.0).yaw_rad == 0.0


# --- Arc ------------------------------------------------------------------------------------


@_examples
@given(t_s=_floats(0.0, math.pi), z_m=_floats(-2.0, 2.0))
def test_arc_matches_the_papers_semicircle(t_s: float, z_m: float) -> None:
    # x = sin t, y = cos t for t in [0, π], with the box yawed along the path at -t.
    arc = Arc((0.0, 0.0, z_m), 1.0, math.pi / 2, -math.pi, math.pi, timing="linear")
    sample = arc.sample(t_s)
    sin_t, cos_t = math.sin(t_s), math.cos(t_s)
    np.testing.assert_allclose(sample.position, [sin_t, cos_t, z_m], rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(sample.velocity, [cos_t, -sin_t, 0.0], rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(sample.acceleration, [-sin_t, -cos_t, 0.0], rtol=0.0, atol=1e-12)
    assert sample.yaw_rad == pytest.approx(-t_s, abs=1e-12)
    assert sample.yaw_rate_rad_s == pytest.approx(-1.0, abs=1e-12)
    assert sample.yaw_acceleration_rad_s2 == pytest.approx(0.0, abs=1e-12)


@_examples
@given(arc=_arcs, fraction=_floats(0.0, 1.0))
def test_arc_stays_on_its_horizontal_circle(arc: Arc, fraction: float) -> None:
    offset = arc.sample(fraction * arc.duration_s).position - arc.center
    assert offset[2] == pytest.approx(0.0, abs=1e-12)
    assert math.hypot(offset[0], offset[1]) == pytest.approx(arc.radius_m, rel=1e-12)


@_examples
@given(arc=_arcs)
def test_arc_runs_between_its_start_and_end_angles(arc: Arc) -> None:
    for t_s, angle in (
        (0.0, arc.start_angle_rad),
        (arc.duration_s, arc.start_angle_rad + arc.sweep_rad),
    ):
        expected = arc.center + arc.radius_m * np.array([math.cos(angle), math.sin(angle), 0.0])
        np.testing.assert_allclose(arc.sample(t_s).position, expected, rtol=0.0, atol=1e-12)


@_examples
@given(arc=_arcs, fraction=_floats(0.01, 0.99))
def test_arc_yaw_faces_the_direction_of_motion(arc: Arc, fraction: float) -> None:
    sample = arc.sample(fraction * arc.duration_s)
    if arc.yaw_rad is not None:
        assert sample.yaw_rad == arc.yaw_rad
        return
    facing = np.array([math.cos(sample.yaw_rad), math.sin(sample.yaw_rad), 0.0])
    speed = float(np.linalg.norm(sample.velocity))
    assert speed > 0.0
    assert float(facing @ sample.velocity) == pytest.approx(speed, rel=1e-9)


# --- Waypoints ------------------------------------------------------------------------------


@_examples
@given(path=_waypoint_paths())
def test_waypoints_pass_through_every_waypoint_and_rest_at_both_ends(path: Waypoints) -> None:
    for point, t_s in zip(path.points, path.times_s, strict=True):
        np.testing.assert_allclose(path.sample(t_s).position, point, rtol=0.0, atol=1e-9)
    for t_s in (0.0, path.duration_s):
        sample = path.sample(t_s)
        np.testing.assert_allclose(sample.velocity, 0.0, atol=1e-12)
        assert sample.yaw_rate_rad_s == pytest.approx(0.0, abs=1e-12)
    assert path.duration_s == path.times_s[-1]


@_examples
@given(path=_waypoint_paths(with_yaws=True))
def test_waypoints_follow_the_given_yaws(path: Waypoints) -> None:
    assert path.yaw_rad is not None
    for yaw, t_s in zip(path.yaw_rad, path.times_s, strict=True):
        assert path.sample(t_s).yaw_rad == pytest.approx(yaw, abs=1e-9)


def test_waypoints_default_yaw_is_the_unwrapped_chord_heading() -> None:
    # Two counter-clockwise laps of a diamond: the chord from polar angle a to a + π/2 heads
    # along a + 3π/4, so the heading keeps growing by π/2 instead of wrapping around.
    angles = 0.5 * math.pi * np.arange(9)
    points = np.column_stack([np.cos(angles), np.sin(angles), np.ones(9)])
    path = Waypoints(points, np.arange(9.0))
    headings = 0.75 * math.pi + 0.5 * math.pi * np.minimum(np.arange(9), 7)
    yaws = [path.sample(t_s).yaw_rad for t_s in path.times_s]
    np.testing.assert_allclose(yaws, headings, rtol=0.0, atol=1e-9)


# --- TimeScaled -----------------------------------------------------------------------------


@_examples
@given(inner=_base_trajectories, rate=_floats(0.25, 4.0), fraction=_floats(0.0, 0.99))
def test_time_scaled_replays_faster_with_scaled_derivatives(
    inner: Trajectory, rate: float, fraction: float
) -> None:
    scaled = TimeScaled(inner, rate)
    assert scaled.duration_s == pytest.approx(inner.duration_s / rate, rel=1e-15)
    inner_t_s = fraction * inner.duration_s
    fast, slow = scaled.sample(inner_t_s / rate), inner.sample(inner_t_s)
    # The replay time only matches inner_t_s to rounding, so compare to first order.
    tol = 1e-9 * (1.0 + float(np.max(np.abs(slow.acceleration))) * rate**2)
    np.testing.assert_allclose(fast.position, slow.position, rtol=0.0, atol=tol)
    np.testing.assert_allclose(fast.velocity, rate * slow.velocity, rtol=1e-9, atol=tol)
    np.testing.assert_allclose(fast.acceleration, rate**2 * slow.acceleration, rtol=1e-6, atol=tol)
    assert fast.yaw_rad == pytest.approx(slow.yaw_rad, abs=tol)
    assert fast.yaw_rate_rad_s == pytest.approx(rate * slow.yaw_rate_rad_s, rel=1e-9, abs=tol)


# --- TipProfile -----------------------------------------------------------------------------


def test_tip_profile_rolls_the_box_to_a_quarter_turn() -> None:
    profile = TipProfile(math.pi / 2, 2.0)
    assert profile.sample(0.0) == AngleSample(0.0, 0.0, 0.0)
    assert profile.sample(2.0) == AngleSample(math.pi / 2, 0.0, 0.0)
    assert profile.sample(1.0).angle_rad == pytest.approx(math.pi / 4, abs=1e-15)
    assert profile.sample(5.0) == AngleSample(math.pi / 2, 0.0, 0.0)
    assert profile.sample(-1.0) == AngleSample(0.0, 0.0, 0.0)


@_examples
@given(
    final=_floats(-math.pi, math.pi),
    initial=_floats(-math.pi, math.pi),
    duration_s=_durations,
    fraction=_floats(0.01, 0.99),
)
def test_tip_profile_derivatives_match_finite_differences(
    final: float, initial: float, duration_s: float, fraction: float
) -> None:
    profile = TipProfile(final, duration_s, initial)
    t_s = fraction * duration_s
    here = profile.sample(t_s)
    _assert_derivative(
        here.rate_rad_s, _central_difference(lambda t: profile.sample(t).angle_rad, t_s)
    )
    _assert_derivative(
        here.acceleration_rad_s2, _central_difference(lambda t: profile.sample(t).rate_rad_s, t_s)
    )
    low, high = sorted((initial, final))
    assert low - 1e-12 <= here.angle_rad <= high + 1e-12


# --- validation -----------------------------------------------------------------------------


_ORIGIN = (0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: Hold(_ORIGIN, 0.0, 0.0), "duration_s"),
        (lambda: Hold(_ORIGIN, math.nan, 1.0), "yaw_rad"),
        (lambda: Hold((0.0, 0.0), 0.0, 1.0), "position"),
        (lambda: Line(_ORIGIN, (1.0, 0.0, math.inf), 1.0), "end"),
        (lambda: Line(_ORIGIN, (1.0, 0.0, 0.0), -1.0), "duration_s"),
        (lambda: Line(_ORIGIN, (1.0, 0.0, 0.0), 5e-324), "duration_s must be at least 1e-06 s"),
        (lambda: Arc(_ORIGIN, 1.0, 0.0, 1.0, 5e-324), "duration_s must be at least"),
        (lambda: TipProfile(math.pi / 2, 5e-324), "duration_s must be at least"),
        (lambda: Waypoints([_ORIGIN, (1.0, 0.0, 0.0)], [0.0, 5e-324]), "by 1e-06 s or more"),
        (lambda: Line(_ORIGIN, (1.0, 0.0, 0.0), 1.0, timing="cubic"), "timing"),  # type: ignore[arg-type]
        (lambda: Line(_ORIGIN, (1.0, 0.0, 0.0), 1.0, yaw_rad=math.nan), "yaw_rad"),
        (lambda: Arc(_ORIGIN, 0.0, 0.0, 1.0, 1.0), "radius_m"),
        (lambda: Arc(_ORIGIN, 1.0, 0.0, 0.0, 1.0), "sweep_rad"),
        (lambda: Arc(_ORIGIN, 1.0, math.inf, 1.0, 1.0), "start_angle_rad"),
        (lambda: Arc(_ORIGIN, 1.0, 0.0, 1.0, math.nan), "duration_s"),
        (lambda: Waypoints([_ORIGIN], [0.0]), "at least 2"),
        (lambda: Waypoints([_ORIGIN, (1.0, 0.0, 0.0)], [0.0, 1.0, 2.0]), "times_s"),
        (lambda: Waypoints([_ORIGIN, (1.0, 0.0, 0.0)], [0.5, 1.0]), "start at 0"),
        (lambda: Waypoints([_ORIGIN, (1.0, 0.0, 0.0), _ORIGIN], [0.0, 1.0, 1.0]), "increasing"),
        (lambda: Waypoints([(0.0, 0.0), (1.0, 0.0)], [0.0, 1.0]), "points"),
        (lambda: Waypoints([_ORIGIN, (1.0, 0.0, 0.0)], [0.0, 1.0], [0.0]), "yaw_rad"),
        (lambda: TimeScaled(Hold(_ORIGIN, 0.0, 1.0), 0.0), "rate"),
        (lambda: TipProfile(math.pi / 2, 0.0), "duration_s"),
        (lambda: TipProfile(math.nan, 1.0), "final_angle_rad"),
        (lambda: time_scaling(1.5, "linear"), "tau"),
        (lambda: Line(_ORIGIN, (1.0, 0.0, 0.0), 1.0).sample(math.nan), "t_s"),
    ],
)
def test_invalid_inputs_raise_value_error(build: Callable[[], object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        build()


def test_constructors_copy_and_freeze_their_arrays() -> None:
    start = np.zeros(3)
    line = Line(start, (1.0, 0.0, 0.0), 1.0)
    start[0] = 5.0
    assert line.start[0] == 0.0
    with pytest.raises(ValueError, match="read-only"):
        line.start[0] = 1.0
