"""The dashboard in a real browser: headless Chromium driven by Playwright.

Live: a simulated flight in real time, served by the live dashboard in this process; the test
clicks and presses keys in the page and checks what the station and the simulator did.
Replay: a recorded flight served by the replay dashboard; the test moves the timeline.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from playwright import sync_api

from groundstation.dashboard.replay import ReplayDashboard, ReplayModel
from groundstation.dashboard.server import start_server, stop_server
from groundstation.logs.reader import FlightLog
from groundstation.station import Outcome
from tests.flown import flown_log
from tests.groundstation.dashboard.browser_support import (
    CHROMIUM_FLAGS,
    VIEWPORT,
    LiveFlight,
    changed_pixels,
    chromium_path,
    free_port,
    wait_until,
)

pytestmark = pytest.mark.slow

PAGE_S = 30.0
"""The longest a page may take to load or answer (a hang guard, not a speed figure: software
WebGL beside a CPU hog on two cores answers a click in seconds)."""
ON_FLOOR_M = 0.05


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    executable = chromium_path()
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(
            executable_path=executable, headless=True, args=CHROMIUM_FLAGS
        )
        yield browser
        browser.close()


@pytest.fixture
def page(browser: Any) -> Iterator[Any]:
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    page.requests = []
    page.on("request", lambda request: page.requests.append(request.url))
    yield page
    context.close()


def _open(page: Any, url: str, text: str) -> None:
    """Load the dashboard and wait until its panel shows ``text``."""
    page.goto(url)
    page.get_by_text(text).first.wait_for(timeout=PAGE_S * 1000)
    _close_toasts(page)


def _press(button: Any) -> None:
    """Click a visible button with the mouse at its centre. Not Playwright's checked click:
    its "stable" test watches the element over animation frames, which a page drawing one or
    two frames a second in software WebGL takes ~10 s to pass even though nothing moves."""
    button.wait_for(state="visible", timeout=PAGE_S * 1000)
    button.click(force=True)


def _close_toasts(page: Any) -> None:
    """Close Chromium's 'software WebGL' notice so it does not cover the scene."""
    for button in page.locator(".mantine-Notification-closeButton").all():
        _press(button)
    page.wait_for_timeout(300)


def _settled_shot(page: Any) -> bytes:
    """The 3D view once it stops changing: a page drawing a frame or two a second on a loaded
    machine is still applying updates sent before the dashboard stopped."""
    deadline = time.monotonic() + PAGE_S
    shot = _scene_shot(page)
    while True:
        again = _scene_shot(page)
        if changed_pixels(shot, again) < 20:
            return again
        assert time.monotonic() < deadline, "the frozen scene still moves"
        shot = again


def _scene_shot(page: Any) -> bytes:
    """A screenshot of the 3D view only (left of the control panel)."""
    page.wait_for_timeout(700)  # let the client apply and draw the last updates
    return page.screenshot(clip={"x": 0, "y": 0, "width": 950, "height": VIEWPORT["height"]})


# --- live ------------------------------------------------------------------------------------


def test_page_loads_offline_shows_its_age_and_the_scene_holds_quads_box_and_cable(
    page: Any,
) -> None:
    flight = LiveFlight("hover", wait_for_start=True)
    try:
        _open(page, flight.url, "waiting")
        origin = f"http://127.0.0.1:{flight.port}/"
        external = [url for url in page.requests if not url.startswith((origin, "blob:", "data:"))]
        assert external == [], f"the page fetched from outside: {external}"
        # The page is told how far behind the flight it draws, and titled with the mission.
        page.get_by_text("behind the flight").first.wait_for(timeout=PAGE_S * 1000)
        page.wait_for_function("document.title === 'hover · live — catenary'")
        # Freeze the picture, then hide one object at a time: each must have been drawn.
        flight.dashboard.close()
        scene = flight.dashboard.scene
        baseline = _settled_shot(page)
        for name, handle in (
            ("cf1", scene.quads["cf1"]),
            ("cf2", scene.quads["cf2"]),
            ("box", scene.box),
            ("cable", scene.cable),
        ):
            handle.visible = False
            hidden = _scene_shot(page)
            handle.visible = True
            assert changed_pixels(baseline, hidden) > 30, f"{name} is not drawn in the browser"
    finally:
        flight.close()


def test_start_button_asks_in_the_page_then_takes_off(page: Any) -> None:
    flight = LiveFlight("hover", wait_for_start=True)
    try:
        _open(page, flight.url, "waiting")
        assert max(flight.heights()) < ON_FLOOR_M
        _press(page.get_by_role("button", name="Start"))
        page.get_by_text("Start the flight?").wait_for(timeout=PAGE_S * 1000)
        ticks = flight.ticks
        wait_until(lambda: flight.ticks > ticks + 60, PAGE_S, "half a second of ticks")
        assert flight.states == ["waiting"], "Start took off without confirmation"
        _press(page.get_by_role("button", name="Take off"))
        wait_until(lambda: min(flight.heights()) > 0.3, PAGE_S, "both quads to climb")
        assert flight.states[0] == "waiting"
        assert "taking_off" in flight.states
    finally:
        flight.close()


def test_the_page_without_the_token_is_view_only(page: Any) -> None:
    flight = LiveFlight("hover", wait_for_start=True)
    try:
        _open(page, flight.page, "View only")
        _press(page.get_by_role("button", name="Start"))
        page.get_by_text("this page has no operator token").first.wait_for(timeout=PAGE_S * 1000)
        assert page.get_by_text("Start the flight?").count() == 0
        page.mouse.click(400, 450)
        page.keyboard.press("Escape")
        ticks = flight.ticks
        wait_until(lambda: flight.ticks > ticks + 60, PAGE_S, "half a second of ticks")
        assert flight.states == ["waiting"] and flight.result is None
    finally:
        flight.close()


def test_land_button_lands_the_vehicles(page: Any) -> None:
    flight = LiveFlight("hover", wait_for_start=True)
    try:
        # Started once the page is up: on a loaded machine the page can take longer to open
        # than the whole hover flight.
        _open(page, flight.url, "waiting")
        flight.station.request_start()
        wait_until(lambda: min(flight.heights()) > 0.3, PAGE_S, "the take-off")
        _press(page.get_by_role("button", name="Land"))
        result = flight.join(PAGE_S)
        assert result.outcome is Outcome.INTERRUPTED
        assert "dashboard" in result.reason
        assert max(flight.heights()) < ON_FLOOR_M
        assert "hover" not in flight.states[-1]
    finally:
        flight.close()


def test_escape_key_is_the_emergency_stop(page: Any) -> None:
    flight = LiveFlight("hover", wait_for_start=True)
    try:
        # Started once the page is up: on a loaded machine the page can take longer to open
        # than the whole hover flight.
        _open(page, flight.url, "waiting")
        flight.station.request_start()
        wait_until(lambda: min(flight.heights()) > 0.3, PAGE_S, "the take-off")
        page.mouse.click(400, 450)  # focus the page, not a widget
        page.keyboard.press("Escape")
        result = flight.join(PAGE_S)
        assert result.outcome is Outcome.ABORTED
        assert "emergency stop" in result.reason
        statuses = flight.backend.fleet.status()
        assert not any(status.flying for status in statuses.values())
    finally:
        flight.close()


# --- replay ----------------------------------------------------------------------------------


def _camera(server: Any) -> tuple[float, ...]:
    """Where the page's camera is, as it last told the server."""
    (client,) = server.get_clients().values()
    return tuple(float(v) for v in (*client.camera.position, *client.camera.look_at))


def _hold(page: Any, key: str) -> None:
    """Hold ``key`` down while the page draws a few pictures (viser moves its camera while a
    camera key is held, a little each picture)."""
    page.keyboard.down(key)
    for _ in range(3):
        page.evaluate("() => new Promise((r) => requestAnimationFrame(() => r()))")
    page.keyboard.up(key)


@pytest.fixture(scope="module")
def hover_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # In a process of its own: Playwright's sync API keeps an event loop in this thread.
    return flown_log("hover", tmp_path_factory).path


def test_replay_slider_and_keys_move_the_scene(page: Any, hover_log: Path) -> None:
    port = free_port()
    server = start_server("127.0.0.1", port)
    with FlightLog(hover_log) as log:
        dashboard = ReplayDashboard(server, ReplayModel(log))
        player = threading.Thread(target=dashboard.run, daemon=True)
        player.start()
        try:
            _open(page, f"http://127.0.0.1:{port}/", "replay")
            model = dashboard.model
            wait_until(lambda: len(dashboard.tabs()) == 1, PAGE_S, "the page's tab")
            (tab,) = dashboard.tabs()
            wait_until(lambda: tab.shown is not None, PAGE_S, "the first frame")

            def shown_time() -> float:
                return tab.shown.time_s  # type: ignore[union-attr]

            assert shown_time() == pytest.approx(model.start_s, abs=0.02)
            start_heights = [float(q.position[2]) for q in tab.shown.quads.values()]
            before = _scene_shot(page)

            # Click the slider's track at 60 %: the replay jumps there, the quads are in the air.
            track = page.get_by_role("slider").first.locator("xpath=..")
            box = track.bounding_box()
            page.mouse.click(box["x"] + 0.6 * box["width"], box["y"] + box["height"] / 2)
            wanted = model.start_s + 0.6 * (model.end_s - model.start_s)
            span = model.end_s - model.start_s
            wait_until(lambda: abs(shown_time() - wanted) < 0.1 * span, PAGE_S, "the seek")
            page.wait_for_timeout(300)
            shown = tab.shown
            assert (
                min(float(q.position[2]) for q in shown.quads.values()) > max(start_heights) + 0.2
            )
            for name, quad in shown.quads.items():
                drawn = tab.scene.quads[name].position
                assert drawn == pytest.approx(tuple(quad.position), abs=1e-6)
            assert changed_pixels(before, _scene_shot(page)) > 100

            # Arrow keys step by 0.1 s and leave the camera alone; Space plays.
            page.wait_for_function("document.title === 'hover · replay — catenary'")
            page.mouse.click(400, 450)
            at = shown_time()
            camera = _camera(server)
            _hold(page, "ArrowRight")
            wait_until(lambda: abs(shown_time() - (at + 0.1)) < 0.011, PAGE_S, "a step forward")
            _hold(page, "ArrowLeft")
            wait_until(lambda: abs(shown_time() - at) < 0.011, PAGE_S, "a step back")
            assert _camera(server) == pytest.approx(camera), "an arrow key moved the camera"
            _hold(page, "KeyD")  # viser's own camera key: the check above can see a move
            wait_until(lambda: _camera(server) != pytest.approx(camera), PAGE_S, "a camera move")
            page.keyboard.press("Space")
            wait_until(lambda: tab.playing, PAGE_S, "play")
            page.wait_for_timeout(1500)
            page.keyboard.press("Space")
            wait_until(lambda: not tab.playing, PAGE_S, "pause")
            page.wait_for_timeout(200)
            assert 0.8 < shown_time() - at < 4.0
            # Nothing in a replay commands vehicles.
            for label in ("Land", "Start", "EMERGENCY STOP", "Hold"):
                assert page.get_by_role("button", name=label).count() == 0
        finally:
            dashboard.stop()
            player.join(5.0)
            stop_server(server)
