"""Quick asyncio checks that a mocap server answers, before libmotioncapture is let near it.

libmotioncapture's OptiTrack and Vicon backends wait forever for an absent server; these probes
time out instead, with a sentence to show the operator. Errors are ``ConnectionError`` (refused,
garbage) or ``TimeoutError`` whose message says what went wrong (no host, no port: the caller
prefixes them).
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
import struct
from dataclasses import dataclass

_NAT_CONNECT = 0
_NAT_SERVERINFO = 1
_NAT_DISCONNECT = 9
_SERVER_INFO_SIZE = 4 + 279
_RESEND_S = 0.5


@dataclass(frozen=True, slots=True)
class NatNetInfo:
    """What a NatNet server says of itself in ``NAT_SERVERINFO``."""

    app_name: str
    app_version: tuple[int, int, int, int]
    natnet_version: tuple[int, int, int, int]
    clock_hz: int
    data_port: int
    multicast: bool
    multicast_group: str


def parse_server_info(packet: bytes) -> NatNetInfo:
    """Decode a ``NAT_SERVERINFO`` packet (header included); ValueError if it is not one."""
    if len(packet) < _SERVER_INFO_SIZE:
        raise ValueError(f"server info of {len(packet)} bytes, expected {_SERVER_INFO_SIZE}")
    message, _ = struct.unpack_from("<HH", packet)
    if message != _NAT_SERVERINFO:
        raise ValueError(f"message {message} instead of the server info")
    name = packet[4:260].split(b"\0", 1)[0].decode(errors="replace")
    app = tuple(packet[260:264])
    natnet = tuple(packet[264:268])
    clock_hz, data_port, multicast = struct.unpack_from("<QH?", packet, 268)
    group = ".".join(str(b) for b in packet[279:283])
    return NatNetInfo(name, app, natnet, clock_hz, data_port, multicast, group)  # type: ignore[arg-type]


class _Collect(asyncio.DatagramProtocol):
    def __init__(self) -> None:
        self.reply: asyncio.Future[bytes] = asyncio.get_running_loop().create_future()

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        if not self.reply.done() and len(data) >= 2 and data[:2] == b"\x01\x00":
            self.reply.set_result(data)

    def error_received(self, exc: Exception) -> None:
        if not self.reply.done():
            self.reply.set_exception(exc)


async def probe_natnet(ip: str, port: int, timeout_s: float) -> NatNetInfo:
    """Send NAT_CONNECT to a NatNet command port and wait for its server info.

    Says goodbye (NAT_DISCONNECT) afterwards, so that a unicast server stops streaming to the
    probe's socket.
    """
    loop = asyncio.get_running_loop()
    transport, protocol = await loop.create_datagram_endpoint(
        _Collect, remote_addr=(ip, port), family=socket.AF_INET
    )
    try:
        connect = struct.pack("<HH", _NAT_CONNECT, 0)
        try:
            async with asyncio.timeout(timeout_s):
                while True:
                    transport.sendto(connect)
                    done, _ = await asyncio.wait({protocol.reply}, timeout=_RESEND_S)
                    if done:
                        packet = protocol.reply.result()
                        break
        except TimeoutError:
            raise TimeoutError("no NatNet server answered") from None
        except ConnectionRefusedError:
            raise ConnectionError("connection refused (no NatNet server running?)") from None
        except OSError as error:
            raise ConnectionError(f"{error.strerror or error}") from None
        try:
            info = parse_server_info(packet)
        except ValueError as error:
            raise ConnectionError(f"not a NatNet server: {error}") from None
        transport.sendto(struct.pack("<HH", _NAT_DISCONNECT, 0))
        return info
    finally:
        transport.close()


async def probe_tcp(host: str, port: int, timeout_s: float) -> None:
    """Open and close a TCP connection to ``host:port``."""
    try:
        async with asyncio.timeout(timeout_s):
            _, writer = await asyncio.open_connection(host, port)
    except TimeoutError:
        raise TimeoutError(f"no answer on TCP port {port}") from None
    except ConnectionRefusedError:
        raise ConnectionError(f"connection refused on TCP port {port}") from None
    except OSError as error:
        raise ConnectionError(f"{error.strerror or error} (TCP port {port})") from None
    writer.close()
    with contextlib.suppress(OSError):
        await writer.wait_closed()
