"""Tests for mission files and `catenary check`.

Every shipped mission must pass; every malformed file must exit 2 with one line
``error: FILE:LINE: field.path: what is wrong`` and never a traceback; missions that can be
flown but will not work as written must pass with ``warning:`` lines. Malformed files are made
by editing a shipped mission's text (or from small inline YAML), and every expected line number
is derived from the text that was written, never typed in.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from groundstation.cli import main
from groundstation.mission import LoadedMission, MissionError, load_mission, parse_mission
from groundstation.mission.plan import build_plan, contact_geometry
from groundstation.mission.schema import DragStep, RollStep
from groundstation.mission.semantics import physics_warnings

ROOT = Path(__file__).resolve().parents[2]
MISSIONS = ROOT / "missions"
SHIPPED = sorted([*MISSIONS.glob("*.yaml"), *MISSIONS.glob("*.yml")])


# --------------------------------------------------------------------------------------------
# helpers


def mission_text(name: str) -> str:
    """The text of a shipped mission."""
    return (MISSIONS / f"{name}.yaml").read_text(encoding="utf-8")


def edit(text: str, old: str, new: str) -> str:
    """``text`` with its one occurrence of ``old`` replaced by ``new``."""
    assert text.count(old) == 1, f"{old!r} occurs {text.count(old)} times"
    return text.replace(old, new)


def line_of(text: str, needle: str, after: int = 0) -> int:
    """1-based number of the first line below line ``after`` that contains ``needle``."""
    for number, line in enumerate(text.splitlines(), start=1):
        if number > after and needle in line:
            return number
    raise AssertionError(f"{needle!r} not found below line {after}")


def step_line(text: str, index: int) -> int:
    """Line of the ``- action:`` that opens plan step ``index``."""
    line = line_of(text, "plan:")
    for _ in range(index + 1):
        line = line_of(text, "- action:", after=line)
    return line


def first_content_line(text: str) -> int:
    """Line of the first thing that is neither blank nor a comment."""
    for number, line in enumerate(text.splitlines(), start=1):
        if line.strip() and not line.lstrip().startswith("#"):
            return number
    raise AssertionError("no content")


def last_line(text: str) -> int:
    """Number of the file's last line."""
    return len(text.splitlines())


@dataclass(frozen=True)
class Result:
    """What `catenary check` did with one file."""

    code: int
    out: str
    err: str
    file: str


Check = Callable[..., Result]


@pytest.fixture
def check(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> Check:
    """Write a mission (text or bytes) and run ``catenary check`` on it in-process."""

    def run(content: str | bytes | None = None, *, name: str = "mission.yaml", path=None):
        target = Path(path) if path is not None else tmp_path / name
        if isinstance(content, bytes):
            target.write_bytes(content)
        elif content is not None:
            target.write_bytes(content.encode("utf-8"))
        capsys.readouterr()
        code = main(["check", str(target)])
        captured = capsys.readouterr()
        return Result(code, captured.out, captured.err, str(target))

    return run


def assert_error(result: Result, line: int | None, path: str, *fragments: str) -> str:
    """Exit 2, nothing on stdout, and exactly ``error: FILE:LINE: path: …`` on stderr."""
    assert result.code == 2, (result.code, result.out, result.err)
    assert result.out == ""
    assert result.err.endswith("\n"), repr(result.err)
    lines = result.err.splitlines()
    assert len(lines) == 1, f"stderr is not one line: {result.err!r}"
    where = result.file if line is None else f"{result.file}:{line}"
    prefix = f"error: {where}: {path}: " if path else f"error: {where}: "
    assert lines[0].startswith(prefix), f"\n  got      {lines[0]!r}\n  expected {prefix!r}…"
    message = lines[0][len(prefix) :]
    assert message.strip(), "the error says nothing"
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"
    return message


def assert_warnings(result: Result, *expected: tuple[int, str, str]) -> None:
    """Exit 0 with exactly the expected ``warning: FILE:LINE: path: …`` lines, then ``ok:``."""
    assert result.code == 0, result.err
    assert result.err == ""
    lines = result.out.splitlines()
    warnings = [line for line in lines if line.startswith("warning:")]
    assert len(warnings) == len(expected), warnings
    for warning, (line, path, fragment) in zip(warnings, expected, strict=True):
        prefix = f"warning: {result.file}:{line}: {path}: "
        assert warning.startswith(prefix), f"\n  got      {warning!r}\n  expected {prefix!r}…"
        assert fragment in warning[len(prefix) :], warning
    count = f"{len(expected)} warning" + ("" if len(expected) == 1 else "s")
    assert lines[-1] == f"ok: {result.file} is valid ({count})"


def loaded(text: str) -> LoadedMission:
    """Parse mission text that must be valid."""
    return parse_mission(text, "test.yaml")


# --------------------------------------------------------------------------------------------
# the shipped missions


def test_the_shipped_missions_are_there() -> None:
    names = {path.stem for path in SHIPPED}
    assert {"hover", "drag_semicircle", "drag_then_roll", "roll"} <= names


@pytest.mark.parametrize("path", SHIPPED, ids=[path.stem for path in SHIPPED])
def test_every_shipped_mission_passes_check(check: Check, path: Path) -> None:
    result = check(path=path)
    assert result.code == 0, result.err
    assert result.err == ""
    lines = result.out.splitlines()
    assert not [line for line in lines if line.startswith("warning:")]
    assert lines[-1] == f"ok: {path} is valid (0 warnings)"
    mission = load_mission(path).mission
    assert lines[0].startswith(mission.name)
    assert any(line.startswith("plan: ") for line in lines)
    assert mission.name == path.stem
    assert mission.plan[0].action == "takeoff"
    assert mission.plan[-1].action == "land"


@pytest.mark.parametrize("path", SHIPPED, ids=[path.stem for path in SHIPPED])
def test_every_shipped_mission_has_no_physics_warnings(path: Path) -> None:
    assert physics_warnings(load_mission(path)) == []


CLI_MISSIONS = ["hover"]  # a few cases only: each process costs about a second


@pytest.fixture(scope="module")
def cli_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, int, str, str]]:
    """The real command line, as a user runs it, on a few files (in parallel: it is slow)."""
    folder = tmp_path_factory.mktemp("cli")
    bad = folder / "bad.yaml"
    bad.write_text(edit(mission_text("hover"), "length_m: 1.0", "length_m: long"))
    targets = {name: MISSIONS / f"{name}.yaml" for name in CLI_MISSIONS}
    targets |= {"bad": bad, "absent": folder / "absent.yaml"}
    env = {**os.environ, "PYTHONIOENCODING": "utf-8"}
    processes = {
        key: (
            path,
            subprocess.Popen(
                [sys.executable, "-m", "groundstation.cli", "check", str(path)],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                cwd=ROOT,
                env=env,
                encoding="utf-8",
            ),
        )
        for key, path in targets.items()
    }
    runs = {}
    for key, (path, process) in processes.items():
        out, err = process.communicate(timeout=120)
        runs[key] = (path, process.returncode, out, err)
    return runs


@pytest.mark.parametrize("name", CLI_MISSIONS)
def test_cli_process_passes_a_shipped_mission(cli_runs, name: str) -> None:
    path, code, out, err = cli_runs[name]
    assert (code, err) == (0, "")
    assert out.splitlines()[-1] == f"ok: {path} is valid (0 warnings)"
    assert "warning:" not in out


def test_cli_process_rejects_a_malformed_mission_in_one_line(cli_runs) -> None:
    path, code, out, err = cli_runs["bad"]
    text = path.read_text()
    assert (code, out) == (2, "")
    line = line_of(text, "length_m: long")
    assert err == f"error: {path}:{line}: cable.length_m: input should be a valid number\n"


def test_cli_process_rejects_a_missing_file_in_one_line(cli_runs) -> None:
    path, code, out, err = cli_runs["absent"]
    assert (code, out) == (2, "")
    assert err == f"error: {path}: no such file\n"


# --------------------------------------------------------------------------------------------
# files that are not YAML mappings at all

HOVER = mission_text("hover")
DRAG = mission_text("drag_semicircle")
DRAG_ROLL = mission_text("drag_then_roll")
ROLL = mission_text("roll")


def test_missing_file(check: Check, tmp_path: Path) -> None:
    result = check(path=tmp_path / "nowhere.yaml")
    assert_error(result, None, "", "no such file")
    assert result.err == f"error: {result.file}: no such file\n"


def test_directory(check: Check, tmp_path: Path) -> None:
    result = check(path=tmp_path)
    assert result.err == f"error: {tmp_path}: is a directory, not a mission file\n"
    assert_error(result, None, "", "directory")


def test_non_utf8_bytes(check: Check) -> None:
    result = check(HOVER.encode("utf-8").replace(b"name: hover", b"name: hov\xff\xfeer"))
    assert_error(result, None, "", "not UTF-8")
    assert result.err == f"error: {result.file}: is not UTF-8 text\n"


@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n", "---\n"])
def test_empty_file(check: Check, text: str) -> None:
    result = check(text)
    assert result.err == f"error: {result.file}: the file is empty\n"
    assert_error(result, None, "", "empty")


@pytest.mark.parametrize(
    "text",
    ["- version: 1\n- name: x\n", "# a list\n\n- 1\n- 2\n", "just words\n", "# n\n42\n", "[]\n"],
    ids=["list", "list-after-comment", "scalar", "number", "empty-list"],
)
def test_top_level_must_be_a_mapping(check: Check, text: str) -> None:
    result = check(text)
    assert_error(result, first_content_line(text), "", "must be a mapping")


# --------------------------------------------------------------------------------------------
# YAML syntax


def test_yaml_bad_indentation_over_indented(check: Check) -> None:
    text = edit(HOVER, "  driver: sim\n", "  driver: sim\n   extra: 1\n")
    result = check(text)
    message = assert_error(result, line_of(text, "   extra: 1"), "", "YAML syntax error")
    assert message.startswith("YAML syntax error: ")


def test_yaml_bad_indentation_under_indented(check: Check) -> None:
    text = edit(HOVER, "  vehicles:\n", " vehicles:\n")
    result = check(text)
    assert_error(result, line_of(text, " vehicles:"), "", "YAML syntax error")


def test_yaml_tab_indentation(check: Check) -> None:
    text = edit(HOVER, "  driver: sim", "\tdriver: sim")
    result = check(text)
    assert_error(result, line_of(text, "\tdriver"), "", "YAML syntax error", "\\t")


def test_yaml_unclosed_bracket_points_at_the_bracket(check: Check) -> None:
    # The user must fix the line with the '['; the next line is only where YAML noticed.
    text = edit(HOVER, "[-0.3, 0.0, 0.0]", "[-0.3, 0.0, 0.0")
    result = check(text)
    assert_error(result, line_of(text, "[-0.3, 0.0, 0.0"), "", "YAML syntax error")


def test_yaml_unclosed_bracket_at_end_of_file_stays_inside_the_file(check: Check) -> None:
    text = HOVER.rstrip("\n")
    text = text[: text.rindex("3.0")] + "[3.0\n"
    result = check(text)
    assert_error(result, last_line(text), "", "YAML syntax error")


def test_yaml_unclosed_quote_points_at_the_quote(check: Check) -> None:
    # No double quote follows in hover.yaml, so the string runs on to the end of the file.
    text = edit(HOVER, "name: hover\n", 'name: "hover\n')
    result = check(text)
    assert_error(result, line_of(text, 'name: "hover'), "", "YAML syntax error")


def test_yaml_undefined_alias(check: Check) -> None:
    text = edit(HOVER, "length_m: 1.0", "length_m: *nothing")
    result = check(text)
    assert_error(result, line_of(text, "*nothing"), "", "YAML syntax error", "nothing")


def test_yaml_two_documents(check: Check) -> None:
    text = HOVER + "---\nversion: 1\n"
    result = check(text)
    assert_error(result, line_of(text, "---"), "", "YAML syntax error")


def test_duplicate_key_top_level(check: Check) -> None:
    text = edit(HOVER, "name: hover\n", "name: hover\nname: again\n")
    result = check(text)
    assert_error(result, line_of(text, "name: again"), "name", "duplicate key")


def test_duplicate_key_nested(check: Check) -> None:
    text = edit(HOVER, "  length_m: 1.0\n", "  length_m: 1.0\n  length_m: 2.0\n")
    result = check(text)
    assert_error(result, line_of(text, "length_m: 2.0"), "cable.length_m", "duplicate key")


def test_non_string_key_top_level(check: Check) -> None:
    text = edit(HOVER, "name: hover\n", "name: hover\n1: one\n")
    result = check(text)
    assert_error(result, line_of(text, "1: one"), "", "key 1 must be a string")


def test_non_string_key_nested(check: Check) -> None:
    text = edit(HOVER, "  length_m: 1.0\n", "  length_m: 1.0\n  2.5: x\n")
    result = check(text)
    assert_error(result, line_of(text, "2.5: x"), "cable", "key 2.5 must be a string")


def test_crlf_line_endings_keep_line_numbers(check: Check) -> None:
    good = check(HOVER.replace("\n", "\r\n"), name="good.yaml")
    assert good.code == 0, good.err
    text = edit(HOVER, "length_m: 1.0", "length_m: -1.0")
    result = check(text.replace("\n", "\r\n"))
    assert_error(result, line_of(text, "length_m: -1.0"), "cable.length_m", "greater than 0")


def test_utf8_byte_order_mark_is_accepted(check: Check) -> None:
    result = check("\ufeff" + HOVER)
    assert result.code == 0, result.err


# --------------------------------------------------------------------------------------------
# YAML features that must still give one located line, never a traceback


def test_recursive_alias(check: Check) -> None:
    text = edit(HOVER, "  length_m: 1.0\n", "  length_m: &loop [*loop]\n")
    result = check(text)
    assert_error(result, line_of(text, "&loop"), "cable.length_m[0]", "refers to itself")


def test_deeply_nested_flow(check: Check) -> None:
    depth = sys.getrecursionlimit()  # deeper than Python's stack
    text = edit(HOVER, "length_m: 1.0", "length_m: " + "[" * depth + "]" * depth)
    result = check(text)
    assert_error(result, line_of(text, "length_m: [["), "")


@pytest.mark.parametrize(
    "value",
    ["!custom 3", "!!python/object:os.system x", "!!float abc", "!!int 1.5", "!!binary 'xx'"],
    ids=["unknown-tag", "python-tag", "bad-float-tag", "bad-int-tag", "bad-binary"],
)
def test_yaml_tags(check: Check, value: str) -> None:
    text = edit(HOVER, "length_m: 1.0", f"length_m: {value}")
    result = check(text)
    assert_error(result, line_of(text, value), "cable.length_m")


def test_yaml_merge_key(check: Check) -> None:
    text = edit(HOVER, "  length_m: 1.0\n", "  <<: {length_m: 1.0}\n")
    result = check(text)
    # Either the merge works (and the mission is valid) or it is a located error.
    if result.code != 0:
        assert_error(result, line_of(text, "<<:"), "cable")


@pytest.mark.parametrize("char", ["\x00", "\x07", "\x1b"], ids=["nul", "bell", "escape"])
def test_control_character(check: Check, char: str) -> None:
    text = edit(HOVER, "name: hover", f"name: hov{char}er")
    result = check(text)
    assert_error(result, line_of(text, "name: hov"), "", "YAML")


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
        "greater than 0",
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
        HOVER, "rate_hz: 120", "rate_hz: 0", "mocap.rate_hz", "greater than 0", id="zero-rate"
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


# --------------------------------------------------------------------------------------------
# impossible geometry and cross-section errors


def test_vehicles_farther_apart_than_the_cable(check: Check) -> None:
    text = edit(HOVER, "initial_position_m: [0.3, 0.0, 0.0]", "initial_position_m: [1.3, 0, 0]")
    result = check(text)
    assert_error(result, line_of(text, "  vehicles:"), "fleet.vehicles", "1.60 m apart", "1 m")


def test_vehicle_starting_outside_the_geofence(check: Check) -> None:
    text = edit(HOVER, "initial_position_m: [0.3, 0.0, 0.0]", "initial_position_m: [0.3, 0, -1]")
    result = check(text)
    assert_error(
        result,
        line_of(text, "[0.3, 0, -1]"),
        "fleet.vehicles[1].initial_position_m",
        "outside the geofence",
    )


@pytest.mark.parametrize("span", ["1.0", "1.2"])
def test_move_span_not_shorter_than_the_cable(check: Check, span: str) -> None:
    text = edit(HOVER, "span_m: 0.8", f"span_m: {span}")
    result = check(text)
    assert_error(result, line_of(text, f"span_m: {span}"), "plan[1].span_m", "1 m cable")


def test_contact_above_the_box(check: Check) -> None:
    text = edit(ROLL, "height_m: 0.12", "height_m: 0.2")
    result = check(text)
    assert_error(
        result, line_of(text, "height_m: 0.2"), "plan[1].contact.height_m", "above the box"
    )


def test_auto_contact_above_the_box(check: Check) -> None:
    text = edit(
        ROLL, "  - action: roll\n    faces: 1\n", "  - action: auto\n    target_m: [1, 0.5]\n"
    )
    text = edit(
        text,
        "    heading_rad: 0.0\n    duration_per_face_s: 4.0\n    contact:\n",
        "    duration_s: 4.0\n    roll_contact:\n",
    )
    text = edit(text, "height_m: 0.12", "height_m: 0.3")
    result = check(text)
    assert_error(
        result, line_of(text, "height_m: 0.3"), "plan[1].roll_contact.height_m", "above the box"
    )


def test_legs_longer_than_the_cable_allows(check: Check) -> None:
    text = edit(ROLL, "      height_m: 0.12\n", "      height_m: 0.12\n      leg_length_m: 0.5\n")
    result = check(text)
    longest = (1.0 - 0.155) / 2
    assert_error(
        result,
        line_of(text, "leg_length_m:"),
        "plan[1].contact.leg_length_m",
        "more cable than there is",
        f"{longest:.3f}",
    )


def test_drag_path_leaving_the_geofence(check: Check) -> None:
    text = edit(DRAG_ROLL, "end_m: [0.5, 0.0]", "end_m: [2.5, 0.0]")
    result = check(text)
    assert_error(result, step_line(text, 2), "plan[2]", "leaves the geofence")


def test_arc_leaving_the_geofence(check: Check) -> None:
    text = edit(DRAG, "max_m: [2.5, 2.5, 2.0]", "max_m: [0.5, 2.5, 2.0]")
    result = check(text)
    assert_error(result, step_line(text, 1), "plan[1]", "leaves the geofence")


def test_lowest_point_below_the_floor(check: Check) -> None:
    text = edit(HOVER, "[0.0, 0.0, 0.35]", "[0.0, 0.0, -0.1]")
    result = check(text)
    assert_error(result, line_of(text, "-0.1]"), "plan[1].lowest_point_m", "below the floor")


def test_take_off_above_the_geofence(check: Check) -> None:
    text = edit(HOVER, "height_m: 0.6", "height_m: 2.5")
    result = check(text)
    assert_error(result, line_of(text, "height_m: 2.5"), "plan[0].height_m", "geofence")


def test_plan_step_before_take_off(check: Check) -> None:
    text = edit(HOVER, "plan:\n", "plan:\n  - action: hold\n    duration_s: 1.0\n")
    result = check(text)
    assert_error(result, step_line(text, 0), "plan[0].action", "'hold' before any take-off")


def test_plan_step_after_landing(check: Check) -> None:
    text = HOVER + "  - action: hold\n    duration_s: 1.0\n"
    result = check(text)
    assert_error(result, step_line(text, 5), "plan[5].action", "'hold' before any take-off")


def test_take_off_while_flying(check: Check) -> None:
    text = edit(
        HOVER, "  - action: hold\n", "  - action: takeoff\n    height_m: 0.5\n  - action: hold\n"
    )
    result = check(text)
    assert_error(result, step_line(text, 3), "plan[3].action", "take-off while already flying")


def test_take_off_again_after_landing_is_fine(check: Check) -> None:
    text = HOVER + "  - action: takeoff\n    height_m: 0.5\n  - action: land\n"
    assert check(text).code == 0


def test_crazyflie_driver_without_uri(check: Check) -> None:
    text = edit(HOVER, "driver: sim", "driver: crazyflie")
    text = edit(edit(text, "      uri: sim://cf1\n", ""), "      uri: sim://cf2\n", "")
    result = check(text)
    assert_error(
        result, line_of(text, "- name: cf1"), "fleet.vehicles[0]", "cf1 needs a uri", "crazyflie"
    )


def test_crazyflie_driver_with_a_sim_uri(check: Check) -> None:
    text = edit(HOVER, "driver: sim", "driver: crazyflie")
    result = check(text)
    assert_error(
        result,
        line_of(text, "uri: sim://cf1"),
        "fleet.vehicles[0].uri",
        "'sim://cf1' is not a crazyflie uri",
        "radio://",
    )


@pytest.mark.parametrize(
    ("driver", "uri"),
    [("sim", "radio://0/80/2M"), ("mavlink", "sim://cf2"), ("crazyflie", "http://cf")],
)
def test_uri_scheme_must_match_the_driver(check: Check, driver: str, uri: str) -> None:
    text = edit(HOVER, "driver: sim", f"driver: {driver}")
    good = {"sim": "sim://cf1", "mavlink": "udp:127.0.0.1:14550", "crazyflie": "radio://0/80/2M"}
    text = edit(text, "uri: sim://cf1", f"uri: {good[driver]}")
    text = edit(text, "uri: sim://cf2", f"uri: {uri}")
    result = check(text)
    assert_error(
        result, line_of(text, f"uri: {uri}"), "fleet.vehicles[1].uri", f"not a {driver} uri"
    )


def test_crazyflie_driver_with_radio_uris_passes(check: Check) -> None:
    text = edit(HOVER, "driver: sim", "driver: crazyflie")
    text = edit(text, "uri: sim://cf1", "uri: radio://0/80/2M/E7E7E7E701")
    text = edit(text, "uri: sim://cf2", "uri: radio://0/80/2M/E7E7E7E702")
    assert check(text).code == 0


@pytest.mark.parametrize("kind", ["optitrack", "vicon", "qualisys", "vrpn"])
def test_real_mocap_without_host(check: Check, kind: str) -> None:
    text = edit(HOVER, "kind: sim", f"kind: {kind}")
    result = check(text)
    assert_error(result, line_of(text, "mocap:"), "mocap", f"mocap kind '{kind}' needs a host")


def test_real_mocap_with_host_passes() -> None:
    text = edit(HOVER, "kind: sim", "kind: vicon\n  host: 192.168.1.10")
    mocap = loaded(text).mission.mocap
    assert (mocap.kind, mocap.host) == ("vicon", "192.168.1.10")


def test_mocap_bodies_sharing_a_name(check: Check) -> None:
    text = edit(HOVER, "rate_hz: 120", "rate_hz: 120\n  bodies: {cf1: a, cf2: a, box: b}")
    result = check(text)
    assert_error(result, line_of(text, "bodies:"), "mocap.bodies", "share")


def test_mocap_bodies_missing_one(check: Check) -> None:
    text = edit(HOVER, "rate_hz: 120", "rate_hz: 120\n  bodies: {cf1: a, cf2: b}")
    result = check(text)
    assert_error(result, line_of(text, "bodies:"), "mocap.bodies", "missing: box")


@pytest.mark.parametrize(
    "fence",
    [
        "{min_m: [-2.0, 2.0, 0.0], max_m: [2.0, 2.0, 2.0]}",
        "{min_m: [-2.0, -2.0, 0.0], max_m: [2.0, 2.0, -1.0]}",
        "{min_m: [3.0, -2.0, 0.0], max_m: [2.0, 2.0, 2.0]}",
    ],
    ids=["equal-y", "inverted-z", "inverted-x"],
)
def test_geofence_min_not_below_max(check: Check, fence: str) -> None:
    text = edit(HOVER, "{min_m: [-2.0, -2.0, 0.0], max_m: [2.0, 2.0, 2.0]}", fence)
    result = check(text)
    assert_error(result, line_of(text, "geofence:"), "safety.geofence", "min_m must be below")


@pytest.mark.parametrize(
    ("low", "high"), [("[2.5, -1.0]", "[2.0, 1.0]"), ("[0.55, 1.0]", "[2.0, 1.0]")]
)
def test_zone_min_not_below_max(check: Check, low: str, high: str) -> None:
    text = edit(edit(DRAG_ROLL, "[0.55, -1.0]", low), "max_m: [2.0, 1.0]", f"max_m: {high}")
    result = check(text)
    assert_error(result, line_of(text, "- name: rough"), "surface.zones[0]", "zone min_m")


def test_min_altitude_above_the_ceiling(check: Check) -> None:
    text = edit(HOVER, "min_altitude_m: 0.15", "min_altitude_m: 2.5")
    result = check(text)
    assert_error(result, line_of(text, "safety:"), "safety", "min_altitude_m")


def test_waypoints_need_one_time_per_point(check: Check) -> None:
    path = (
        "      type: line\n      end_m: [0.5, 0.0]\n      duration_s: 5.5\n      timing: min_jerk\n"
    )
    waypoints = (
        "      type: waypoints\n      points_m: [[0, 0], [0.25, 0.1], [0.5, 0]]\n"
        "      times_s: [0, 2]\n"
    )
    text = edit(DRAG_ROLL, path, waypoints)
    result = check(text)
    assert_error(result, line_of(text, "    path:"), "plan[2].path", "one time per point")


def test_cable_too_heavy_to_lift(check: Check) -> None:
    # 1 kg of cable outweighs what the two quads can carry: unflyable, never a traceback.
    text = edit(DRAG_ROLL, "linear_density_kg_m: 0.01", "linear_density_kg_m: 1.0")
    result = check(text)
    assert_error(result, line_of(text, "linear_density_kg_m:"), "cable.linear_density_kg_m")


# --------------------------------------------------------------------------------------------
# the first error in the file is the one reported


def test_first_error_in_file_order_wins(check: Check) -> None:
    text = edit(HOVER, "rate_hz: 120", "rate_hz: -1")
    text = edit(text, "mass_kg: 0.08", "mass_kg: -1")
    result = check(text)
    assert_error(result, line_of(text, "rate_hz: -1"), "mocap.rate_hz", "greater than 0")


# --------------------------------------------------------------------------------------------
# fuzz: whatever a value holds, the answer is a valid mission or one located line

SCALARS = st.text(
    alphabet=st.characters(blacklist_categories=("Cc", "Cs", "Zl", "Zp"), blacklist_characters="!"),
    max_size=16,
)


@settings(max_examples=80, deadline=None)
@given(value=SCALARS)
def test_any_value_is_a_mission_or_one_located_error(value: str) -> None:
    text = edit(HOVER, "length_m: 1.0", f"length_m: {value}")
    try:
        parse_mission(text, "fuzz.yaml")
    except MissionError as exc:
        message = str(exc)
        assert message.startswith("fuzz.yaml"), message
        assert len(message.splitlines()) == 1, message
        assert exc.finding.line is None or 1 <= exc.finding.line <= last_line(text), message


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
