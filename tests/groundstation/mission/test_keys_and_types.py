"""Wrong types, missing and unknown keys, bad choices: one located line naming the field."""

from __future__ import annotations

import pytest

from tests.groundstation.mission.support import (
    DRAG,
    DRAG_ROLL,
    HOVER,
    ROLL,
    Check,
    assert_error,
    edit,
    first_content_line,
    line_of,
    loaded,
    step_line,
)

# --------------------------------------------------------------------------------------------
# wrong types

WRONG_TYPES = [
    pytest.param(
        HOVER,
        "length_m: 1.0",
        "length_m: long",
        "cable.length_m",
        "valid number",
        id="string-for-number",
    ),
    pytest.param(
        HOVER,
        "length_m: 1.0",
        "length_m: '1.0'",
        "cable.length_m",
        "valid number",
        id="quoted-number",
    ),
    pytest.param(
        HOVER,
        "length_m: 1.0",
        'length_m: "1.0"',
        "cable.length_m",
        "valid number",
        id="double-quoted-number",
    ),
    pytest.param(
        HOVER,
        "length_m: 1.0",
        "length_m: true",
        "cable.length_m",
        "valid number",
        id="bool-for-float",
    ),
    pytest.param(
        HOVER,
        "noise_std_m: 0.001",
        "noise_std_m: yes",
        "mocap.noise_std_m",
        "valid number",
        id="yaml11-bool-for-float",
    ),
    pytest.param(
        HOVER, "length_m: 1.0", "length_m:", "cable.length_m", "valid number", id="null-for-float"
    ),
    pytest.param(
        HOVER, "length_m: 1.0", "length_m: .inf", "cable.length_m", "finite", id="infinity"
    ),
    pytest.param(HOVER, "length_m: 1.0", "length_m: .nan", "cable.length_m", "finite", id="nan"),
    pytest.param(
        HOVER,
        "length_m: 1.0",
        "length_m: [1.0]",
        "cable.length_m",
        "valid number",
        id="list-for-float",
    ),
    pytest.param(
        HOVER,
        "size_m: [0.155, 0.155, 0.155]",
        "size_m: [0.155, 0.155, 0.155, 1]",
        "box.size_m",
        "3",
        id="list-too-long",
    ),
    pytest.param(
        HOVER,
        "size_m: [0.155, 0.155, 0.155]",
        "size_m: 0.155",
        "box.size_m",
        "valid array",
        id="scalar-for-list",
    ),
    pytest.param(
        HOVER, "  driver: sim\n", "  driver: [sim]\n", "fleet.driver", "", id="list-for-string"
    ),
    pytest.param(
        ROLL, "faces: 1", "faces: 1.5", "plan[1].faces", "valid integer", id="float-for-int"
    ),
    pytest.param(
        ROLL, "faces: 1", "faces: true", "plan[1].faces", "valid integer", id="bool-for-int"
    ),
    pytest.param(
        HOVER, "version: 1", "version: '1'", "version", "must be one of 1", id="quoted-version"
    ),
    pytest.param(HOVER, "name: hover", "name: my hover", "name", "pattern", id="name-with-space"),
    pytest.param(
        HOVER,
        "fleet:\n  driver: sim\n",
        "fleet: 3\nunused:\n  driver: sim\n",
        "fleet",
        "object",
        id="scalar-for-section",
    ),
    pytest.param(
        HOVER,
        "  - action: hold\n    duration_s: 2.0\n",
        "  - hold\n",
        "plan[3]",
        "object",
        id="scalar-for-step",
    ),
]


@pytest.mark.parametrize(("base", "old", "new", "path", "fragment"), WRONG_TYPES)
def test_wrong_type(check: Check, base: str, old: str, new: str, path: str, fragment: str):
    text = edit(base, old, new)
    result = check(text)
    assert_error(result, line_of(text, new.strip().splitlines()[0]), path, fragment)


def test_list_too_short_names_the_list_and_its_length(check: Check) -> None:
    text = edit(HOVER, "size_m: [0.155, 0.155, 0.155]", "size_m: [0.155, 0.155]")
    result = check(text)
    message = assert_error(result, line_of(text, "size_m:"), "box.size_m", "3")
    assert "missing required key" not in message


def test_one_vehicle_instead_of_two(check: Check) -> None:
    second = HOVER[HOVER.index("    - name: cf2") : HOVER.index("\nmocap:")]
    text = edit(HOVER, second, "")
    result = check(text)
    message = assert_error(result, line_of(text, "vehicles:"), "fleet.vehicles", "2")
    assert "missing required key" not in message


def test_bool_is_not_a_version(check: Check) -> None:
    text = edit(HOVER, "version: 1", "version: true")
    result = check(text)
    assert_error(result, line_of(text, "version: true"), "version", "must be a number")


def test_integer_where_a_float_is_expected_is_fine() -> None:
    mission = loaded(edit(HOVER, "length_m: 1.0", "length_m: 1")).mission
    assert mission.cable.length_m == 1.0


def test_exponent_notation_is_a_number() -> None:
    # 5e-4 is a number in YAML 1.2 and JSON; PyYAML's YAML 1.1 resolver reads it as a string.
    mission = loaded(edit(HOVER, "noise_std_m: 0.001", "noise_std_m: 5e-4")).mission
    assert mission.mocap.noise_std_m == pytest.approx(5e-4)


# --------------------------------------------------------------------------------------------
# missing keys


@pytest.mark.parametrize("key", ["version", "name", "fleet", "cable", "box", "surface", "plan"])
def test_missing_top_level_key(check: Check, key: str) -> None:
    lines = HOVER.splitlines(keepends=True)
    start = next(i for i, line in enumerate(lines) if line.startswith(f"{key}:"))
    end = start + 1
    while end < len(lines) and lines[end].startswith((" ", "#")):
        end += 1
    text = "".join(lines[:start] + lines[end:])
    result = check(text)
    assert_error(result, first_content_line(text), key, "missing required key")


def test_missing_nested_key(check: Check) -> None:
    text = edit(HOVER, "  length_m: 1.0\n", "")
    result = check(text)
    assert_error(result, line_of(text, "cable:"), "cable.length_m", "missing required key")


def test_missing_plan_step_key(check: Check) -> None:
    text = edit(HOVER, "    height_m: 0.6\n", "")
    result = check(text)
    assert_error(result, step_line(text, 0), "plan[0].height_m", "missing required key")


def test_missing_path_key(check: Check) -> None:
    text = edit(DRAG, "      radius_m: 1.0\n", "")
    result = check(text)
    assert_error(
        result, line_of(text, "    path:"), "plan[1].path.radius_m", "missing required key"
    )


def test_missing_contact_height(check: Check) -> None:
    text = edit(DRAG, "      height_m: 0.05\n", "")
    result = check(text)
    assert_error(
        result, line_of(text, "    contact:"), "plan[1].contact.height_m", "missing required key"
    )


def test_missing_action(check: Check) -> None:
    text = edit(HOVER, "  - action: hold\n    duration_s: 2.0\n", "  - duration_s: 2.0\n")
    result = check(text)
    assert_error(
        result, line_of(text, "- duration_s: 2.0"), "plan[3].action", "missing required key"
    )


def test_missing_path_type(check: Check) -> None:
    text = edit(DRAG, "      type: arc", "      #")
    result = check(text)
    assert_error(result, line_of(text, "    path:"), "plan[1].path.type", "missing required key")


def test_empty_plan(check: Check) -> None:
    text = HOVER[: HOVER.index("plan:")] + "plan: []\n"
    result = check(text)
    assert_error(result, line_of(text, "plan: []"), "plan", "at least 1")


def test_roll_needs_exactly_one_amount(check: Check) -> None:
    text = edit(ROLL, "    faces: 1\n", "")
    result = check(text)
    assert_error(result, step_line(text, 1), "plan[1]", "exactly one of faces or angle_rad")
    text = edit(ROLL, "    faces: 1\n", "    faces: 1\n    angle_rad: pi/2\n")
    result = check(text)
    assert_error(result, step_line(text, 1), "plan[1]", "exactly one of faces or angle_rad")


# --------------------------------------------------------------------------------------------
# unknown keys


def test_unknown_top_level_key(check: Check) -> None:
    text = edit(HOVER, "name: hover\n", "name: hover\ncolour: red\n")
    result = check(text)
    assert_error(result, line_of(text, "colour:"), "colour", "unknown key")


def test_unknown_key_in_the_second_vehicle(check: Check) -> None:
    cf2 = line_of(HOVER, "- name: cf2")
    old = HOVER.splitlines(keepends=True)[cf2]  # the line after "- name: cf2"
    text = edit(HOVER, "    - name: cf2\n" + old, "    - name: cf2\n      colour: red\n" + old)
    result = check(text)
    assert_error(result, line_of(text, "colour:"), "fleet.vehicles[1].colour", "unknown key")


def test_unknown_key_inside_a_path(check: Check) -> None:
    text = edit(DRAG_ROLL, "      timing: min_jerk\n", "      timing: min_jerk\n      speed: 2\n")
    result = check(text)
    message = assert_error(result, line_of(text, "speed:"), "plan[2].path.speed", "unknown key")
    assert "did you mean" not in message


@pytest.mark.parametrize(
    ("base", "old", "new", "path", "meant"),
    [
        pytest.param(
            HOVER, "rate_hz: 120", "rate_hx: 120", "mocap.rate_hx", "rate_hz", id="optional-key"
        ),
        pytest.param(
            DRAG_ROLL,
            "timing: min_jerk",
            "timming: min_jerk",
            "plan[2].path.timming",
            "timing",
            id="inside-a-path",
        ),
        pytest.param(HOVER, "safety:", "safty:", "safty", "safety", id="top-level-section"),
        pytest.param(
            HOVER,
            "  length_m: 1.0",
            "  lenght_m: 1.0",
            "cable.lenght_m",
            "length_m",
            id="required-key",
        ),
        pytest.param(
            DRAG,
            "      height_m: 0.05",
            "      hieght_m: 0.05",
            "plan[1].contact.hieght_m",
            "height_m",
            id="required-nested-key",
        ),
    ],
)
def test_near_miss_key_gets_a_did_you_mean(
    check: Check, base: str, old: str, new: str, path: str, meant: str
) -> None:
    text = edit(base, old, new)
    result = check(text)
    assert_error(result, line_of(text, new), path, f"unknown key (did you mean '{meant}'?)")


# --------------------------------------------------------------------------------------------
# bad choices


@pytest.mark.parametrize(
    ("base", "old", "new", "path", "fragments"),
    [
        pytest.param(
            HOVER,
            "driver: sim",
            "driver: tello",
            "fleet.driver",
            ("must be one of", "'crazyflie'", "'tello'"),
            id="driver",
        ),
        pytest.param(
            HOVER,
            "kind: sim",
            "kind: kinect",
            "mocap.kind",
            ("must be one of", "'optitrack'", "'kinect'"),
            id="mocap-kind",
        ),
        pytest.param(
            DRAG_ROLL,
            "timing: min_jerk",
            "timing: cubic",
            "plan[2].path.timing",
            ("'linear'", "'min_jerk'", "'cubic'"),
            id="timing",
        ),
        pytest.param(
            HOVER, "version: 1", "version: 2", "version", ("must be one of 1", "2"), id="version"
        ),
        pytest.param(
            HOVER,
            "- name: cf2",
            "- name: cf3",
            "fleet.vehicles[1].name",
            ("'cf2'", "'cf3'"),
            id="vehicle-name",
        ),
        pytest.param(
            HOVER,
            "- action: hold",
            "- action: hover",
            "plan[3].action",
            ("unknown action 'hover'", "'hold'", "'land'"),
            id="action",
        ),
        pytest.param(
            DRAG_ROLL,
            "type: line",
            "type: spiral",
            "plan[2].path.type",
            ("unknown type 'spiral'", "'arc'", "'waypoints'"),
            id="path-type",
        ),
    ],
)
def test_bad_choice(check: Check, base, old, new, path, fragments) -> None:
    text = edit(base, old, new)
    result = check(text)
    assert_error(result, line_of(text, new), path, *fragments)


def test_unknown_vehicle_profile(check: Check) -> None:
    cf2 = line_of(HOVER, "- name: cf2")
    profile = line_of(HOVER, "profile: crazybolt", after=cf2)
    lines = HOVER.splitlines(keepends=True)
    lines[profile - 1] = lines[profile - 1].replace("crazybolt", "crazyboat")
    text = "".join(lines)
    result = check(text)
    assert_error(
        result, profile, "fleet.vehicles[1].profile", "unknown profile 'crazyboat'", "crazybolt"
    )


def test_two_vehicles_with_the_same_name(check: Check) -> None:
    text = edit(HOVER, "- name: cf2", "- name: cf1")
    result = check(text)
    second = line_of(text, "- name: cf1", after=line_of(text, "- name: cf1"))
    assert_error(result, second, "fleet.vehicles[1].name", "cf1", "cf2")
