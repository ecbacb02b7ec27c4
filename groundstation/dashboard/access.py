"""Who may use the dashboard and what a browser may send it (the policy, without viser).

A page that commands vehicles must obey only its operator. Three checks, applied by
:mod:`~.viser_guard` to every websocket connection and every message before viser sees it:

- **Origin**: a browser names the page that opened a websocket in its ``Origin`` header. Only
  the dashboard's own page is accepted (``http://127.0.0.1:PORT``, ``http://localhost:PORT``,
  ``http://[::1]:PORT``, or the address it is bound to), so a page on another site the
  operator visits cannot open the socket. Names other than ``localhost`` are refused even
  when the ``Host`` header agrees, since a rebinding DNS name can point at this machine.
  Programs that are not browsers send no ``Origin``; they are let in (no web page can drive
  them) and, like everyone, need the token to command.
- **Operator token**: ``catenary fly`` makes a random token and prints the page's address
  with it; the page's websocket carries it in its query (``?token=...``). A connection
  without it is view-only: it may move its own camera, nothing else.
- **Messages**: only what a browser legitimately sends passes — its camera, a click on a
  button or a choice in a button group, a slider's value within its range, a hotkey command
  — each checked field by field against the live control it names — and the answer to a
  localStorage read (the live dashboard asks one after each frame, :mod:`~.pacing`; viser
  only hands it to the request that matches its uuid). Nothing else reaches
  viser, which would copy any field of an update onto the server-side handle (a client could
  otherwise remove, disable or rewire a control) and would even open a share tunnel on request.
"""

from __future__ import annotations

import ipaddress
import math
import secrets
from collections.abc import Callable, Mapping
from typing import Any
from urllib.parse import parse_qs, urlsplit

import viser

TOKEN_BYTES = 24
"""Random bytes in an operator token (32 URL-safe characters)."""
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")
CAMERA_VECTORS = {"wxyz": 4, "position": 3, "look_at": 3, "up_direction": 3}
CAMERA_NUMBERS = ("fov", "near", "far")
CAMERA_SIZES = ("image_height", "image_width")

InputLookup = Callable[[str], Any]
"""uuid → the live GUI input handle (or command handle) it names, or None."""


def new_token() -> str:
    """A fresh operator token."""
    return secrets.token_urlsafe(TOKEN_BYTES)


def _host_literal(host: str) -> str:
    return f"[{host}]" if ":" in host else host


def _is_ip(host: str) -> bool:
    try:
        ipaddress.ip_address(host.strip("[]"))
    except ValueError:
        return False
    return True


def origin_allowed(origin: str | None, host_header: str | None, bound: str, port: int) -> bool:
    """Whether a websocket opened by the page at ``origin`` may connect.

    Args:
        origin: the request's ``Origin`` header (None: not sent, not a browser).
        host_header: its ``Host`` header, for a server bound to every address.
        bound: the address the server listens on.
        port: its port.
    """
    if origin is None:
        return True
    parts = urlsplit(origin)
    try:
        same_port = parts.port == port
    except ValueError:  # not a port number
        return False
    if parts.scheme != "http" or not same_port or parts.path or parts.query:
        return False
    host = parts.netloc.rsplit(":", 1)[0].lower()
    if host in LOOPBACK_NAMES or host == _host_literal(bound).lower():
        return True
    if bound in ("0.0.0.0", "::", "") and _is_ip(host) and host_header is not None:
        return host_header.lower() == f"{host}:{port}"  # an address, not a (rebindable) name
    return False


def token_of(path: str) -> str | None:
    """The operator token in a websocket request's path (``/?token=...``), or None."""
    tokens = parse_qs(urlsplit(path).query).get("token", [])
    return tokens[0] if len(tokens) == 1 else None


def is_operator(path: str, token: str | None) -> bool:
    """Whether the request at ``path`` carries ``token`` (everyone is, without a token)."""
    if token is None:
        return True
    given = token_of(path)
    return given is not None and secrets.compare_digest(given.encode(), token.encode())


def operator_url(page: str, token: str) -> str:
    """The page's address that makes its websocket carry ``token``.

    viser's page connects to the ``websocket`` address in its own query when there is one
    (else to itself, without the query), so that is where the token goes.
    """
    socket_url = page.replace("http://", "ws://", 1).rstrip("/")
    return f"{page.rstrip('/')}/?websocket={socket_url}/?token={token}"


def _number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _check_camera(message: Mapping[str, Any]) -> str | None:
    expected = {"type", *CAMERA_VECTORS, *CAMERA_NUMBERS, *CAMERA_SIZES}
    if set(message) != expected:
        return "a camera message with other fields than a camera's"
    for name, size in CAMERA_VECTORS.items():
        value = message[name]
        if not (isinstance(value, list) and len(value) == size and all(map(_number, value))):
            return f"camera {name} is not {size} finite numbers"
    if not all(_number(message[name]) for name in CAMERA_NUMBERS):
        return "camera fov/near/far are not finite numbers"
    for name in CAMERA_SIZES:
        value = message[name]
        if not (isinstance(value, int) and not isinstance(value, bool) and value > 0):
            return f"camera {name} is not a positive integer"
    return None


def _check_value(handle: Any, value: object) -> str | None:
    """Whether ``value`` is one a browser sends for ``handle``'s kind of control."""
    if isinstance(handle, viser.GuiButtonHandle):
        return None if value is True else "a button click that is not `true`"
    if isinstance(handle, viser.GuiButtonGroupHandle):
        if isinstance(value, str) and value in handle.options:
            return None
        return "a button-group choice that is not one of its buttons"
    if isinstance(handle, viser.GuiSliderHandle):
        if _number(value) and handle.min <= value <= handle.max:  # type: ignore[operator]
            return None
        return "a slider value that is not a number within its range"
    return f"a value for a {type(handle).__name__}, which this dashboard does not take"


def _check_update(message: Mapping[str, Any], find_input: InputLookup) -> str | None:
    if set(message) != {"type", "uuid", "updates"} or not isinstance(message["uuid"], str):
        return "a GUI update with other fields than uuid and updates"
    updates = message["updates"]
    if not isinstance(updates, dict) or set(updates) != {"value"}:
        named = sorted(map(str, updates)) if isinstance(updates, dict) else type(updates).__name__
        return f"a GUI update of {named} (only a value may change)"
    handle = find_input(message["uuid"])
    if handle is None:
        return "a GUI update for no control of this page"
    if handle.disabled:
        return f"a GUI update for the disabled control {handle.label!r}"
    return _check_value(handle, updates["value"])


def _check_command(message: Mapping[str, Any], find_command: InputLookup) -> str | None:
    if set(message) != {"type", "uuid"} or not isinstance(message["uuid"], str):
        return "a command trigger with other fields than uuid"
    if find_command(message["uuid"]) is None:
        return "a trigger for no command of this page"
    return None


ANSWER_FIELDS = {"type", "value", "error", "request_uuid"}


def _check_answer(message: Mapping[str, Any]) -> str | None:
    """A page's answer to a localStorage read: the live dashboard's frame acknowledgement."""
    if set(message) != ANSWER_FIELDS:
        return "a localStorage answer with other fields than value, error and request_uuid"
    uuid = message["request_uuid"]
    if not (isinstance(uuid, str) and len(uuid) <= 64):
        return "a localStorage answer whose request_uuid is not a short string"
    if not all(v is None or isinstance(v, str) for v in (message["value"], message["error"])):
        return "a localStorage answer whose value or error is not text"
    return None


CONTROL_TYPES = ("GuiUpdateMessage", "CommandTriggerMessage")
"""The message types that command (operator only)."""
VIEW_ONLY = "view only"
"""The refusal of a well-formed control message from a connection without the token."""


def check_message(
    message: object, operator: bool, find_input: InputLookup, find_command: InputLookup
) -> str | None:
    """Why a decoded client message must not reach viser, or None if it may.

    Args:
        message: the message as decoded from msgpack.
        operator: whether its connection carries the operator token.
        find_input: uuid → a live GUI input this client may use, or None.
        find_command: uuid → a live hotkey command, or None.
    """
    if not isinstance(message, dict) or not isinstance(message.get("type"), str):
        return "not a viser message"
    kind = message["type"]
    if kind == "ViewerCameraMessage":
        return _check_camera(message)
    if kind == "LocalStorageGetItemResponseMessage":
        return _check_answer(message)
    if kind not in CONTROL_TYPES:
        return f"a {kind}, which browsers of this dashboard do not send"
    if not operator:
        return VIEW_ONLY
    if kind == "GuiUpdateMessage":
        return _check_update(message, find_input)
    return _check_command(message, find_command)
