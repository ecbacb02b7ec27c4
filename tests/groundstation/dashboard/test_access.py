"""Tests for groundstation.dashboard.access: who may connect, who commands, what passes.

Pure functions, no server: origins against a bound address and port, the token in a
websocket path, the operator's URL, and client messages checked against stand-in controls
(real viser handles are made on a server in test_guard).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest
import viser

from groundstation.dashboard import viser_guard
from groundstation.dashboard.access import (
    VIEW_ONLY,
    check_message,
    is_operator,
    new_token,
    operator_url,
    origin_allowed,
    token_of,
)
from groundstation.dashboard.server import DashboardError, start_server, stop_server
from tests.groundstation.dashboard.browser_support import free_port
from tests.groundstation.dashboard.raw_client import CAMERA


@pytest.mark.parametrize(
    "origin",
    [None, "http://127.0.0.1:8080", "http://localhost:8080", "http://[::1]:8080"],
)
def test_the_dashboards_own_page_may_connect(origin: str | None) -> None:
    assert origin_allowed(origin, "127.0.0.1:8080", "127.0.0.1", 8080)


@pytest.mark.parametrize(
    "origin",
    [
        "http://127.0.0.1:8081",
        "http://127.0.0.1",
        "https://127.0.0.1:8080",
        "http://evil.example:8080",
        "http://127.0.0.1.evil.example:8080",
        "http://user@127.0.0.1:8080",
        "http://127.0.0.1:8080/page",
        "http://127.0.0.1:port",
        "null",
        "",
    ],
)
def test_another_page_may_not(origin: str) -> None:
    assert not origin_allowed(origin, "127.0.0.1:8080", "127.0.0.1", 8080)


def test_a_rebinding_name_is_refused_even_when_the_host_header_agrees() -> None:
    assert not origin_allowed("http://evil.example:8080", "evil.example:8080", "0.0.0.0", 8080)


def test_a_lab_address_is_the_page_of_a_server_bound_to_it() -> None:
    assert origin_allowed("http://192.168.1.20:8080", None, "192.168.1.20", 8080)
    assert not origin_allowed("http://192.168.1.21:8080", None, "192.168.1.20", 8080)


def test_bound_to_every_address_the_page_is_the_address_it_was_asked_at() -> None:
    assert origin_allowed("http://192.168.1.20:8080", "192.168.1.20:8080", "0.0.0.0", 8080)
    assert not origin_allowed("http://192.168.1.20:8080", "10.0.0.1:8080", "0.0.0.0", 8080)
    assert not origin_allowed("http://192.168.1.20:8080", None, "0.0.0.0", 8080)


def test_the_token_is_read_from_the_websocket_query() -> None:
    token = new_token()
    assert len(token) >= 32 and token != new_token()
    assert token_of(f"/?token={token}") == token
    assert token_of("/") is None
    assert token_of(f"/?token={token}&token=other") is None
    assert is_operator(f"/?token={token}", token)
    assert not is_operator("/?token=guess", token)
    assert not is_operator("/", token)
    assert is_operator("/", None), "without a token everyone commands (a replay)"


def test_the_operator_url_makes_the_page_connect_with_the_token() -> None:
    url = operator_url("http://127.0.0.1:8080", "abc_-9")
    assert url == "http://127.0.0.1:8080/?websocket=ws://127.0.0.1:8080/?token=abc_-9"


@pytest.fixture(scope="module")
def controls() -> Iterator[dict[str, Any]]:
    """Real viser controls, on a server nobody connects to."""
    server = start_server("127.0.0.1", free_port())
    gui = server.gui
    off = gui.add_button("Off")
    off.disabled = True
    yield {
        "go": gui.add_button("Go"),
        "off": off,
        "slider": gui.add_slider("Time", min=0.0, max=10.0, step=0.1, initial_value=1.0),
        "group": gui.add_button_group("Speed", ("1×", "2×")),
        "text": gui.add_text("Name", initial_value=""),
    }
    stop_server(server)


def _update(uuid: str, **updates: object) -> dict[str, object]:
    return {"type": "GuiUpdateMessage", "uuid": uuid, "updates": updates}


@pytest.fixture
def check(controls: dict[str, Any]) -> Callable[..., str | None]:
    def check(message: object, operator: bool = True) -> str | None:
        return check_message(message, operator, controls.get, {"esc": object()}.get)

    return check


def test_what_a_browser_sends_passes_for_the_operator(check: Callable[..., str | None]) -> None:
    assert check(_update("go", value=True)) is None
    assert check(_update("slider", value=7.5)) is None
    assert check(_update("slider", value=10)) is None
    assert check(_update("group", value="2×")) is None
    assert check({"type": "CommandTriggerMessage", "uuid": "esc"}) is None
    assert check(CAMERA) is None


ANSWER = {
    "type": "LocalStorageGetItemResponseMessage",
    "value": "12",
    "error": None,
    "request_uuid": "catenary-frame",
}
"""A page's answer to the live dashboard's frame request (see pacing)."""


def test_without_the_token_only_the_camera_and_frame_answers_pass(
    check: Callable[..., str | None],
) -> None:
    assert check(CAMERA, operator=False) is None
    assert check(ANSWER, operator=False) is None
    assert check({**ANSWER, "value": None, "error": "blocked"}, operator=False) is None
    assert check(_update("go", value=True), operator=False) == VIEW_ONLY
    assert check({"type": "CommandTriggerMessage", "uuid": "esc"}, operator=False) == VIEW_ONLY


@pytest.mark.parametrize(
    "message",
    [
        _update("go", update_cb=[]),
        _update("go", removed=True),
        _update("go", disabled=True),
        _update("go", value=True, label="x"),
        _update("go", value=False),
        _update("go", value=1),
        _update("go"),
        _update("off", value=True),
        _update("nothing", value=True),
        _update("slider", value=10.5),
        _update("slider", value=float("inf")),
        _update("slider", value="5"),
        _update("group", value="3×"),
        _update("text", value="a name"),
        {"type": "GuiUpdateMessage", "uuid": "go", "updates": [1]},
        {"type": "GuiUpdateMessage", "uuid": "go", "updates": {"value": True}, "x": 1},
        {"type": "CommandTriggerMessage", "uuid": "nothing"},
        {"type": "CommandTriggerMessage", "uuid": ["esc"]},
        {"type": "ShareUrlRequest"},
        {"type": "GuiRemoveMessage", "uuid": "go"},
        {**CAMERA, "fov": float("nan")},
        {**CAMERA, "wxyz": [1.0, 0.0, 0.0]},
        {**CAMERA, "image_width": True},
        {key: value for key, value in CAMERA.items() if key != "far"},
        {**ANSWER, "value": 12},
        {**ANSWER, "request_uuid": "x" * 65},
        {**ANSWER, "extra": 1},
        {key: value for key, value in ANSWER.items() if key != "error"},
        {"uuid": "go"},
        [1, 2],
        "text",
    ],
)
def test_anything_else_is_refused_with_a_reason(
    check: Callable[..., str | None], message: object
) -> None:
    why = check(message)
    assert isinstance(why, str) and why and why != VIEW_ONLY


def test_another_viser_version_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(viser, "__version__", "9.9.9")
    with pytest.raises(DashboardError, match=r"viser 9\.9\.9 is not a version .*1\.1\.1"):
        start_server("127.0.0.1", free_port())


def test_the_installed_viser_is_a_tested_one() -> None:
    assert viser.__version__ in viser_guard.TESTED_VISER
