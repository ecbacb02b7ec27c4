"""Whatever a mission file holds, the answer is a valid mission or one located line, in time.

Two fuzzers: hypothesis draws any text for one value; a seeded generator mutates the shipped
missions (hostile values in every kind of field, deleted, doubled or re-indented lines,
truncations, stray YAML characters) and adds hostile snippets (alias bombs, deep nesting,
tags). Each case must be a valid mission or a one-line MissionError within the CPU-time bound
of :func:`~tests.groundstation.mission.support.answer` — never another exception, never a hang.
"""

from __future__ import annotations

import random
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from groundstation.mission import MissionError, parse_mission
from tests.groundstation.mission.support import (
    HOVER,
    SHIPPED,
    answer,
    edit,
    last_line,
)

# --------------------------------------------------------------------------------------------
# hypothesis: whatever a value holds, the answer is a valid mission or one located line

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
# seeded mutations of the shipped missions and hostile snippets

HOSTILE_VALUES = [
    "0", "-0.0", "-1", "5e-324", "1e-9", "1e6", "1e9", "1e308", "-1e308", "1e309", ".nan",
    "-.inf", "''", '"' + " " * 40_000 + 'x"', "[]", "{}", "[1, 2, 3]", "[1e308, 1e308]",
    "null", "true", "!!binary aGVsbG8=", "!!set {a}", "*undefined", "&a x", '"\\ud800"',
    "pi/0", "1e6*pi", "9" * 400, "0x10", "1_000", "2001-01-01", "'pi/2'", "π/2",
    "[" * 300 + "]" * 300, "{a: " * 100 + "1" + "}" * 100, "!!python/object:os.system x",
    '"\\x00"', "'a\tb'", "|\n  text", "180", "360", "1e6pi",
]  # fmt: skip
SNIPPETS = [
    "a0: &a0 [" + ", ".join(["x"] * 5000) + "]\na1: &a1 [" + ", ".join(["*a0"] * 5000) + "]\n",
    "l0: &l0 [lol]\n"
    + "".join(f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]\n" for i in range(1, 10)),
    "c0: &c0 x\n" + "".join(f"c{i}: &c{i} [*c{i - 1}]\n" for i in range(1, 300)),
    "m0: &m0 {}\n" + "".join(f"m{i}: &m{i} {{<<: [*m{i - 1}, *m{i - 1}]}}\n" for i in range(1, 40)),
    "".join("  " * i + f"k{i}:\n" for i in range(3000)),
    "".join(f"k{i}: 1\n" for i in range(25_000)),
    "loop: &loop {self: *loop}\n",
    "n0: &n0 {}\n" + "".join(f"n{i}: &n{i} {{<<: *n{i - 1}}}\n" for i in range(1, 2000)),
    "<<: {version: 1, name: merged}\n",
    "%YAML 1.1\n---\n",
    "--- !!omap\n",
    "x: !!timestamp 2001-12-14t21:59:43.10-05:00\n",
]
_VALUE_LINE = re.compile(r"^(\s*(?:- )?[A-Za-z_]+: )(\S.*)$")
_STRAY = "[]{}:&*!|>'\"#%@`\t-?,\\"


def _mutations() -> list[tuple[str, str]]:
    """(id, text) of every mutation: each shipped value line gets two hostile values."""
    rng = random.Random(20261217)
    cases: list[tuple[str, str]] = []
    for path in SHIPPED:
        name = path.stem
        text = path.read_text(encoding="utf-8")
        lines = text.splitlines(keepends=True)
        value_lines = [i for i, line in enumerate(lines) if _VALUE_LINE.match(line.rstrip("\n"))]
        for i in value_lines:
            for k, value in enumerate(rng.sample(HOSTILE_VALUES, 2)):
                match = _VALUE_LINE.match(lines[i].rstrip("\n"))
                assert match is not None
                new = match[1] + value.replace("\n", "\n" + " " * len(match[1])) + "\n"
                cases.append((f"{name}-L{i + 1}-v{k}", "".join([*lines[:i], new, *lines[i + 1 :]])))
        for k in range(8):
            i = rng.randrange(len(lines))
            cases.append((f"{name}-del{k}-L{i + 1}", "".join(lines[:i] + lines[i + 1 :])))
            j = rng.randrange(len(lines))
            cases.append((f"{name}-dup{k}-L{j + 1}", "".join(lines[: j + 1] + lines[j:])))
            m = rng.randrange(len(lines))
            shifted = ("  " + lines[m]) if k % 2 else lines[m][2:]
            reindented = "".join([*lines[:m], shifted, *lines[m + 1 :]])
            cases.append((f"{name}-indent{k}-L{m + 1}", reindented))
            cut = rng.randrange(len(text))
            cases.append((f"{name}-cut{k}-{cut}", text[:cut]))
            at = rng.randrange(len(text))
            stray = text[:at] + rng.choice(_STRAY) + text[at + 1 :]
            cases.append((f"{name}-char{k}-{at}", stray))
        for k, snippet in enumerate(SNIPPETS):
            cases.append((f"{name}-snippet{k}", snippet + text))
    return cases


MUTATIONS = _mutations()


def test_the_fuzzer_covers_a_few_hundred_cases() -> None:
    assert len(MUTATIONS) >= 300, len(MUTATIONS)
    assert len({case_id for case_id, _ in MUTATIONS}) == len(MUTATIONS)


@pytest.mark.parametrize("text", [text for _, text in MUTATIONS], ids=[i for i, _ in MUTATIONS])
def test_mutated_mission_is_valid_or_one_located_line(text: str) -> None:
    error = answer(text, "fuzz.yaml")
    if error is not None:
        line = error.finding.line
        assert line is None or 1 <= line <= max(last_line(text), 1), str(error)
