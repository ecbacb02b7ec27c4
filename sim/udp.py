"""The socket side every emulated vehicle shares: an asyncio UDP endpoint with a large buffer.

Datagrams queue in the kernel while the lab host steps the physics; the endpoint asks for a
larger receive buffer than the default (capped by ``net.core.rmem_max``) so bursts are not
dropped. Closing the socket is what a lost link looks like to a client.
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
from typing import cast

RECEIVE_BUFFER_BYTES = 1 << 20
"""Socket receive buffer requested (bytes)."""


class UdpEndpoint(asyncio.DatagramProtocol):
    """Keeps the transport the loop bound; ``is_open``, ``address``, ``close_socket``."""

    _transport: asyncio.DatagramTransport | None = None

    @property
    def is_open(self) -> bool:
        """Whether it has a socket (between ``connection_made`` and closing)."""
        return self._transport is not None

    @property
    def address(self) -> tuple[str, int] | None:
        """The bound (host, port), or None when closed."""
        if self._transport is None:
            return None
        return self._transport.get_extra_info("sockname")[:2]

    def close_socket(self) -> None:
        """Close the socket; idempotent."""
        transport, self._transport = self._transport, None
        if transport is not None:
            transport.close()

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        # The selector loop's datagram transport does not subclass DatagramTransport.
        self._transport = cast(asyncio.DatagramTransport, transport)
        sock = transport.get_extra_info("socket")
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)

    def connection_lost(self, exc: Exception | None) -> None:
        self._transport = None
