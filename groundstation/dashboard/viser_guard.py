"""The one place that reaches into viser: every websocket is checked before viser sees it.

Why a patch: viser 1.1.1 accepts a websocket from any ``Origin``, takes no credentials, and
applies whatever a client sends — a ``GuiUpdateMessage`` may set any attribute of the
server-side handle (``update_cb``, ``removed``, ``disabled``), a ``ShareUrlRequest`` opens a
tunnel to a public relay, a disabled button still fires, and undecodable bytes end the
connection with a traceback. viser offers no hook before its handlers, so this module adds
one, per server (no module of viser or websockets is modified):

- a connect callback put *first* in viser's infra-level list (``_client_connect_cb``), which
  runs before viser creates anything for the connection and before any message is read:
  it checks the request's ``Origin`` (a foreign page's socket is closed with 1008 Policy
  Violation) and whether it carries the operator token;
- the websocket connection's ``recv`` replaced, on that one connection object, by a filter
  that hands viser only messages :func:`~.access.check_message` lets through (viser's
  reader calls ``connection.recv()`` for every message, and starts after that callback).

It also poses skinned-mesh bones by messages made directly (:func:`pose_bones`: viser's
bone handles check every value, ten times the cost), and carries the live dashboard's frame
answers (:mod:`~.pacing`): :func:`ask_applied` ends a frame with a localStorage write and
read, which the page answers in order with the scene updates it has applied, and
:func:`on_applied` hands those answers over.

Controls are looked up in viser's handle maps (``_gui_input_handle_from_uuid``,
``_command_handle_from_uuid``) of the server and of the sending client. Those names are
viser's internals: :data:`TESTED_VISER` lists the versions this was tested with, and
:func:`check_viser` refuses any other (the dashboard would otherwise run unguarded without
noticing).
"""

from __future__ import annotations

import sys
from collections.abc import Awaitable, Callable
from typing import Any

import msgspec
import numpy as np
import viser
from viser import _messages
from websockets.frames import CloseCode

from groundstation.dashboard.access import VIEW_ONLY, check_message, is_operator, origin_allowed

TESTED_VISER = ("1.1.1",)
"""viser versions whose internals this module was tested against."""
VIEW_ONLY_NOTICE = (
    "**View only** — this page has no operator token: you see the flight, the controls do "
    "nothing. The operator's address (with `?token=`) is printed by `catenary fly`."
)
_INTERNALS = ("_client_connect_cb", "_live_connections", "disconnect_all_clients")
FRAME_KEY = "catenary-frame"
"""The localStorage key that carries the number of the last frame a page applied."""


def ask_applied(server: viser.ViserServer, frame: int) -> None:
    """Have every page answer once it has applied everything sent before (frame ``frame``).

    Sent to all pages in order with the scene: write ``frame`` to the page's localStorage,
    then read it back; the page answers the read with the number of the last frame it
    applied. Both messages have a fixed redundancy key, so viser keeps only the latest of
    each (a page that is behind skips the numbers in between, and a new page gets one).
    """
    infra = server._websock_server
    infra.queue_message(_messages.LocalStorageSetItemMessage(key=FRAME_KEY, value=str(frame)))
    infra.queue_message(
        _messages.LocalStorageGetItemRequestMessage(key=FRAME_KEY, request_uuid=FRAME_KEY)
    )


def pose_bones(
    scene: viser.SceneApi,
    name: str,
    bones: dict[int, tuple[np.ndarray, tuple[float, float, float, float] | None]],
) -> None:
    """Pose bones of the skinned mesh ``name`` of ``scene`` (a server's or a page's):
    {index: (position m, (w, x, y, z) or None)}.

    The messages viser's bone handles would send, without their per-call checks (about
    0.1 ms a bone on this machine, against 0.01 ms here): the live dashboard poses some
    sixty bones a frame. viser keeps only the latest pose of each bone for a page that
    connects later, as for its handles.
    """
    queue = scene._queue_scene_message
    for index, (position, wxyz) in bones.items():
        x, y, z = (float(v) for v in position)
        queue(_messages.SetBonePositionMessage(name, index, (x, y, z)))
        if wxyz is not None:
            queue(_messages.SetBoneOrientationMessage(name, index, wxyz))


def run_in_pages(server: viser.ViserServer, source: str) -> None:
    """Run JavaScript ``source`` in every page, now and in each page that connects later
    (viser keeps the message with the scene it sends a new page)."""
    server._websock_server.queue_message(_messages.RunJavascriptMessage(source=source))


def on_applied(server: viser.ViserServer, callback: Callable[[int, int], None]) -> None:
    """Call ``callback(client_id, frame)`` for each page's answer to :func:`ask_applied`."""

    def answered(client_id: int, message: _messages.LocalStorageGetItemResponseMessage) -> None:
        value = message.value
        if message.request_uuid == FRAME_KEY and value is not None and value.isdigit():
            callback(int(client_id), int(value))

    server._websock_server.register_handler(
        _messages.LocalStorageGetItemResponseMessage,
        answered,  # type: ignore[arg-type]
    )


class UntestedViserError(Exception):
    """The installed viser is not one the guard was tested with; the message says which."""


def check_viser() -> None:
    """Raise :class:`UntestedViserError` unless the installed viser is a tested version."""
    if viser.__version__ not in TESTED_VISER:
        raise UntestedViserError(
            f"viser {viser.__version__} is not a version the dashboard's guard was tested "
            f"with ({', '.join(TESTED_VISER)}); install viser=={TESTED_VISER[-1]}"
        )


class ClientGuard:
    """Admits browsers and their messages to one viser server.

    Args:
        server: a just-started viser server.
        host: the address it listens on.
        port: its port.
        token: the operator token; None lets every admitted connection command.
    """

    def __init__(self, server: viser.ViserServer, host: str, port: int, token: str | None):
        check_viser()
        infra = server._websock_server
        if not all(hasattr(infra, name) for name in _INTERNALS):
            raise UntestedViserError("viser's websocket server lacks the hooks the guard needs")
        self._server = server
        self._infra = infra
        self._host = host
        self._port = port
        self._token = token
        self._operators: dict[int, bool] = {}
        self._warned: set[object] = set()
        infra._client_connect_cb.insert(0, self._on_connect)
        infra.on_client_disconnect(self._on_disconnect)
        server.on_client_connect(self._on_client)
        # A connection made since the server started was not checked: close it (viser's page
        # reconnects at once, through the guard).
        infra.disconnect_all_clients()

    def _operator(self, client_id: int) -> bool:
        """Whether that connected client carries the operator token."""
        return self._operators.get(client_id, False)

    # --- viser's event loop ----------------------------------------------------------------

    async def _on_connect(self, connection: Any) -> None:
        client_id = connection.client_id
        websocket = self._infra._live_connections[client_id]
        request = websocket.request
        origin = request.headers.get("Origin")
        allowed = origin_allowed(origin, request.headers.get("Host"), self._host, self._port)
        self._operators[client_id] = allowed and is_operator(request.path, self._token)
        websocket.recv = self._filter(client_id, websocket.recv, allowed)
        if not allowed:
            self._refuse(client_id, f"a websocket from the page at {origin}", origin)
            await websocket.close(CloseCode.POLICY_VIOLATION, "not this dashboard's page")

    def _on_disconnect(self, connection: Any) -> None:
        self._operators.pop(connection.client_id, None)

    def _filter(
        self, client_id: int, recv: Callable[[], Awaitable[str | bytes]], allowed: bool
    ) -> Callable[..., Awaitable[bytes]]:
        async def filtered(*_: object, **__: object) -> bytes:
            while True:
                raw = await recv()
                if not allowed:
                    continue
                why = self._refusal(client_id, raw)
                if why is None:
                    return raw  # type: ignore[return-value]  # bytes: checked
                self._refuse(client_id, why, client_id)

        return filtered

    def _refusal(self, client_id: int, raw: str | bytes) -> str | None:
        if not isinstance(raw, bytes):
            return "a text frame"
        try:
            message = msgspec.msgpack.decode(raw)
        except msgspec.DecodeError:
            return "bytes that are not msgpack"
        return check_message(
            message,
            self._operator(client_id),
            lambda uuid: self._find(client_id, uuid, "_gui_input_handle_from_uuid"),
            lambda uuid: self._find(client_id, uuid, "_command_handle_from_uuid"),
        )

    def _find(self, client_id: int, uuid: str, table: str) -> Any:
        """The live handle ``uuid`` names in the server's GUI or the sending client's."""
        client = self._server.get_clients().get(client_id)
        for gui in (self._server.gui, None if client is None else client.gui):
            handle = None if gui is None else getattr(gui, table).get(uuid)
            if handle is not None:
                return handle
        return None

    def _refuse(self, client_id: int, why: str, warn_key: object) -> None:
        if why == VIEW_ONLY:
            client = self._server.get_clients().get(client_id)
            if client is not None:
                client.add_notification(
                    "View only", "this page has no operator token", color="gray"
                )
            return
        if warn_key in self._warned:  # only viser's event loop gets here: no race
            return
        self._warned.add(warn_key)
        print(f"warning: dashboard: refused {why} (browser {client_id})", file=sys.stderr)

    # --- viser's thread pool ---------------------------------------------------------------

    def _on_client(self, client: viser.ClientHandle) -> None:
        if not self._operator(client.client_id):
            client.gui.add_markdown(VIEW_ONLY_NOTICE, order=-1.0)
