"""Free-catenary formation: geometry against the solver, derivatives against finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from groundstation.catenary import solve_catenary
from groundstation.formation import (
    FormationReference,
    clamp_span,
    formation_targets,
    sag_profile,
    span_for_sag,
)

LENGTH = 1.0
DENSITY = 0.01


def smooth_reference(t: float, seed: tuple[float, ...]) -> FormationReference:
    """A reference whose every coordinate is a sine of time, with exact derivatives."""
    w = seed
    c = np.array([0.3 * math.sin(w[0] * t), 0.2 * math.cos(w[1] * t), 0.5 + 0.1 * math.sin(t)])
    c_vel = np.array(
        [0.3 * w[0] * math.cos(w[0] * t), -0.2 * w[1] * math.sin(w[1] * t), 0.1 * math.cos(t)]
    )
    c_acc = np.array(
        [-0.3 * w[0] ** 2 * math.sin(w[0] * t), -0.2 * w[1] ** 2 * math.cos(w[1] * t),
         -0.1 * math.sin(t)]
    )  # fmt: skip
    return FormationReference(
        lowest_point=c,
        lowest_point_velocity=c_vel,
        lowest_point_acceleration=c_acc,
        yaw_rad=math.sin(w[2] * t),
        yaw_rate_rad_s=w[2] * math.cos(w[2] * t),
        yaw_acceleration_rad_s2=-(w[2] ** 2) * math.sin(w[2] * t),
        span_m=0.6 + 0.25 * math.sin(w[3] * t),
        span_rate_m_s=0.25 * w[3] * math.cos(w[3] * t),
        span_acceleration_m_s2=-0.25 * w[3] ** 2 * math.sin(w[3] * t),
    )


@pytest.mark.parametrize(
    ("span", "sag", "dsag"),
    [
        (0.30, 0.4525, -0.225),
        (0.50, 0.3982, -0.323),
        (0.70, 0.3197, -0.478),
        (0.90, 0.1907, -0.924),
    ],
)
def test_sag_profile_matches_reference_table(span: float, sag: float, dsag: float) -> None:
    profile = sag_profile(span, LENGTH)
    assert profile.sag_m == pytest.approx(sag, abs=1e-4)
    assert profile.dsag_dspan == pytest.approx(dsag, abs=1e-3)


@settings(max_examples=100, deadline=None)
@given(st.floats(0.05, 0.985), st.floats(0.3, 3.0))
def test_sag_profile_agrees_with_solver_and_finite_differences(ratio: float, length: float) -> None:
    span = ratio * length
    profile = sag_profile(span, length)
    solution = solve_catenary((0, 0, 1), (span, 0, 1), length)
    assert profile.sag_m == pytest.approx(solution.sag, rel=1e-9)
    assert profile.parameter_m == pytest.approx(solution.parameter, rel=1e-9)
    h = 1e-6 * length
    fd = (sag_profile(span + h, length).sag_m - sag_profile(span - h, length).sag_m) / (2 * h)
    fd2 = (sag_profile(span + h, length).dsag_dspan - sag_profile(span - h, length).dsag_dspan) / (
        2 * h
    )
    assert profile.dsag_dspan == pytest.approx(fd, rel=1e-6, abs=1e-9)
    assert profile.d2sag_dspan2 == pytest.approx(fd2, rel=1e-5, abs=1e-6)


@settings(max_examples=100, deadline=None)
@given(st.floats(0.005, 0.495))
def test_span_for_sag_inverts_sag_profile(sag: float) -> None:
    span = span_for_sag(sag, LENGTH)
    assert sag_profile(span, LENGTH).sag_m == pytest.approx(sag, rel=1e-10)


def test_inverse_helpers_reject_impossible_requests() -> None:
    with pytest.raises(ValueError, match="sag must be in"):
        span_for_sag(0.5, LENGTH)
    with pytest.raises(ValueError, match="span must be in"):
        sag_profile(1.0, LENGTH)
    assert clamp_span(0.99, LENGTH) == pytest.approx(0.95)
    assert clamp_span(0.7, LENGTH) == 0.7
    assert clamp_span(0.99, LENGTH, max_ratio=0.98) == pytest.approx(0.98)
    with pytest.raises(ValueError, match="max span ratio"):
        clamp_span(0.5, LENGTH, max_ratio=1.0)


@settings(max_examples=60, deadline=None)
@given(st.tuples(*(st.floats(0.2, 2.0) for _ in range(4))), st.floats(0.0, 10.0))
def test_positions_put_the_solved_lowest_point_where_asked(seed, t: float) -> None:
    reference = smooth_reference(t, seed)
    cf1, cf2 = formation_targets(reference, LENGTH, DENSITY)
    solution = solve_catenary(cf1.position, cf2.position, LENGTH, DENSITY)
    assert solution.lowest_point == pytest.approx(reference.lowest_point, abs=1e-9)
    direction = (cf2.position - cf1.position) / reference.span_m
    assert direction == pytest.approx(
        [math.cos(reference.yaw_rad), math.sin(reference.yaw_rad), 0.0], abs=1e-12
    )
    # Cable force feed-forward equals the solver's end forces.
    assert cf1.cable_force == pytest.approx(solution.force_on_1, rel=1e-8, abs=1e-12)
    assert cf2.cable_force == pytest.approx(solution.force_on_2, rel=1e-8, abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.tuples(*(st.floats(0.2, 2.0) for _ in range(4))), st.floats(0.1, 10.0))
def test_velocity_and_acceleration_match_finite_differences(seed, t: float) -> None:
    h = 1e-5
    now = formation_targets(smooth_reference(t, seed), LENGTH, DENSITY)
    before = formation_targets(smooth_reference(t - h, seed), LENGTH, DENSITY)
    after = formation_targets(smooth_reference(t + h, seed), LENGTH, DENSITY)
    for quad, prev, nxt in zip(now, before, after, strict=True):
        velocity = (nxt.position - prev.position) / (2 * h)
        acceleration = (nxt.velocity - prev.velocity) / (2 * h)
        assert quad.velocity == pytest.approx(velocity, abs=1e-6)
        assert quad.acceleration == pytest.approx(acceleration, abs=1e-5)


def test_static_formation_carries_half_the_cable_each() -> None:
    cf1, cf2 = formation_targets(FormationReference(np.array([0, 0, 0.3]), 0.0, 0.6), 1.0, 0.02)
    assert cf1.position == pytest.approx([-0.3, 0, 0.3 + 0.3628], abs=1e-4)
    assert cf2.position == pytest.approx([0.3, 0, 0.3 + 0.3628], abs=1e-4)
    assert cf1.cable_force[2] == pytest.approx(-0.02 * 9.81 / 2)
    assert cf1.cable_force[0] > 0 > cf2.cable_force[0]  # pulled toward each other
    assert not cf1.velocity.any() and not cf1.acceleration.any()
