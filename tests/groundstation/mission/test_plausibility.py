"""Valid numbers that look like unit slips are warned about (issue 12, item 5)."""

from __future__ import annotations

from tests.groundstation.mission.support import (
    DRAG_ROLL,
    HOVER,
    ROLL,
    Check,
    assert_error,
    assert_warnings,
    edit,
    line_of,
    step_line,
)


def test_yaw_in_degrees(check: Check) -> None:
    text = edit(HOVER, "yaw_rad: pi/2", "yaw_rad: 90")
    result = check(text)
    assert_warnings(
        result, (line_of(text, "yaw_rad: 90"), "plan[2].yaw_rad", "did you mean degrees?")
    )
    assert "90 rad is 5157°, more than a turn" in result.out


def test_box_yaw_in_degrees(check: Check) -> None:
    text = edit(ROLL, "initial_yaw_rad: 0.0", "initial_yaw_rad: -180")
    result = check(text)
    assert_warnings(
        result, (line_of(text, "initial_yaw_rad"), "box.initial_yaw_rad", "did you mean degrees?")
    )


def test_roll_of_many_faces_is_not_degrees(check: Check) -> None:
    text = edit(ROLL, "faces: 1", "angle_rad: 3*pi")
    result = check(text)
    assert result.code == 0, result.err
    assert "degrees" not in result.out


def test_plan_longer_than_a_battery(check: Check) -> None:
    text = edit(HOVER, "duration_s: 2.0", "duration_s: 700")
    result = check(text)
    assert_warnings(result, (step_line(text, 3), "plan[3]", "longer than a battery flies"))
    assert "the plan lasts 11.9 min by the end of this step" in result.out


def test_friction_above_two(check: Check) -> None:
    text = edit(HOVER, "friction: 0.5", "friction: 5")
    result = check(text)
    assert_warnings(result, (line_of(text, "friction: 5"), "surface.friction", "μ = 5 grips"))


def test_cable_too_long_to_lift_names_the_length(check: Check) -> None:
    text = edit(DRAG_ROLL, "length_m: 1.0", "length_m: 60")
    result = check(text)
    assert_error(result, line_of(text, "length_m: 60"), "cable.length_m", "60 m cable")


def test_cable_too_long_to_control_names_the_length(check: Check) -> None:
    text = edit(HOVER, "length_m: 1.0", "length_m: 30")
    result = check(text)
    assert_warnings(result, (line_of(text, "length_m: 30"), "cable.length_m", "thrust/weight"))


def test_cable_too_dense_still_names_the_density(check: Check) -> None:
    text = edit(DRAG_ROLL, "linear_density_kg_m: 0.01", "linear_density_kg_m: 1.0")
    result = check(text)
    assert_error(result, line_of(text, "linear_density_kg_m"), "cable.linear_density_kg_m")
