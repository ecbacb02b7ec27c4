"""Missions that can be flown but will not work as written pass with warnings."""

from __future__ import annotations

from tests.groundstation.mission.support import (
    DRAG,
    DRAG_ROLL,
    HOVER,
    ROLL,
    Check,
    assert_warnings,
    edit,
    line_of,
    step_line,
)

# --------------------------------------------------------------------------------------------
# physics warnings


def test_drag_on_high_friction_tips_first(check: Check) -> None:
    text = edit(DRAG, "friction: 0.2 ", "friction: 1.0 ")
    result = check(text)
    assert_warnings(result, (step_line(text, 1), "plan[1]", "tips"))
    assert "roll it" in result.out


def test_roll_on_low_friction_slides_first(check: Check) -> None:
    text = edit(ROLL, "friction: 1.0 ", "friction: 0.2 ")
    result = check(text)
    assert_warnings(result, (step_line(text, 1), "plan[1]", "slides"))
    assert "drag it" in result.out


def test_drag_of_a_very_heavy_box(check: Check) -> None:
    text = edit(DRAG, "mass_kg: 0.08", "mass_kg: 5.0")
    result = check(text)
    assert_warnings(result, (step_line(text, 1), "plan[1]", "the pair can pull"))
    assert "sliding the box" in result.out


def test_roll_of_a_very_heavy_box(check: Check) -> None:
    text = edit(ROLL, "mass_kg: 0.08", "mass_kg: 5.0")
    result = check(text)
    assert_warnings(result, (step_line(text, 1), "plan[1]", "tipping the box needs"))


def test_near_taut_span(check: Check) -> None:
    text = edit(HOVER, "span_m: 0.8", "span_m: 0.97")
    result = check(text)
    assert_warnings(result, (line_of(text, "span_m: 0.97"), "plan[1].span_m", "near-taut"))
    assert "0.95 L" in result.out


def test_span_just_inside_the_ratio_is_quiet(check: Check) -> None:
    result = check(edit(HOVER, "span_m: 0.8", "span_m: 0.95"))
    assert_warnings(result)


def test_plan_not_ending_with_land(check: Check) -> None:
    text = edit(HOVER, "  - action: land\n    duration_s: 3.0\n", "")
    result = check(text)
    assert_warnings(result, (step_line(text, 3), "plan[3]", "does not end with land"))


def test_contact_so_low_the_quads_fly_below_min_altitude(check: Check) -> None:
    text = edit(DRAG, "      height_m: 0.05\n", "      height_m: 0.0\n")
    result = check(text)
    assert_warnings(result, (step_line(text, 1), "plan[1]", "below the 0.15 m minimum altitude"))


def test_take_off_below_min_altitude(check: Check) -> None:
    text = edit(HOVER, "height_m: 0.6", "height_m: 0.1")
    result = check(text)
    assert_warnings(result, (line_of(text, "height_m: 0.1"), "plan[0].height_m", "minimum"))


def test_path_starting_away_from_the_box(check: Check) -> None:
    text = edit(
        DRAG_ROLL,
        "      end_m: [0.5, 0.0]\n",
        "      start_m: [0.3, 0.0]\n      end_m: [0.5, 0.0]\n",
    )
    result = check(text)
    assert_warnings(result, (line_of(text, "    path:"), "plan[2].path", "starts 0.30 m from"))


def test_roll_by_a_part_face(check: Check) -> None:
    text = edit(ROLL, "faces: 1", "angle_rad: pi/8")
    result = check(text)
    assert_warnings(result, (line_of(text, "angle_rad:"), "plan[1].angle_rad", "balanced"))


def test_several_warnings_in_file_order(check: Check) -> None:
    text = edit(HOVER, "height_m: 0.6", "height_m: 0.1")
    text = edit(text, "span_m: 0.8", "span_m: 0.97")
    result = check(text)
    assert_warnings(
        result,
        (line_of(text, "height_m: 0.1"), "plan[0].height_m", "minimum"),
        (line_of(text, "span_m: 0.97"), "plan[1].span_m", "near-taut"),
    )
