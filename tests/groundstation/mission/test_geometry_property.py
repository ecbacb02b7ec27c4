"""Any sizes, masses, contacts, cable lengths, angles and durations: a mission or one line.

Issue 12, item 4: a box too large for the cable crashed `check` and `fly` with a ValueError.
Every geometric impossibility must be a MissionError located at a field, so a property test
draws those numbers over wide ranges (far past the bounds) and fails on anything else.
"""

from __future__ import annotations

import math
from pathlib import Path

from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from tests.groundstation.mission.support import (
    DRAG_ROLL,
    Check,
    answer,
    assert_error,
    edit,
    line_of,
    run_catenary,
)


def magnitude(low: float, high: float) -> st.SearchStrategy[float]:
    """Positive numbers spread over the decades from ``low`` to ``high`` (log-uniform)."""
    exponents = st.floats(min_value=math.log10(low), max_value=math.log10(high))
    return exponents.map(lambda e: 10.0**e)


SIZE = magnitude(5e-3, 150.0)
NUMBER = st.floats(min_value=-10.0, max_value=10.0)  # past the ranges of angles and the fence


PLACES = {
    "size_m: [0.155, 0.155, 0.155]": "size_m: [{w}, {l}, {h}]",
    "mass_kg: 0.08": "mass_kg: {mass}",
    "length_m: 1.0": "length_m: {cable}",
    "      height_m: 0.05": "      height_m: {drag_h}\n      gamma_rad: {gamma}",
    "      height_m: 0.12": "      height_m: {roll_h}\n      alpha_rad: {alpha}",
    "      duration_s: 5.5": "      duration_s: {drag_s}",
    "duration_per_face_s: 4.0": "duration_per_face_s: {face_s}",
    "  - action: land": (
        "  - action: auto\n    target_m: [{x}, {y}]\n    duration_s: {auto_s}\n"
        "    roll_contact: {{height_m: {roll_h}, alpha_rad: {alpha}}}\n  - action: land"
    ),
}


def mission(values: dict[str, float]) -> str:
    """drag_then_roll with the drawn numbers, and an auto step before its landing."""
    text = DRAG_ROLL.replace("{", "{{").replace("}", "}}")
    for old, new in PLACES.items():
        text = edit(text, old, new)
    return text.format(**values)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    w=SIZE, l=SIZE, h=SIZE, mass=magnitude(1e-4, 2e3), cable=magnitude(0.05, 200.0),
    drag_h=magnitude(1e-4, 2.0), roll_h=magnitude(1e-4, 2.0),
    gamma=st.floats(0.01, 1.56) | NUMBER, alpha=st.floats(0.0, 1.56) | NUMBER,
    drag_s=magnitude(1e-3, 1e4), face_s=magnitude(1e-3, 1e4), auto_s=magnitude(1e-3, 1e4),
    x=st.floats(-2.5, 2.5) | NUMBER, y=st.floats(-2.5, 2.5) | NUMBER,
)  # fmt: skip
def test_any_geometry_is_a_mission_or_one_located_error(**values: float) -> None:
    # Most draws are in range, so the checks past the schema (geometry, plan, physics) run.
    answer(mission(values))  # any exception but a one-line MissionError fails


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    w=st.floats(0.02, 0.8), l=st.floats(0.02, 0.8), h=st.floats(0.02, 0.8),
    mass=magnitude(0.005, 5.0), cable=st.floats(0.3, 3.0),
    drag_h=st.floats(0.0, 0.5), roll_h=st.floats(0.0, 0.5),
    gamma=st.floats(0.01, 1.56), alpha=st.floats(0.0, 1.56),
    drag_s=st.floats(0.5, 60.0), face_s=st.floats(0.5, 20.0), auto_s=st.floats(0.5, 60.0),
    x=st.floats(-1.5, 1.5), y=st.floats(-1.5, 1.5),
)  # fmt: skip
# Found by this test: a roll of 0.5000000000000001 s a face sampled its tip past π/2.
@example(
    w=0.5, l=0.5, h=0.5, mass=1.0, cable=1.0, drag_h=0.0, roll_h=0.0, gamma=1.0, alpha=0.0,
    drag_s=1.0, face_s=0.5000000000000001, auto_s=1.0, x=0.0, y=0.0,
)  # fmt: skip
def test_any_lab_sized_geometry_is_a_mission_or_one_located_error(**values: float) -> None:
    # Lab-sized numbers: many missions are valid, so the plan and its warnings are built too.
    answer(mission(values))


# --------------------------------------------------------------------------------------------
# the boxes of the issue


def test_box_too_large_for_any_lab(check: Check) -> None:
    text = edit(DRAG_ROLL, "size_m: [0.155, 0.155, 0.155]", "size_m: [155, 155, 155]")
    result = check(text)
    assert_error(result, line_of(text, "size_m"), "box.size_m[0]", "must be at most 100")


def test_box_wider_than_the_cable(check: Check) -> None:
    text = edit(DRAG_ROLL, "size_m: [0.155, 0.155, 0.155]", "size_m: [2, 2, 2]")
    result = check(text)
    assert_error(result, line_of(text, "size_m"), "box.size_m", "2 m wide", "1 m cable")


def test_fly_refuses_a_box_wider_than_the_cable_before_anything_starts(tmp_path: Path) -> None:
    text = edit(DRAG_ROLL, "size_m: [0.155, 0.155, 0.155]", "size_m: [2, 2, 2]")
    mission = tmp_path / "wide.yaml"
    mission.write_text(text, encoding="utf-8")
    result = run_catenary("fly", str(mission), "--speed", "max")
    assert (result.returncode, result.stdout) == (2, "")
    where = f"{mission}:{line_of(text, 'size_m')}: box.size_m"
    assert result.stderr.startswith(f"error: {where}: the box is 2 m wide"), result.stderr
    assert len(result.stderr.splitlines()) == 1


def test_box_over_the_vehicles(check: Check) -> None:
    text = edit(DRAG_ROLL, "size_m: [0.155, 0.155, 0.155]", "size_m: [0.8, 2, 0.3]")
    result = check(text)
    assert_error(
        result, line_of(text, "initial_position_m: [-0.8, -0.3"),
        "fleet.vehicles[0].initial_position_m", "cf1 would start inside the box",
    )  # fmt: skip


def test_roll_contact_above_the_box_once_it_lies_down(check: Check) -> None:
    # Found by the property test: a tall box lies down after one quarter turn, so a contact
    # that fits it standing is above its top on the second face (a ValueError before).
    text = edit(DRAG_ROLL, "size_m: [0.155, 0.155, 0.155]", "size_m: [0.155, 0.155, 0.3]")
    text = edit(text, "    faces: 1\n", "    faces: 2\n")
    text = edit(text, "      height_m: 0.12", "      height_m: 0.2")
    result = check(text)
    assert_error(
        result, line_of(text, "height_m: 0.2"), "plan[3].contact.height_m",
        "contact height 0.2 m is above the box's 0.155 m top after 1 quarter turns",
    )  # fmt: skip
