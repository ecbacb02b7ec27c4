"""Files that are not YAML mappings, YAML syntax errors and YAML features: one located line."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from tests.groundstation.mission.support import (
    HOVER,
    Check,
    assert_error,
    edit,
    first_content_line,
    last_line,
    line_of,
)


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
