"""Whatever a value holds, the answer is a valid mission or one located line."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from groundstation.mission import MissionError, parse_mission
from tests.groundstation.mission.support import (
    HOVER,
    edit,
    last_line,
)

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
