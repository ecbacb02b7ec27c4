"""Tests for groundstation.dashboard.pacing: the live dashboard draws a frame only once every
browser applied the last one, drops the reports in between, and tells each browser its age.

The pure pacer is tested on its own; the live dashboard against a real viser server with a
hand-made websocket client (``raw_client``) that answers the frame requests — or does not.
"""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest

from groundstation.dashboard.pacing import ACK_TIMEOUT_S, Applied, FramePacer, drawn_behind
from tests.groundstation.dashboard.browser_support import wait_until
from tests.groundstation.dashboard.raw_client import CAMERA, RawClient
from tests.groundstation.dashboard.test_live import Live, _report, live  # noqa: F401

# --- the pacer -------------------------------------------------------------------------------


def test_the_next_frame_waits_for_every_browser() -> None:
    pacer = FramePacer(timeout_s=1.0)
    assert pacer.ready(0.0), "nothing in flight"
    pacer.sent(1, {0, 1}, now=10.0, reported_at=9.9)
    assert not pacer.ready(10.1)
    assert pacer.answered(0, 1, now=10.2) == Applied(0, pytest.approx(0.3))
    assert not pacer.ready(10.2), "browser 1 has not applied it"
    assert pacer.answered(1, 1, now=10.5) == Applied(1, pytest.approx(0.6))
    assert pacer.ready(10.5)


def test_a_browser_that_does_not_answer_is_waited_for_only_so_long() -> None:
    pacer = FramePacer(timeout_s=1.0)
    pacer.sent(1, {0}, now=10.0, reported_at=10.0)
    assert not pacer.ready(10.99)
    assert pacer.ready(11.0)


def test_a_stale_or_repeated_answer_is_not_an_answer() -> None:
    pacer = FramePacer(timeout_s=1.0)
    pacer.sent(7, {0}, now=10.0, reported_at=10.0)
    assert pacer.answered(0, 6, now=10.1) is None, "an answer for an older frame"
    assert not pacer.ready(10.1)
    assert pacer.answered(3, 7, now=10.1) is None, "a browser the frame was not sent to"
    assert pacer.answered(0, 7, now=10.2) is not None
    assert pacer.answered(0, 7, now=10.3) is None, "answered twice"


def test_a_browser_that_leaves_owes_nothing() -> None:
    pacer = FramePacer(timeout_s=1.0)
    pacer.sent(1, {0, 1}, now=10.0, reported_at=10.0)
    pacer.answered(0, 1, now=10.1)
    pacer.gone(1)
    assert pacer.ready(10.1)


def test_the_age_in_words() -> None:
    assert drawn_behind(0.051) == "drawn 0.05 s behind the flight"


# --- the live dashboard ----------------------------------------------------------------------


class Browser:
    """A websocket client that applies what it gets at once, or never (``answers``)."""

    def __init__(self, port: int, answers: bool) -> None:
        self.client = RawClient(port, origin=None)
        self.client.send(CAMERA)  # viser makes a client's handle once it knows its camera
        self._answers = answers
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._answer, daemon=True)
        self._thread.start()

    def _answer(self) -> None:
        seen, stored = 0, None
        while not self._stop.wait(0.005):
            messages = list(self.client.messages)
            for message in messages[seen:]:
                kind = message.get("type")
                if kind == "LocalStorageSetItemMessage":
                    stored = message["value"]
                elif kind == "LocalStorageGetItemRequestMessage" and self._answers:
                    self.client.send(
                        {
                            "type": "LocalStorageGetItemResponseMessage",
                            "value": stored,
                            "error": None,
                            "request_uuid": message["request_uuid"],
                        }
                    )
            seen = len(messages)

    def markdowns(self) -> list[str]:
        return [
            str(m.get("updates", {}).get("_markdown", m.get("props", {}).get("_markdown", "")))
            for m in list(self.client.messages)
            if m.get("type") in ("GuiMarkdownMessage", "GuiUpdateMessage")
        ]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.client.close()


@pytest.fixture
def feeding(live: Live) -> Iterator[Any]:  # noqa: F811
    """Start the dashboard and publish a new tick report every 1/120 s of flight."""
    loop = asyncio.new_event_loop()
    stop = threading.Event()

    def feed() -> None:
        time_s = 5.0
        while not stop.wait(1.0 / 120.0):
            time_s += 1.0 / 120.0
            report = _report(time_s=time_s)
            for subscriber in live.station.tick_subscribers:
                subscriber(report)

    feeder = threading.Thread(target=feed, daemon=True)
    try:
        yield lambda: (live.dashboard.start(loop), feeder.start())
    finally:
        stop.set()
        if feeder.is_alive():
            feeder.join(2.0)
        live.dashboard.close()
        loop.close()


def _port(live: Live) -> int:  # noqa: F811
    return live.dashboard._server.get_port()


def test_a_browser_that_does_not_apply_frames_gets_one_a_timeout(
    live: Live,  # noqa: F811
    feeding: Any,
) -> None:
    browser = Browser(_port(live), answers=False)
    try:
        wait_until(lambda: len(live.dashboard._server.get_clients()) == 1, 10.0, "the client")
        feeding()
        wait_until(lambda: live.dashboard.frames_drawn >= 1, 10.0, "the first frame")
        started, first = time.monotonic(), live.dashboard.frames_drawn
        wait_until(lambda: time.monotonic() - started > 0.8 * ACK_TIMEOUT_S, 5.0, "a while")
        assert live.dashboard.frames_drawn - first <= 1, "frames queued for a browser that lags"
    finally:
        browser.close()


def test_a_browser_that_applies_frames_gets_fresh_ones_and_their_age(
    live: Live,  # noqa: F811
    feeding: Any,
) -> None:
    browser = Browser(_port(live), answers=True)
    try:
        wait_until(lambda: len(live.dashboard._server.get_clients()) == 1, 10.0, "the client")
        feeding()
        wait_until(lambda: live.dashboard.frames_drawn >= 10, 10.0, "ten frames")
        wait_until(lambda: live.dashboard.ages_s, 5.0, "an age")
        (age,) = live.dashboard.ages_s.values()
        assert 0.0 <= age < ACK_TIMEOUT_S
        wait_until(
            lambda: any("behind the flight" in text for text in browser.markdowns()),
            5.0,
            "the age shown to the browser",
        )
    finally:
        browser.close()
