"""switch_action: a planned drag redone as rolls, a roll as a drag, from where the box is."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from groundstation.mission import load_mission
from groundstation.mission.plan import BoxPose, build_plan, switch_action
from groundstation.mission.schema import Mission

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
FACE_TRAVEL_M = 0.155  # the missions' box is a 0.155 m cube: each quarter turn moves it that far


def mission(name: str) -> Mission:
    return load_mission(MISSIONS / f"{name}.yaml").mission


def test_a_drag_switched_becomes_rolls_toward_the_drags_end() -> None:
    semicircle = mission("drag_semicircle")
    drag = build_plan(semicircle)[1]
    assert drag.action == "drag"
    here = BoxPose(0.5, 0.8, 0.3)
    rolls = switch_action(semicircle, drag, here)

    assert rolls.action == "roll" and rolls.index == drag.index and rolls.spec is drag.spec
    assert rolls.box_path is None and rolls.roll is not None
    assert rolls.contact.height_m == pytest.approx(0.12)  # the roll's default contact
    assert rolls.contact.gamma_rad == pytest.approx(math.pi / 12)
    assert rolls.contact.alpha_rad == pytest.approx(math.pi / 4)
    assert rolls.contact.leg_length_m == pytest.approx((1.0 - 0.155) / 2)
    end = drag.box_end
    assert (end.x_m, end.y_m) == pytest.approx((0.0, -1.0), abs=1e-6)
    heading = math.atan2(end.y_m - here.y_m, end.x_m - here.x_m)
    assert rolls.roll.heading_rad == pytest.approx(heading)
    assert rolls.roll.faces >= 1 and rolls.roll.final_tip_rad == 0.0
    assert rolls.box_start == here
    # Whole faces cover the distance to the drag's end, to within half a face.
    assert rolls.box_end.distance_to(end) <= FACE_TRAVEL_M / 2
    assert here.distance_to(rolls.box_end) == pytest.approx(rolls.roll.faces * FACE_TRAVEL_M)
    # In the drag's time, on the floor's friction, and saying why.
    assert rolls.duration_s == pytest.approx(drag.duration_s)
    assert rolls.friction == pytest.approx(0.2) and rolls.budget is not None
    assert rolls.reason == "switched from drag by the operator"


def test_a_roll_switched_becomes_a_drag_to_the_rolls_end() -> None:
    roll_mission = mission("roll")
    roll = build_plan(roll_mission)[1]
    assert roll.action == "roll"
    here = BoxPose(0.03, 0.52, 0.05)
    drag = switch_action(roll_mission, roll, here)

    assert drag.action == "drag" and drag.index == roll.index and drag.roll is None
    assert drag.contact.height_m == pytest.approx(0.05)  # the drag's default contact
    path = drag.box_path
    centre_height = roll_mission.box.size_m[2] / 2
    start, finish = path.sample(0.0).position, path.sample(path.duration_s).position
    np.testing.assert_allclose(start, [here.x_m, here.y_m, centre_height], atol=1e-9)
    end = roll.box_end
    assert (end.x_m, end.y_m) == pytest.approx((0.155, 0.5), abs=1e-6)
    np.testing.assert_allclose(finish, [end.x_m, end.y_m, centre_height], atol=1e-9)
    assert drag.box_start == here
    assert (drag.box_end.x_m, drag.box_end.y_m) == pytest.approx((end.x_m, end.y_m))
    assert drag.duration_s == pytest.approx(roll.duration_s) == path.duration_s
    assert drag.friction == pytest.approx(1.0)
    assert drag.reason == "switched from roll by the operator"


def test_an_auto_step_switches_with_its_own_contacts(tmp_path: Path) -> None:
    text = (MISSIONS / "roll.yaml").read_text()
    start, end = text.index("  - action: roll"), text.index("  - action: land")
    auto = (
        "  - action: auto\n    target_m: [0.155, 0.5]\n    duration_s: 4.0\n"
        "    drag_contact: {height_m: 0.04}\n    roll_contact: {height_m: 0.1}\n"
    )
    path = tmp_path / "auto.yaml"
    path.write_text(text[:start] + auto + text[end:])
    auto_mission = load_mission(path).mission
    step = build_plan(auto_mission)[1]
    assert step.action == "roll"  # high friction: it tips
    here = BoxPose(0.0, 0.5, 0.0)
    drag = switch_action(auto_mission, step, here)
    assert drag.action == "drag" and drag.contact.height_m == pytest.approx(0.04)
    back = switch_action(auto_mission, drag, here)
    assert back.action == "roll" and back.contact.height_m == pytest.approx(0.1)
    assert back.roll.faces == 1 and back.roll.heading_rad == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("index", range(5))
def test_only_box_steps_switch(index: int) -> None:
    hover = mission("hover")
    step = build_plan(hover)[index]
    assert step.action in ("takeoff", "move", "hold", "land")
    with pytest.raises(ValueError, match=f"is a {step.action}, not a drag or a roll"):
        switch_action(hover, step, BoxPose(1.5, 1.5, 0.0))
