"""An OptiTrack NatNet 4.1 server for the simulated lab: the lab's mocap as Motive streams it.

Any NatNet client — the ``motioncapture`` package (libmotioncapture) in particular — reads the
simulated lab as if it were a real OptiTrack system. Built for one asyncio loop that steps the
lab in real time::

    server = NatNetServer({"cf1": "cf1", "cf2": "cf2", "box": "box"})
    await server.start()
    while running:
        frame = lab.step_to_next_frame()
        server.publish_frame(frame)        # or publish(index, time_s, poses)
        await asyncio.sleep(...)
    server.close()

Protocol (NatNet 4.1, as Motive 3.1 streams it; all little-endian):

* Command port (UDP, ``command_port``, default 1510): ``NAT_CONNECT`` (any payload) is answered
  with ``NAT_SERVERINFO`` (application "Motive" 3.1.0.0, NatNet 4.1.0.0, a 10 MHz clock, the
  data port, unicast); ``NAT_REQUEST_MODELDEF`` with ``NAT_MODELDEF`` (one rigid-body
  description per body: name, id 1, 2, ... in the order of ``bodies``, no parent, zero offset,
  no markers); ``NAT_REQUEST_FRAMEOFDATA`` with the last frame; ``NAT_ECHOREQUEST`` with
  ``NAT_ECHORESPONSE``; ``NAT_REQUEST`` (a command string) with ``NAT_RESPONSE`` 0;
  ``NAT_KEEPALIVE`` and ``NAT_DISCONNECT`` get no answer. Anything else — shorter than a
  header, a length field longer than the datagram, an unknown or server-side message id — is
  counted in :attr:`NatNetStats.bad_datagrams` and ignored.
* Frames (message 7) go by **unicast** to every client that sent ``NAT_CONNECT``: to
  ``(client ip, data_port)``, where libmotioncapture listens (it binds ``0.0.0.0:DataPort``
  from the server info and never sends a keep-alive, so this address is kept until
  :meth:`NatNetServer.close`); and, once the client sends ``NAT_KEEPALIVE`` from its command
  socket, to that socket too — where the NatNet SDK samples and the ``natnet`` package read
  unicast frames — for as long as it keeps sending something at least every
  ``client_timeout_s``. Not before the first keep-alive: libmotioncapture takes the first
  datagram on its command socket after the server info for the model definitions, and a frame
  arriving there first would leave every rigid body nameless. Frames are sent from a socket on
  an ephemeral port: one bound to ``data_port`` on the client's host would take the frames
  meant for the client. No multicast (libmotioncapture 1.1 follows the server info's unicast
  flag).
* Frame of data, 4.1 layout: frame number; marker sets, legacy markers: none; rigid bodies
  (id, x, y, z, qx, qy, qz, qw, mean error 0, params bit 0 = tracking valid); skeletons,
  assets, labeled markers, force plates, devices: none (each count followed by its 4.1 byte
  size); suffix: timecode 0, timestamp = the frame's ``time_s``, camera mid-exposure = data
  received = transmit = ``clock()`` in 10 MHz ticks, precision timestamp = ``time_s``, params
  0, end-of-data 0. A body missing from a frame's poses (occluded in the lab) is sent with
  tracking valid cleared, like Motive sends a lost rigid body; libmotioncapture then leaves it
  out of ``rigidBodies``.

Coordinates: sent exactly as given — the lab's world, right-handed, z up, metres, quaternion
(x, y, z, w) — as Motive streams with "Up Axis: Z" (the setting libmotioncapture users are told
to choose; libmotioncapture passes Motive's axes through unchanged). A body at (x, y, z) in the
lab thus comes out of ``motioncapture`` at (x, y, z). Positions and quaternions are float32 on
the wire.
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
import socket
import struct
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

NAT_CONNECT = 0
NAT_SERVERINFO = 1
NAT_REQUEST = 2
NAT_RESPONSE = 3
NAT_REQUEST_MODELDEF = 4
NAT_MODELDEF = 5
NAT_REQUEST_FRAMEOFDATA = 6
NAT_FRAMEOFDATA = 7
NAT_DISCONNECT = 9
NAT_KEEPALIVE = 10
NAT_ECHOREQUEST = 12
NAT_ECHORESPONSE = 13

APP_NAME = "Motive"
APP_VERSION = (3, 1, 0, 0)
NATNET_VERSION = (4, 1, 0, 0)
CLOCK_HZ = 10_000_000
"""Ticks per second of the suffix's high-resolution timestamps."""
MAX_NAME_BYTES = 255
"""Longest rigid-body name (libmotioncapture copies names into a 256-byte buffer)."""

_HEADER = struct.Struct("<HH")
_RIGID_BODY = struct.Struct("<i3f4ffh")  # 38 bytes
_COUNT_AND_SIZE = struct.Struct("<ii")
_SUFFIX = struct.Struct("<IIdQQQIIhi")
_TRACKING_VALID = 0x01
_UNTRACKED = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
_EMPTY_SECTION = _COUNT_AND_SIZE.pack(0, 0)
_MAX_CLIENT_HOSTS = 16


@dataclass(slots=True)
class NatNetStats:
    """What the server has done so far (a snapshot: :attr:`NatNetServer.stats`).

    Attributes:
        clients: client hosts that sent NAT_CONNECT (their frame addresses, ip and data port).
        connects: NAT_CONNECT requests answered.
        requests: valid command-port datagrams of any kind.
        frames_published: calls to ``publish``.
        datagrams_sent: frame datagrams sent (one per frame and client address).
        bad_datagrams: command-port datagrams ignored as garbage or truncated.
        send_errors: socket errors reported while sending.
    """

    clients: tuple[tuple[str, int], ...] = ()
    connects: int = 0
    requests: int = 0
    frames_published: int = 0
    datagrams_sent: int = 0
    bad_datagrams: int = 0
    send_errors: int = 0
    last_frame_index: int | None = None


def _packet(message: int, payload: bytes) -> bytes:
    return _HEADER.pack(message, len(payload)) + payload


def _cstring(name: str) -> bytes:
    return name.encode() + b"\0"


def _pose_values(pose: Any) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
    """(position, quaternion xyzw) of a pose object or pair; None if not finite."""
    if hasattr(pose, "position"):
        position, quaternion = pose.position, pose.quaternion_xyzw
    else:
        position, quaternion = pose
    p = tuple(float(v) for v in position)
    q = tuple(float(v) for v in quaternion)
    if len(p) != 3 or len(q) != 4:
        raise ValueError(f"a pose is a position (3) and a quaternion (4), got {len(p)}, {len(q)}")
    if not all(math.isfinite(v) for v in (*p, *q)) or sum(v * v for v in q) < 1e-12:
        return None
    return p, q


class NatNetServer:
    """Streams rigid-body poses as OptiTrack Motive (NatNet 4.1, unicast).

    Args:
        bodies: station name (cf1, cf2, box) → rigid-body name as the mocap streams it (the
            mission's ``mocap.bodies``). Rigid-body ids are 1, 2, ... in this order.
        host: address to bind the command port to (an IPv4 literal or name).
        command_port: the command port (0: any free port, see :attr:`command_port`).
        data_port: the data port advertised to clients, where libmotioncapture listens.
        clock: seconds, for the suffix's timestamps and client time-outs.
        client_timeout_s: a client's command-socket address (which gets frames from its first
            keep-alive on) stops getting them after this long without a datagram from it; its
            data-port address keeps them.

    All methods run on the asyncio loop that called :meth:`start`.
    """

    def __init__(
        self,
        bodies: Mapping[str, str],
        *,
        host: str = "127.0.0.1",
        command_port: int = 1510,
        data_port: int = 1511,
        clock: Callable[[], float] = time.perf_counter,
        client_timeout_s: float = 10.0,
    ) -> None:
        if not bodies:
            raise ValueError("no bodies to stream")
        names = list(bodies.values())
        for name in names:
            encoded = name.encode()
            if not name or b"\0" in encoded or len(encoded) > MAX_NAME_BYTES:
                raise ValueError(f"bad rigid-body name {name!r} (1-{MAX_NAME_BYTES} bytes, no NUL)")
        if len(set(names)) != len(names):
            raise ValueError(f"rigid-body names must differ: {names}")
        if not 0 <= command_port <= 65535 or not 0 < data_port <= 65535:
            raise ValueError(f"bad ports: command {command_port}, data {data_port}")
        self.bodies = dict(bodies)
        self.host = host
        self.data_port = data_port
        self.clock = clock
        self.client_timeout_s = client_timeout_s
        self._requested_command_port = command_port
        self._ids = {station: index + 1 for index, station in enumerate(self.bodies)}
        self._command: asyncio.DatagramTransport | None = None
        self._data: asyncio.DatagramTransport | None = None
        self._hosts: dict[str, None] = {}  # client ip → frames to (ip, data_port); ordered
        self._endpoints: dict[tuple[str, int], float] = {}  # command-socket address → last heard
        self._last_frame: bytes | None = None
        self._counters = NatNetStats()  # counted in place; `stats` hands out copies
        self._closed = False

    # --- life cycle ------------------------------------------------------------------------

    async def start(self, loop: asyncio.AbstractEventLoop | None = None) -> None:
        """Bind the command port and the sending socket."""
        if self._command is not None or self._closed:
            raise RuntimeError("the server was started already")
        loop = loop or asyncio.get_running_loop()
        command, _ = await loop.create_datagram_endpoint(
            lambda: _CommandProtocol(self),
            local_addr=(self.host, self._requested_command_port),
            family=socket.AF_INET,
        )
        try:
            data, _ = await loop.create_datagram_endpoint(
                lambda: _DataProtocol(self), local_addr=(self.host, 0), family=socket.AF_INET
            )
        except BaseException:
            command.close()
            raise
        self._command, self._data = command, data

    @property
    def command_port(self) -> int:
        """The bound command port (after :meth:`start`)."""
        if self._command is None:
            raise RuntimeError("the server is not started")
        return int(self._command.get_extra_info("sockname")[1])

    def close(self) -> None:
        """Stop answering and streaming; idempotent."""
        self._closed = True
        for transport in (self._command, self._data):
            if transport is not None:
                transport.close()
        self._hosts.clear()
        self._endpoints.clear()

    @property
    def stats(self) -> NatNetStats:
        """A snapshot of the counters."""
        clients = tuple((ip, self.data_port) for ip in self._hosts)
        return dataclasses.replace(self._counters, clients=clients)

    # --- frames ----------------------------------------------------------------------------

    def publish(self, frame_index: int, time_s: float, poses: Mapping[str, Any]) -> None:
        """Stream one frame to every client.

        Args:
            frame_index: the frame number (int32 on the wire).
            time_s: capture time of the frame (s), the frame's timestamp.
            poses: station name → pose, either an object with ``position`` (m) and
                ``quaternion_xyzw`` or a pair (position, quaternion xyzw). A body of
                ``bodies`` missing here (or with a non-finite pose) is sent as not tracked;
                names not in ``bodies`` are ignored.
        """
        if self._data is None or self._closed:
            raise RuntimeError("the server is not running")
        packet = self._frame_packet(frame_index, time_s, poses)
        self._last_frame = packet
        self._counters.frames_published += 1
        self._counters.last_frame_index = frame_index
        for address in self._frame_addresses():
            self._send_frame(packet, address)

    def publish_frame(self, frame: Any) -> None:
        """Stream a simulated lab's frame (:class:`sim.mocap.MocapFrame`)."""
        self.publish(frame.index, frame.time_s, frame.poses)

    def _frame_addresses(self) -> list[tuple[str, int]]:
        now = self.clock()
        for address, heard in list(self._endpoints.items()):
            if now - heard > self.client_timeout_s:
                del self._endpoints[address]
        addresses = {(ip, self.data_port): None for ip in self._hosts}
        addresses.update(dict.fromkeys(self._endpoints))
        return list(addresses)

    def _send_frame(self, packet: bytes, address: tuple[str, int]) -> None:
        assert self._data is not None
        try:
            self._data.sendto(packet, address)
        except OSError:
            self._counters.send_errors += 1
        else:
            self._counters.datagrams_sent += 1

    def _frame_packet(self, frame_index: int, time_s: float, poses: Mapping[str, Any]) -> bytes:
        records = []
        for station, body_id in self._ids.items():
            pose = poses.get(station)
            values = None if pose is None else _pose_values(pose)
            (x, y, z), (qx, qy, qz, qw) = values or _UNTRACKED
            params = _TRACKING_VALID if values else 0
            records.append(_RIGID_BODY.pack(body_id, x, y, z, qx, qy, qz, qw, 0.0, params))
        rigid_bodies = b"".join(records)
        ticks = self._ticks()
        seconds = max(time_s, 0.0)
        whole = int(seconds)
        fraction = min(int((seconds - whole) * 2**32), 2**32 - 1)
        suffix = _SUFFIX.pack(0, 0, time_s, ticks, ticks, ticks, whole & 0xFFFFFFFF, fraction, 0, 0)
        payload = b"".join(
            (
                struct.pack("<i", _int32(frame_index)),
                _EMPTY_SECTION,  # marker sets
                _EMPTY_SECTION,  # legacy unlabeled markers
                _COUNT_AND_SIZE.pack(len(records), len(rigid_bodies)),
                rigid_bodies,
                _EMPTY_SECTION,  # skeletons
                _EMPTY_SECTION,  # assets (4.1+)
                _EMPTY_SECTION,  # labeled markers
                _EMPTY_SECTION,  # force plates
                _EMPTY_SECTION,  # devices
                suffix,
            )
        )
        return _packet(NAT_FRAMEOFDATA, payload)

    def _ticks(self) -> int:
        return max(int(self.clock() * CLOCK_HZ), 0)

    # --- commands --------------------------------------------------------------------------

    def _server_info(self) -> bytes:
        payload = b"".join(
            (
                APP_NAME.encode().ljust(256, b"\0"),
                bytes(APP_VERSION),
                bytes(NATNET_VERSION),
                struct.pack("<QH?", CLOCK_HZ, self.data_port, False),
                bytes(4),  # multicast group: none
            )
        )
        return _packet(NAT_SERVERINFO, payload)

    def _model_definitions(self) -> bytes:
        datasets = []
        for station, body_id in self._ids.items():
            description = b"".join(
                (
                    _cstring(self.bodies[station]),
                    struct.pack("<ii3fi", body_id, -1, 0.0, 0.0, 0.0, 0),  # id, parent, offset, 0
                )
            )
            datasets.append(struct.pack("<ii", 1, len(description)) + description)
        return _packet(NAT_MODELDEF, struct.pack("<i", len(datasets)) + b"".join(datasets))

    def _handle(self, data: bytes, address: tuple[str, int]) -> None:
        """Answer one command-port datagram."""
        if len(data) < _HEADER.size:
            self._counters.bad_datagrams += 1
            return
        message, size = _HEADER.unpack_from(data)
        payload = data[_HEADER.size :]
        if size > len(payload) or message not in _REQUESTS:
            self._counters.bad_datagrams += 1
            return
        self._counters.requests += 1
        ip = address[0]
        if message == NAT_CONNECT:
            self._counters.connects += 1
            self._hosts.pop(ip, None)
            self._hosts[ip] = None
            while len(self._hosts) > _MAX_CLIENT_HOSTS:
                del self._hosts[next(iter(self._hosts))]
            self._endpoints.pop(address, None)  # frames there again after a keep-alive
            self._reply(self._server_info(), address)
            return
        if message == NAT_DISCONNECT:
            self._endpoints.pop(address, None)
            return
        if address in self._endpoints or (message == NAT_KEEPALIVE and ip in self._hosts):
            self._endpoints[address] = self.clock()
        if message == NAT_REQUEST_MODELDEF:
            self._reply(self._model_definitions(), address)
        elif message == NAT_REQUEST_FRAMEOFDATA:
            if self._last_frame is not None:
                self._reply(self._last_frame, address)
        elif message == NAT_ECHOREQUEST:
            echo = payload[:8].ljust(8, b"\0") + struct.pack("<Q", self._ticks())
            self._reply(_packet(NAT_ECHORESPONSE, echo), address)
        elif message == NAT_REQUEST:
            self._reply(_packet(NAT_RESPONSE, struct.pack("<i", 0)), address)
        # NAT_KEEPALIVE: nothing to answer.

    def _reply(self, packet: bytes, address: tuple[str, int]) -> None:
        assert self._command is not None
        try:
            self._command.sendto(packet, address)
        except OSError:
            self._counters.send_errors += 1


_REQUESTS = frozenset(
    {
        NAT_CONNECT,
        NAT_REQUEST,
        NAT_REQUEST_MODELDEF,
        NAT_REQUEST_FRAMEOFDATA,
        NAT_DISCONNECT,
        NAT_KEEPALIVE,
        NAT_ECHOREQUEST,
    }
)


def _int32(value: int) -> int:
    """``value`` wrapped into a signed 32-bit int."""
    return (int(value) + 2**31) % 2**32 - 2**31


class _CommandProtocol(asyncio.DatagramProtocol):
    def __init__(self, server: NatNetServer) -> None:
        self._server = server

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        if self._server._closed:
            return
        try:
            self._server._handle(data, addr)
        except Exception:  # a malformed request must never stop the server
            self._server._counters.bad_datagrams += 1

    def error_received(self, exc: Exception) -> None:
        # ICMP errors from replies to clients that went away.
        self._server._counters.send_errors += 1


class _DataProtocol(asyncio.DatagramProtocol):
    def __init__(self, server: NatNetServer) -> None:
        self._server = server

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        """Nothing is expected on the sending socket."""

    def error_received(self, exc: Exception) -> None:
        self._server._counters.send_errors += 1
