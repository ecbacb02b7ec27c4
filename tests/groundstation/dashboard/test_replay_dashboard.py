"""Tests for groundstation.dashboard.replay's dashboard, without a browser: the timeline's
marks stay readable on a long log, a seek clears the trails at once, the page is titled with
the mission, and ← / → are kept off viser's camera.

The marks are tested on made-up phase changes; the rest on the flown semicircle drag of
``test_replay_model`` (slow), served by a real viser server, reading its handles and, for
the page's scripts, what a hand-made websocket client receives.
"""

from __future__ import annotations

import contextlib
import itertools
import threading
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from groundstation.dashboard.replay import (
    LABEL_GAP,
    MARK_GAP,
    ReplayDashboard,
    ReplayModel,
    ReplayTab,
    TimelineMark,
    slider_marks,
)
from groundstation.dashboard.server import start_server, stop_server
from groundstation.logs.reader import FlightLog
from tests.groundstation.dashboard.browser_support import free_port, wait_until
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
        dashboard = ReplayDashboard(server, ReplayModel(log))
        yield dashboard
        dashboard.close()
    finally:
        stop_server(server)


@contextlib.contextmanager
def _page(replay: ReplayDashboard) -> Iterator[tuple[RawClient, ReplayTab]]:
    """A page (a raw websocket) on the replay, and the tab the replay made for it."""
    before = {id(tab) for tab in replay.tabs()}
    client = RawClient(replay._server.get_port(), origin=None)
    try:
        client.send(CAMERA)
        wait_until(lambda: len(replay.tabs()) > len(before), 10.0, "the page's tab")
        yield client, next(tab for tab in replay.tabs() if id(tab) not in before)
    finally:
        client.close()


@pytest.mark.slow
def test_the_slider_shows_the_readable_marks(replay: ReplayDashboard) -> None:
    with _page(replay) as (_, tab):
        model = tab.model
        expected = slider_marks(model.marks, model.start_s, model.end_s)
        shown = tuple(
            (m.value, m.label) if m.label else m.value for m in tab._slider._impl.props._marks
        )
        assert shown == expected


@pytest.mark.slow
def test_each_page_plays_its_own_timeline(replay: ReplayDashboard) -> None:
    player = threading.Thread(target=replay.run, daemon=True)
    player.start()
    try:
        with _page(replay) as (first, first_tab):
            start_s = replay.model.start_s
            slider = first.find(
                lambda m: m.get("type") == "GuiSliderMessage" and m["props"]["label"] == "Time (s)",
                "the first page's slider",
            )["uuid"]
            first.send(
                {"type": "GuiUpdateMessage", "uuid": slider, "updates": {"value": start_s + 12.0}}
            )
            first.send(
                {
                    "type": "GuiUpdateMessage",
                    "uuid": first.button("Play"),
                    "updates": {"value": True},
                }
            )
            wait_until(
                lambda: first_tab.shown is not None and first_tab.shown.time_s > start_s + 12.2,
                10.0,
                "the first page to play on from its seek",
            )
            with _page(replay) as (_, second_tab):
                # The new page starts at the flight's start, paused, the other page playing on.
                assert second_tab.shown is not None
                assert second_tab.shown.time_s == pytest.approx(start_s, abs=0.01)
                assert not second_tab.playing
                seen = first_tab.shown.time_s
                wait_until(lambda: first_tab.shown.time_s > seen + 0.3, 10.0, "more play")
                assert second_tab.shown.time_s == pytest.approx(start_s, abs=0.01)
                assert first_tab.model.log is not second_tab.model.log
            wait_until(lambda: len(replay.tabs()) == 1, 10.0, "the closed page's tab to go")
            assert second_tab.model.log.closed
    finally:
        replay.stop()
        player.join(10.0)


@pytest.mark.slow
def test_a_seek_clears_the_trails_at_once(replay: ReplayDashboard) -> None:
    with _page(replay) as (_, tab):
        model = tab.model
        tab._show(model.seek(model.start_s + 12.0), jumped=True)
        for _ in range(29):  # 30 frames drawn: the trails were just redrawn, flying
            tab._show(model.advance(0.1))
        trails = ("cf1", "cf2", "box")
        assert all(len(tab.scene.trail_beads(name)) > 10 for name in trails)
        tab._request("seek", model.start_s + 1.0)
        assert tab._handle_requests()
        tab._show(model.frame(), jumped=True)
        # Only the bead the frame after the seek dropped, where that frame drew the thing.
        for name in trails:
            beads = tab.scene.trail_beads(name)
            assert len(beads) <= 1, f"{name}: a trail from before the seek is still drawn"
        np.testing.assert_allclose(tab.scene.trail_beads("cf1")[0], tab.scene.quads["cf1"].position)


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
