"""Any sizes, masses, contacts, cable lengths, angles and durations: a mission or one line.

Issue 12, item 4: a box too large for the cable crashed `check` and `fly` with a ValueError.
Every geometric impossibility must be a MissionError located at a field, so a property test
draws those numbers over wide ranges (far past the bounds) and fails on anything else.
"""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.groundstation.mission.support import (
    DRAG_ROLL,
    Check,
    answer,
    assert_error,
    edit,
    line_of,
)


def magnitude(low: float, high: float) -> st.SearchStrategy[float]:
    """Positive numbers spread over the decades from ``low`` to ``high`` (log-uniform)."""
    exponents = st.floats(min_value=math.log10(low), max_value=math.log10(high))
    return exponents.map(lambda e: 10.0**e) | st.sampled_from([low, high])


SIZE = magnitude(1e-4, 1e3)
NUMBER = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e4, max_value=1e4)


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
    w=SIZE, l=SIZE, h=SIZE, mass=magnitude(1e-6, 1e5), cable=magnitude(1e-3, 1e3),
    drag_h=magnitude(1e-4, 10.0), roll_h=magnitude(1e-4, 10.0),
    gamma=NUMBER, alpha=NUMBER, drag_s=magnitude(1e-6, 1e5), face_s=magnitude(1e-6, 1e5),
    auto_s=magnitude(1e-6, 1e5), x=NUMBER, y=NUMBER,
)  # fmt: skip
def test_any_geometry_is_a_mission_or_one_located_error(**values: float) -> None:
    answer(mission(values))  # any exception but a one-line MissionError fails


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


def test_box_over_the_vehicles(check: Check) -> None:
    text = edit(DRAG_ROLL, "size_m: [0.155, 0.155, 0.155]", "size_m: [0.8, 2, 0.3]")
    result = check(text)
    assert_error(
        result, line_of(text, "initial_position_m: [-0.8, -0.3"),
        "fleet.vehicles[0].initial_position_m", "cf1 would start inside the box",
    )  # fmt: skip
