"""Hostile mission files are answered quickly with one located line (issue 11, item 3).

Each case once hung, exhausted memory or escaped as another exception; now each is a
MissionError within two seconds, at the line and field that caused it.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from groundstation.mission.loader import MAX_DEPTH, MAX_FILE_BYTES, MAX_VALUES
from tests.groundstation.mission.support import (
    DRAG,
    DRAG_ROLL,
    HOVER,
    ROLL,
    Check,
    answer,
    assert_error,
    edit,
    line_of,
    run_catenary,
    step_line,
    time_limit,
)

BOMB = "a0: &a0 [" + ", ".join(["x"] * 5000) + "]\na1: &a1 [" + ", ".join(["*a0"] * 5000) + "]\n"
LAUGHS = "l0: &l0 [lol]\n" + "".join(
    f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]\n" for i in range(1, 10)
)
CHAIN = "c0: &c0 x\n" + "".join(f"c{i}: &c{i} [*c{i - 1}]\n" for i in range(1, 300))
MERGES = "m0: &m0 {}\n" + "".join(
    f"m{i}: &m{i} {{<<: [*m{i - 1}, *m{i - 1}]}}\n" for i in range(1, 40)
)


def error_of(text: str) -> str:
    """The one-line error of a mission that must be refused in time."""
    error = answer(text)
    assert error is not None, "the mission was accepted"
    return str(error)


# --------------------------------------------------------------------------------------------
# the shape of the file: aliases, nesting, size, tags, characters


@pytest.mark.parametrize(
    ("prefix", "line"),
    [(BOMB, 1), (LAUGHS, 1), (MERGES, 3)],
    ids=["5000x5000-aliases", "billion-laughs", "merge-key-doubling"],
)
def test_alias_expansion_is_bounded(prefix: str, line: int) -> None:
    # located where the value that breaks the limit is written (here: inside an anchor)
    message = error_of(prefix + HOVER)
    assert message.startswith(f"hostile.yaml:{line}: "), message
    assert f"too large: more than {MAX_VALUES} values once aliases are expanded" in message


def test_alias_chain_is_bounded_by_nesting() -> None:
    message = error_of(CHAIN + HOVER)
    assert message.startswith("hostile.yaml:1: c"), message
    assert message.endswith(f"too large: nested deeper than {MAX_DEPTH} levels"), message


def test_deep_block_nesting_has_a_line() -> None:
    text = HOVER + "".join("  " * i + f"k{i}:\n" for i in range(3000)) + "  " * 3000 + "v\n"
    message = error_of(text)
    assert message == (
        f"hostile.yaml:{line_of(text, f'k{MAX_DEPTH - 1}:')}: "
        f"too large: nested deeper than {MAX_DEPTH} levels"
    )


def test_deep_flow_nesting_is_located_without_json_words() -> None:
    text = edit(HOVER, "length_m: 1.0", "length_m: " + "[" * 3000 + "]" * 3000)
    message = error_of(text)
    assert message.startswith(f"hostile.yaml:{line_of(text, 'length_m: [[')}: "), message
    assert "nested deeper than" in message
    assert "JSON" not in message


def test_lone_surrogate_is_located_without_json_words() -> None:
    text = edit(HOVER, "description:", 'description: "a \\ud800 b"\nx:')
    message = error_of(text)
    assert message.startswith(f"hostile.yaml:{line_of(text, 'description:')}: description: ")
    assert "lone surrogate" in message
    assert "JSON" not in message


@pytest.mark.parametrize(
    "tag", ["!!binary aGVsbG8=", "!!set {a, b}", "!!omap [{a: 1}]"], ids=["binary", "set", "omap"]
)
def test_explicit_yaml_types_are_refused(tag: str) -> None:
    text = edit(HOVER, "description:", f"description: {tag}\nx:")
    message = error_of(text)
    name = tag.split()[0]
    assert message == (
        f"hostile.yaml:{line_of(text, tag)}: description: YAML tag {name} is not allowed"
    )


def test_many_unknown_keys_stop_at_the_value_limit() -> None:
    text = HOVER + "".join(f"k{i}: 1\n" for i in range(25_000))
    message = error_of(text)
    assert f"too large: more than {MAX_VALUES} values" in message


def test_merge_keys_still_merge_and_own_keys_win() -> None:
    merged = "  <<: {length_m: 5.0, friction: 0.8}\n  length_m: 1.0\n"
    text = edit(HOVER, "  length_m: 1.0\n", merged)
    assert answer(text) is None


# --------------------------------------------------------------------------------------------
# strings and numbers that used to hang or overflow


def test_angle_of_many_spaces() -> None:
    text = edit(HOVER, "yaw_rad: 0.0", 'yaw_rad: "' + " " * 40_000 + 'x"')
    message = error_of(text)
    line = line_of(text, 'yaw_rad: "')
    assert message.startswith(f"hostile.yaml:{line}: plan[1].yaw_rad: "), message
    assert "too long for an angle" in message


@pytest.mark.parametrize("value", ["1e6", "1e9", "1e308"])
def test_drag_duration_beyond_an_hour(value: str) -> None:
    text = edit(DRAG_ROLL, "duration_s: 5.5", f"duration_s: {value}")
    message = error_of(text)
    where = f"hostile.yaml:{line_of(text, f'duration_s: {value}')}: plan[2].path.duration_s"
    assert message == f"{where}: must be at most 3600"


def test_roll_duration_per_face_beyond_an_hour() -> None:
    text = edit(ROLL, "duration_per_face_s: 4.0", "duration_per_face_s: 1e308")
    message = error_of(text)
    assert "plan[1].duration_per_face_s: must be at most 3600" in message


def test_roll_angle_beyond_twenty_faces() -> None:
    text = edit(ROLL, "faces: 1", "angle_rad: 1e9")
    message = error_of(text)
    where = f"hostile.yaml:{line_of(text, 'angle_rad')}: plan[1].angle_rad"
    assert message == f"{where}: must be at most 10π", message


def test_line_shorter_than_a_mocap_frame() -> None:
    text = edit(DRAG_ROLL, "duration_s: 5.5", "duration_s: 5e-324")
    message = error_of(text)
    assert message.startswith(f"hostile.yaml:{line_of(text, '5e-324')}: plan[2].path.duration_s: ")
    assert "shorter than one mocap frame (8.33 ms at 120 Hz)" in message


def test_waypoint_interval_shorter_than_a_mocap_frame() -> None:
    path = (
        "      type: line\n      end_m: [0.5, 0.0]\n      duration_s: 5.5\n      timing: min_jerk\n"
    )
    waypoints = (
        "      type: waypoints\n      points_m: [[0.0, 0.0], [0.01, 0.0]]\n"
        "      times_s: [0, 5e-324]\n"
    )
    text = edit(DRAG_ROLL, path, waypoints)
    message = error_of(text)
    assert message.startswith(f"hostile.yaml:{line_of(text, 'times_s')}: plan[2].path.times_s[1]: ")
    assert "after the time before it is shorter than one mocap frame" in message


def test_auto_target_far_away() -> None:
    auto = "  - action: auto\n    target_m: [1e6, 0.5]\n    duration_s: 10\n  - action: roll"
    text = edit(DRAG_ROLL, "  - action: roll", auto)
    message = error_of(text)
    assert message.startswith(f"hostile.yaml:{line_of(text, 'target_m')}: plan[3].target_m[0]: ")


def test_auto_target_outside_the_geofence_is_refused_before_rolling_there() -> None:
    auto = "  - action: auto\n    target_m: [50, 0.5]\n    duration_s: 10\n  - action: roll"
    text = edit(DRAG_ROLL, "  - action: roll", auto)
    message = error_of(text)
    assert message == (
        f"hostile.yaml:{line_of(text, 'target_m')}: plan[3].target_m: "
        "the target is outside the geofence"
    )


def test_auto_roll_of_too_many_faces() -> None:
    auto = "  - action: auto\n    target_m: [90, 0.5]\n    duration_s: 10\n  - action: roll"
    text = edit(DRAG_ROLL, "  - action: roll", auto)
    fence = "geofence: {min_m: [-100, -100, 0.0], max_m: [100, 100, 2.0]}"
    text = edit(text, "geofence: {min_m: [-2.0, -2.0, 0.0], max_m: [2.0, 2.0, 2.0]}", fence)
    message = error_of(text)
    assert message.startswith(f"hostile.yaml:{step_line(text, 3)}: plan[3]: rolls ")
    assert "faces to get there; a roll does at most 20" in message


def test_plan_longer_than_an_hour() -> None:
    holds = "".join("  - action: hold\n    duration_s: 1000\n" for _ in range(4))
    text = edit(HOVER, "  - action: land", holds + "  - action: land")
    message = error_of(text)
    assert message.startswith(f"hostile.yaml:{step_line(text, 7)}: plan[7]: the plan lasts ")
    assert "more than 60 minutes" in message


def test_long_drag_is_checked_quickly() -> None:
    text = edit(DRAG, "duration_s: 15.708", "duration_s: 3500")
    assert answer(text) is None


# --------------------------------------------------------------------------------------------
# the file itself


def test_file_larger_than_the_limit(check: Check) -> None:
    result = check(HOVER + "#" * MAX_FILE_BYTES + "\n")
    assert_error(result, None, "", f"is larger than {MAX_FILE_BYTES // 1024} KiB")


def test_fifo_is_refused_without_blocking(check: Check, tmp_path: Path) -> None:
    fifo = tmp_path / "mission.yaml"
    os.mkfifo(fifo)
    with time_limit():
        result = check(path=fifo)
    assert_error(result, None, "", "is not a regular file")


def test_file_name_with_a_newline_gives_one_line(check: Check) -> None:
    result = check(edit(HOVER, "length_m: 1.0", "length_m: -1.0"), name="two\nlines.yaml")
    assert result.code == 2
    assert result.err.count("\n") == 1, result.err
    assert result.err.startswith("error: " + result.file.replace("\n", "\\n") + ":")


def test_cli_on_a_fifo(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)
    result = run_catenary("check", str(fifo))
    assert (result.returncode, result.stdout) == (2, "")
    assert result.stderr == f"error: {fifo}: is not a regular file (a pipe, device or socket)\n"


def test_cli_on_an_alias_bomb(tmp_path: Path) -> None:
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(BOMB + HOVER, encoding="utf-8")
    result = run_catenary("check", str(bomb))
    assert (result.returncode, result.stdout) == (2, ""), result.stderr
    assert len(result.stderr.splitlines()) == 1, result.stderr
    assert result.stderr.startswith(f"error: {bomb}:1: a1[0]"), result.stderr
