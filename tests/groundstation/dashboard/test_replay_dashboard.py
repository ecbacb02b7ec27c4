"""Tests for groundstation.dashboard.replay's dashboard, without a browser: the timeline's
marks stay readable on a long log, a seek clears the trails at once, the page is titled with
the mission, and ← / → are kept off viser's camera.

The marks are tested on made-up phase changes; the rest on the flown semicircle drag of
``test_replay_model`` (slow), served by a real viser server, reading its handles and, for
the page's scripts, what a hand-made websocket client receives.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from typing import Any

import pytest

from groundstation.dashboard.replay import (
    LABEL_GAP,
    MARK_GAP,
    ReplayDashboard,
    ReplayModel,
    TimelineMark,
    slider_marks,
)
from groundstation.dashboard.server import start_server, stop_server
from groundstation.logs.reader import FlightLog
from tests.groundstation.dashboard.browser_support import free_port
from tests.groundstation.dashboard.raw_client import CAMERA, RawClient
from tests.groundstation.dashboard.test_replay_model import flown, log  # noqa: F401

# --- marks -----------------------------------------------------------------------------------


def _long_log_marks() -> list[TimelineMark]:
    """60 steps of 10 s, each with four phase changes 0.5 s apart (a 10-minute flight)."""
    return [
        TimelineMark(10.0 * step + 0.5 * phase, None if phase else str(step + 1))
        for step in range(60)
        for phase in range(4)
    ]


def _at(mark: Any, start_s: float, span_s: float) -> float:
    value = mark[0] if isinstance(mark, tuple) else mark
    return (value - start_s) / span_s


def test_on_a_long_log_step_numbers_do_not_crowd() -> None:
    marks = _long_log_marks()
    shown = slider_marks(marks, 0.0, 600.0)
    labelled = [_at(m, 0.0, 600.0) for m in shown if isinstance(m, tuple)]
    assert labelled, "some step numbers are shown"
    gaps = [b - a for a, b in itertools.pairwise(labelled)]
    assert min(gaps) >= LABEL_GAP - 1e-9
    assert shown[0] == (0.0, "1"), "the first step keeps its number"
    every = [_at(m, 0.0, 600.0) for m in shown]
    assert min(b - a for a, b in itertools.pairwise(every)) >= MARK_GAP - 1e-9


def test_on_a_short_log_every_mark_and_number_is_shown() -> None:
    marks = [TimelineMark(0.0, "1"), TimelineMark(3.0, None), TimelineMark(10.0, "2")]
    assert slider_marks(marks, 0.0, 20.0) == ((0.0, "1"), 3.0, (10.0, "2"))


# --- the dashboard ---------------------------------------------------------------------------


@pytest.fixture
def replay(log: FlightLog) -> Iterator[ReplayDashboard]:  # noqa: F811
    server = start_server("127.0.0.1", free_port())
    try:
        yield ReplayDashboard(server, ReplayModel(log))
    finally:
        stop_server(server)


@pytest.mark.slow
def test_the_slider_shows_the_readable_marks(replay: ReplayDashboard) -> None:
    model = replay.model
    expected = slider_marks(model.marks, model.start_s, model.end_s)
    shown = tuple(
        (m.value, m.label) if m.label else m.value for m in replay._slider._impl.props._marks
    )
    assert shown == expected


@pytest.mark.slow
def test_a_seek_clears_the_trails_at_once(replay: ReplayDashboard) -> None:
    model = replay.model
    replay._show(model.seek(model.start_s + 12.0), jumped=True)
    for _ in range(29):  # 30 frames drawn: the trails were just redrawn, flying
        replay._show(model.advance(0.1))
    assert all(handle.visible for handle in replay.scene.trails.values())
    replay._request("seek", model.start_s + 1.0)
    assert replay._handle_requests()
    replay._show(model.frame(), jumped=True)
    assert not any(handle.visible for handle in replay.scene.trails.values()), (
        "a trail from before the seek is still drawn"
    )


@pytest.mark.slow
def test_the_page_is_titled_with_the_mission_and_arrows_leave_the_camera(
    replay: ReplayDashboard,
) -> None:
    client = RawClient(replay._server.get_port(), origin=None)
    try:
        client.send(CAMERA)
        title = client.find(
            lambda m: m.get("type") == "RunJavascriptMessage" and "document.title" in m["source"],
            "the page's title",
        )
        assert "drag_semicircle · replay" in title["source"]
        client.find(
            lambda m: m.get("type") == "RunJavascriptMessage" and "ArrowLeft" in m["source"],
            "the arrow keys' script",
        )
    finally:
        client.close()
