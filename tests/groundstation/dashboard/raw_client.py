"""A websocket client that speaks viser's wire protocol by hand, as an attacker's page would.

It connects with the subprotocol viser's page uses (``viser-v<version>``), any ``Origin``
and any path, sends msgpack messages (or raw bytes), and decodes what the server sends in a
thread of its own: each frame is an 8-byte decompressed size, an 8-byte compressed size, a
zstd-compressed msgpack ``{"messages": [...]}`` and binary buffers (ignored here).
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable
from typing import Any

import msgspec
import viser
import zstandard
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

from tests.groundstation.dashboard.browser_support import wait_until

CAMERA: dict[str, Any] = {
    "type": "ViewerCameraMessage",
    "wxyz": [1.0, 0.0, 0.0, 0.0],
    "position": [0.0, -3.0, 2.0],
    "fov": 1.0,
    "near": 0.01,
    "far": 100.0,
    "image_height": 600,
    "image_width": 800,
    "look_at": [0.0, 0.0, 0.0],
    "up_direction": [0.0, 0.0, 1.0],
}


def click(uuid: str) -> dict[str, Any]:
    """The message viser's page sends when a button is clicked."""
    return {"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": True}}


def uuid_of(handle: Any) -> str:
    """The uuid of a viser GUI handle, as the page knows it."""
    return handle._impl.uuid


class RawClient:
    """One websocket to a dashboard; ``messages`` fills with what the server sends, and
    ``batches`` with the same messages a websocket frame each (what a page applies at once)."""

    def __init__(self, port: int, *, origin: str | None, path: str = "/") -> None:
        self.messages: list[dict[str, Any]] = []
        self.batches: list[list[dict[str, Any]]] = []
        self.close_code: int | None = None
        self._socket: ClientConnection = connect(
            f"ws://127.0.0.1:{port}{path}",
            origin=origin,  # type: ignore[arg-type]
            subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
            max_size=None,
            open_timeout=10,
        )
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        decompress = zstandard.ZstdDecompressor()
        try:
            for frame in self._socket:
                assert isinstance(frame, bytes)
                size = int.from_bytes(frame[:8], "little")
                compressed = int.from_bytes(frame[8:16], "little")
                inner = decompress.decompress(frame[16 : 16 + compressed], max_output_size=size)
                batch = msgspec.msgpack.decode(inner)["messages"]
                self.batches.append(batch)
                self.messages.extend(batch)
        except ConnectionClosed:
            pass
        finally:
            received = self._socket.protocol.close_rcvd
            self.close_code = -1 if received is None else received.code

    def send(self, message: object) -> None:
        """Send bytes or text as they are, anything else encoded as msgpack (a closed socket
        takes nothing: see :attr:`close_code`)."""
        with contextlib.suppress(ConnectionClosed):
            self._socket.send(message if isinstance(message, (bytes, str)) else _encode(message))

    def find(self, condition: Callable[[dict[str, Any]], bool], what: str) -> dict[str, Any]:
        """Wait for a message the server sent that meets ``condition``."""
        wait_until(lambda: any(map(condition, list(self.messages))), 10.0, what)
        return next(m for m in list(self.messages) if condition(m))

    def button(self, label: str) -> str:
        """The uuid of the button labelled ``label`` the server sent this client."""
        message = self.find(
            lambda m: m.get("type") == "GuiButtonMessage" and m["props"]["label"] == label,
            f"a button {label!r}",
        )
        return message["uuid"]

    def closed(self) -> bool:
        return self.close_code is not None

    def close(self) -> None:
        self._socket.close()
        self._reader.join(5.0)


def _encode(message: object) -> bytes:
    return msgspec.msgpack.encode(message)
