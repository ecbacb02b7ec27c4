"""CRTP packets as carried by cflib's ``udp://`` driver: one packet per datagram.

Wire format (reference ``crazyflie-crtp.md`` §B1, §B2): byte 0 is the CRTP header
``port << 4 | link bits (0x0C) | channel``, bytes 1..30 the payload. There is no checksum and no
framing. cflib sets the two link bits, the firmware's ``CRTP_HEADER`` leaves them clear; the
header is therefore parsed with masks and replies use the firmware form.

A header whose ``0xF3`` bits are all set (port 15, channel 3, e.g. ``0xFF``) is a *null
packet*: the radio's keep-alive, and the probe cflib's UDP ``scan_interface`` sends.
"""

from __future__ import annotations

import enum
import struct
from typing import NamedTuple

__all__ = [
    "MAX_PAYLOAD",
    "NULL_PACKET",
    "MalformedPacketError",
    "Packet",
    "Port",
    "decode",
    "encode",
    "is_null_header",
    "unpack",
]

MAX_PAYLOAD = 30
"""Largest CRTP payload (bytes); a datagram is at most 31 bytes."""

NULL_PACKET = b"\xff"
"""The null packet; sent back to answer a null packet (reference §B1 scan, §B10.1)."""


class Port(enum.IntEnum):
    """CRTP ports (cflib ``crtp/crtpstack.py`` ``CRTPPort``)."""

    CONSOLE = 0x0
    PARAM = 0x2
    COMMANDER = 0x3
    MEM = 0x4
    LOGGING = 0x5
    LOCALIZATION = 0x6
    GENERIC_SETPOINT = 0x7
    HIGH_LEVEL = 0x8
    SUPERVISOR = 0x9
    PLATFORM = 0xD
    LINK = 0xF


class MalformedPacketError(ValueError):
    """A datagram or payload that cannot be acted on; ``reason`` is a short stats key."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


class Packet(NamedTuple):
    """One decoded CRTP packet.

    Attributes:
        header: the raw header byte.
        port: 0..15.
        channel: 0..3.
        payload: the bytes after the header (0..30).
    """

    header: int
    port: int
    channel: int
    payload: bytes


def is_null_header(header: int) -> bool:
    """Whether ``header`` marks a null packet (port 15, channel 3, any link bits)."""
    return header & 0xF3 == 0xF3


def decode(datagram: bytes) -> Packet:
    """Split one UDP datagram into header fields and payload.

    Raises:
        MalformedPacketError: ``empty`` for a zero-length datagram, ``oversize`` beyond 31 bytes.
    """
    if not datagram:
        raise MalformedPacketError("empty")
    if len(datagram) > MAX_PAYLOAD + 1:
        raise MalformedPacketError("oversize")
    header = datagram[0]
    return Packet(header, header >> 4, header & 0x03, bytes(datagram[1:]))


def encode(port: int, channel: int, payload: bytes = b"") -> bytes:
    """One datagram: the firmware-form header (link bits clear) and ``payload``.

    Raises:
        ValueError: if the payload exceeds 30 bytes (a programming error, not a wire error).
    """
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"CRTP payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    return bytes(((port & 0x0F) << 4 | (channel & 0x03),)) + payload


def unpack(layout: struct.Struct, payload: bytes, offset: int = 0) -> tuple:
    """``layout.unpack_from(payload, offset)``, with a short payload as ``MalformedPacketError``.

    Extra trailing bytes are allowed, as the firmware reads fixed structs from its buffer.

    Raises:
        MalformedPacketError: ``truncated`` if fewer than ``layout.size`` bytes follow ``offset``.
    """
    if len(payload) - offset < layout.size:
        raise MalformedPacketError("truncated")
    return layout.unpack_from(payload, offset)
