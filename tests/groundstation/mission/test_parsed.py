"""The parsed objects: defaults, derived values, plans."""

from __future__ import annotations

import math

import pytest
from pydantic import ValidationError

from groundstation.mission import load_mission
from groundstation.mission.plan import build_plan, contact_geometry
from groundstation.mission.schema import DragStep, RollStep
from tests.groundstation.mission.support import (
    DRAG,
    DRAG_ROLL,
    HOVER,
    MISSIONS,
    ROLL,
    Check,
    assert_warnings,
    edit,
    line_of,
    loaded,
    step_line,
)

# --------------------------------------------------------------------------------------------
# the parsed objects


def test_defaults_are_applied() -> None:
    text = HOVER[: HOVER.index("mocap:")] + HOVER[HOVER.index("cable:") :]
    text = edit(text, "  min_altitude_m: 0.15\n", "")
    text = edit(text, "  linear_density_kg_m: 0.01\n", "")
    mission = loaded(text).mission
    assert mission.mocap.kind == "sim"
    assert mission.mocap.rate_hz == 120.0
    assert mission.mocap.host is None
    assert dict(mission.mocap.bodies) == {"cf1": "cf1", "cf2": "cf2", "box": "box"}
    assert mission.mocap.dropout_rate == 0.0
    assert mission.safety.min_altitude_m == 0.15
    assert mission.safety.max_span_ratio == 0.95
    assert mission.safety.mocap_timeout_s == 0.1
    assert mission.safety.land_after_s == 0.5
    assert mission.cable.linear_density_kg_m == 0.01
    assert mission.cable.friction == 0.8
    assert mission.box.initial_yaw_rad == 0.0
    assert mission.surface.zones == ()
    assert mission.controller.tension_feedforward is True
    assert mission.controller.box_position.kp == (1.2, 1.2, 0.0)
    assert mission.controller.box_yaw.kp == 1.0


def test_minimal_mission_defaults() -> None:
    text = (
        "version: 1\nname: tiny\n"
        "fleet:\n  vehicles: [{name: cf1}, {name: cf2}]\n"
        "cable: {length_m: 1.0}\n"
        "box: {size_m: [0.155, 0.155, 0.155], mass_kg: 0.08, initial_position_m: [0, 0]}\n"
        "surface: {friction: 0.2}\n"
        "plan:\n  - {action: takeoff, height_m: 0.5}\n"
        "  - {action: drag, path: {type: line, end_m: [0.5, 0], duration_s: 5}}\n"
        "  - {action: land}\n"
    )
    mission = loaded(text).mission
    assert mission.fleet.driver == "sim"
    assert [v.profile for v in mission.fleet.vehicles] == ["crazybolt", "crazybolt"]
    assert mission.description == ""
    assert mission.safety.geofence.min_m == (-3.0, -3.0, 0.0)
    assert mission.safety.geofence.max_m == (3.0, 3.0, 2.5)
    takeoff, drag, land = mission.plan
    assert takeoff.duration_s == 3.0 and land.duration_s == 3.0
    assert isinstance(drag, DragStep)
    assert drag.path.timing == "min_jerk"
    assert drag.path.start_m is None
    assert drag.contact.height_m == 0.05
    assert drag.contact.gamma_rad == math.pi / 12
    assert drag.contact.alpha_rad == math.pi / 4
    assert drag.contact.leg_length_m is None
    assert drag.max_retries == 2


def test_roll_and_arc_defaults() -> None:
    roll = loaded(
        edit(
            ROLL,
            "      height_m: 0.12\n      gamma_rad: pi/12\n      alpha_rad: pi/4\n",
            "      height_m: 0.12\n",
        )
    ).mission.plan[1]
    assert isinstance(roll, RollStep)
    assert roll.contact.height_m == 0.12
    assert roll.contact.gamma_rad == math.pi / 12
    assert roll.contact.alpha_rad == math.pi / 4
    assert roll.heading_rad == 0.0
    assert roll.total_angle_rad == math.pi / 2
    arc = loaded(DRAG).mission.plan[1].path
    assert arc.timing == "linear"


def test_leg_length_is_derived_from_the_cable() -> None:
    mission = loaded(DRAG).mission
    contact = mission.plan[1].contact
    assert contact.leg_length_m is None
    width = mission.box.size_m[0]
    geometry = contact_geometry(mission, contact)
    assert geometry.leg_length_m == pytest.approx((mission.cable.length_m - width) / 2)
    assert geometry.leg_length_m == pytest.approx((1.0 - 0.155) / 2)


def test_given_leg_length_is_kept() -> None:
    text = edit(DRAG, "      height_m: 0.05\n", "      height_m: 0.05\n      leg_length_m: 0.3\n")
    mission = loaded(text).mission
    assert contact_geometry(mission, mission.plan[1].contact).leg_length_m == 0.3


def test_mission_objects_are_frozen() -> None:
    mission = loaded(HOVER).mission
    with pytest.raises(ValidationError):
        mission.cable.length_m = 2.0  # type: ignore[misc]
    with pytest.raises(ValidationError):
        mission.name = "other"  # type: ignore[misc]
    with pytest.raises(ValidationError):
        mission.plan[0].height_m = 1.0  # type: ignore[misc]
    assert isinstance(mission.plan, tuple)
    assert isinstance(mission.fleet.vehicles, tuple)


def test_loaded_mission_knows_lines() -> None:
    mission = load_mission(MISSIONS / "hover.yaml")
    assert mission.lines[("cable", "length_m")] == line_of(HOVER, "length_m:")
    assert mission.lines[("plan", 1)] == step_line(HOVER, 1)


def test_drag_semicircle_plan_ends_at_the_far_side() -> None:
    steps = build_plan(loaded(DRAG).mission)
    assert [step.action for step in steps] == ["takeoff", "drag", "land"]
    drag = steps[1]
    assert (drag.box_start.x_m, drag.box_start.y_m) == pytest.approx((0.0, 1.0), abs=1e-9)
    assert (drag.box_end.x_m, drag.box_end.y_m) == pytest.approx((0.0, -1.0), abs=1e-9)
    assert drag.duration_s == pytest.approx(15.708)
    assert drag.friction == 0.2
    assert drag.reason == ""
    # halfway along x = sin t, y = cos t the box is at (1, 0)
    middle = drag.box_path.sample(drag.duration_s / 2).position
    assert (middle[0], middle[1]) == pytest.approx((1.0, 0.0), abs=1e-3)
    assert steps[2].box_start == drag.box_end


def test_drag_then_roll_resolves_the_roll() -> None:
    mission = loaded(DRAG_ROLL).mission
    steps = build_plan(mission)
    assert [step.action for step in steps] == ["takeoff", "move", "drag", "roll", "land"]
    drag, roll = steps[2], steps[3]
    assert (drag.box_end.x_m, drag.box_end.y_m) == pytest.approx((0.5, 0.0), abs=1e-9)
    assert roll.box_start == drag.box_end
    assert roll.box_end.x_m == pytest.approx(0.5 + 0.155)
    assert roll.box_end.y_m == pytest.approx(0.0, abs=1e-9)
    assert roll.roll is not None and roll.roll.faces == 1
    assert roll.friction == 1.0  # the edge it tips over stands on the rough zone
    assert drag.friction == 0.2


AUTO_DRAG = (
    "  - action: drag\n    path:\n      type: line\n      end_m: [0.5, 0.0]\n"
    "      duration_s: 5.5\n      timing: min_jerk\n    contact:\n      height_m: 0.05\n"
)


def test_auto_picks_drag_on_low_friction(check: Check) -> None:
    text = edit(
        DRAG_ROLL, AUTO_DRAG, "  - action: auto\n    target_m: [0.5, 0.0]\n    duration_s: 5.5\n"
    )
    step = build_plan(loaded(text).mission)[2]
    assert step.action == "drag"
    assert step.friction == 0.2
    assert "slides" in step.reason
    assert (step.box_end.x_m, step.box_end.y_m) == pytest.approx((0.5, 0.0), abs=1e-9)
    result = check(text)
    assert_warnings(result)
    assert "[auto: slides" in result.out


def test_auto_picks_roll_on_high_friction(check: Check) -> None:
    roll = "  - action: roll\n    faces: 1\n    heading_rad: 0.0\n    duration_per_face_s: 4.0\n"
    text = edit(ROLL, roll, "  - action: auto\n    target_m: [0.155, 0.5]\n    duration_s: 4.0\n")
    text = edit(text, "    contact:\n", "    roll_contact:\n")
    step = build_plan(loaded(text).mission)[1]
    assert step.action == "roll"
    assert step.reason and "tips" in step.reason
    assert step.roll is not None and step.roll.faces == 1
    assert step.box_end.x_m == pytest.approx(0.155)
    result = check(text)
    assert_warnings(result)
    assert "[auto: tips" in result.out
