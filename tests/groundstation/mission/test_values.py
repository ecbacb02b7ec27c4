"""Out-of-range values and angle expressions."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.groundstation.mission.support import (
    DRAG,
    DRAG_ROLL,
    HOVER,
    ROLL,
    Check,
    assert_error,
    edit,
    line_of,
    loaded,
)

# --------------------------------------------------------------------------------------------
# out-of-range values

OUT_OF_RANGE = [
    pytest.param(
        HOVER,
        "mass_kg: 0.08",
        "mass_kg: -0.08",
        "box.mass_kg",
        "greater than 0",
        id="negative-mass",
    ),
    pytest.param(
        HOVER, "length_m: 1.0", "length_m: 0", "cable.length_m", "greater than 0", id="zero-length"
    ),
    pytest.param(
        HOVER,
        "size_m: [0.155, 0.155, 0.155]",
        "size_m: [0.155, 0.0, 0.155]",
        "box.size_m[1]",
        "at least 0.01",
        id="zero-box-length",
    ),
    pytest.param(
        HOVER,
        "friction: 0.5",
        "friction: -0.1",
        "surface.friction",
        "must be at least 0",
        id="negative-floor-friction",
    ),
    pytest.param(
        DRAG_ROLL,
        "      friction: 1.0",
        "      friction: -1.0",
        "surface.zones[0].friction",
        "must be at least 0",
        id="negative-zone-friction",
    ),
    pytest.param(
        HOVER,
        "linear_density_kg_m: 0.01",
        "linear_density_kg_m: 0.01\n  friction: -1",
        "cable.friction",
        "must be at least 0",
        id="negative-cable-friction",
    ),
    pytest.param(
        HOVER,
        "noise_std_m: 0.001",
        "noise_std_m: 0.001\n  dropout_rate: 1.0",
        "mocap.dropout_rate",
        "less than 1",
        id="dropout-1",
    ),
    pytest.param(
        HOVER,
        "noise_std_m: 0.001",
        "noise_std_m: -0.1",
        "mocap.noise_std_m",
        "must be at least 0",
        id="negative-noise",
    ),
    pytest.param(
        HOVER, "rate_hz: 120", "rate_hz: 0", "mocap.rate_hz", "must be at least 10", id="zero-rate"
    ),
    pytest.param(
        HOVER,
        "rate_hz: 120",
        "rate_hz: 0.01",
        "mocap.rate_hz",
        "must be at least 10",
        id="rate-too-low",
    ),
    pytest.param(
        HOVER,
        "rate_hz: 120",
        "rate_hz: 1001",
        "mocap.rate_hz",
        "must be at most 1000",
        id="rate-too-high",
    ),
    pytest.param(
        DRAG,
        "gamma_rad: pi/12",
        "gamma_rad: pi/2",
        "plan[1].contact.gamma_rad",
        "less than",
        id="gamma-pi-over-2",
    ),
    pytest.param(
        DRAG,
        "gamma_rad: pi/12",
        "gamma_rad: 1.6",
        "plan[1].contact.gamma_rad",
        "less than",
        id="gamma-above-pi-over-2",
    ),
    pytest.param(
        DRAG,
        "gamma_rad: pi/12",
        "gamma_rad: 0",
        "plan[1].contact.gamma_rad",
        "greater than 0",
        id="gamma-zero",
    ),
    pytest.param(
        DRAG,
        "alpha_rad: pi/4",
        "alpha_rad: -pi/4",
        "plan[1].contact.alpha_rad",
        "must be at least 0",
        id="alpha-negative",
    ),
    pytest.param(
        ROLL, "faces: 1", "faces: 0", "plan[1].faces", "must be at least 1", id="zero-faces"
    ),
    pytest.param(
        ROLL,
        "faces: 1",
        "faces: 1\n    max_retries: 11",
        "plan[1].max_retries",
        "must be at most 10",
        id="too-many-retries",
    ),
    pytest.param(
        HOVER,
        "duration_s: 2.0",
        "duration_s: 0",
        "plan[3].duration_s",
        "greater than 0",
        id="zero-duration",
    ),
    pytest.param(
        DRAG,
        "radius_m: 1.0",
        "radius_m: -1.0",
        "plan[1].path.radius_m",
        "greater than 0",
        id="negative-radius",
    ),
    pytest.param(
        DRAG, "sweep_rad: -pi", "sweep_rad: 0", "plan[1].path", "must not be zero", id="zero-sweep"
    ),
    pytest.param(
        HOVER,
        "min_altitude_m: 0.15",
        "min_altitude_m: 0.15\n  land_after_s: 0.05",
        "safety",
        "land_after_s",
        id="land-before-timeout",
    ),
]


@pytest.mark.parametrize(("base", "old", "new", "path", "fragment"), OUT_OF_RANGE)
def test_out_of_range(check: Check, base, old, new, path, fragment) -> None:
    text = edit(base, old, new)
    result = check(text)
    # a one-field check stands at the field's line; a check of a whole section at its key
    where = {"safety": "safety:", "plan[1].path": "    path:"}.get(path, new.splitlines()[-1])
    assert_error(result, line_of(text, where), path, fragment)


def test_gamma_bound_is_said_in_words(check: Check) -> None:
    text = edit(DRAG, "gamma_rad: pi/12", "gamma_rad: pi/2")
    result = check(text)
    message = assert_error(result, line_of(text, "gamma_rad:"), "plan[1].contact.gamma_rad")
    assert "1.5707963267948966" not in message  # 16 digits of radians help nobody


# --------------------------------------------------------------------------------------------
# angle expressions


@pytest.mark.parametrize(
    ("expression", "radians"),
    [
        ("pi/12", math.pi / 12),
        ("pi/2", math.pi / 2),
        ("-pi", -math.pi),
        ("-3*pi/4", -3 * math.pi / 4),
        ("2pi", 2 * math.pi),
        ("2 * pi / 3", 2 * math.pi / 3),
        ("π/6", math.pi / 6),
        ("PI/4", math.pi / 4),
        ("+pi/3", math.pi / 3),
        ("0.5", 0.5),
        ("0", 0.0),
    ],
)
def test_angle_expression(expression: str, radians: float) -> None:
    text = edit(HOVER, "yaw_rad: pi/2", f"yaw_rad: {expression}")
    yaw = loaded(text).mission.plan[2].yaw_rad
    assert yaw == pytest.approx(radians, rel=1e-15, abs=1e-15)


def test_pi_over_12_is_exactly_math_pi_over_12() -> None:
    assert loaded(DRAG).mission.plan[1].contact.gamma_rad == math.pi / 12


@settings(max_examples=25, deadline=None)
@given(
    sign=st.sampled_from(["", "-", "+"]),
    numerator=st.integers(min_value=1, max_value=12),
    denominator=st.integers(min_value=1, max_value=24),
)
def test_any_multiple_of_pi_parses(sign: str, numerator: int, denominator: int) -> None:
    text = edit(HOVER, "yaw_rad: pi/2", f"yaw_rad: {sign}{numerator}*pi/{denominator}")
    expected = (-1 if sign == "-" else 1) * numerator * math.pi / denominator
    assert loaded(text).mission.plan[2].yaw_rad == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("expression", ["banana", "pi*2", "pi/", "2 pies", "pi/two", "--pi"])
def test_bad_angle_expression(check: Check, expression: str) -> None:
    text = edit(HOVER, "yaw_rad: pi/2", f"yaw_rad: {expression}")
    result = check(text)
    assert_error(result, line_of(text, f"yaw_rad: {expression}"), "plan[2].yaw_rad", "not an angle")


def test_banana_is_not_an_angle(check: Check) -> None:
    text = edit(HOVER, "yaw_rad: pi/2", "yaw_rad: banana")
    result = check(text)
    assert result.err == (
        f"error: {result.file}:{line_of(text, 'banana')}: plan[2].yaw_rad: "
        "'banana' is not an angle: use radians or an expression like pi/12\n"
    )


@pytest.mark.parametrize("expression", ["pi/0", "pi/0.0", "3*pi/0"])
def test_angle_divided_by_zero(check: Check, expression: str) -> None:
    text = edit(HOVER, "yaw_rad: pi/2", f"yaw_rad: {expression}")
    result = check(text)
    assert_error(result, line_of(text, "yaw_rad: " + expression), "plan[2].yaw_rad")


def test_angle_expression_only_where_an_angle_is(check: Check) -> None:
    text = edit(HOVER, "duration_s: 2.0", "duration_s: pi")
    result = check(text)
    assert_error(result, line_of(text, "duration_s: pi"), "plan[3].duration_s", "valid number")
