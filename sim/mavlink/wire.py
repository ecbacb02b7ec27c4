"""MAVLink 2 on the simulated PX4's socket, with pymavlink's own encoder and decoder.

One UDP datagram holds whole messages (as PX4 and pymavlink send them). Each datagram is
decoded on its own, so a torn or garbage one cannot corrupt the next: whatever in it is not a
valid message — bytes before a start marker, a bad checksum, an unknown message id, a message
cut short — is a :class:`Rejected` with a short reason, and the rest of the datagram is still
read. Messages are encoded with the vehicle's system id and component 1 (the autopilot).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import common as mavlink

__all__ = ["Codec", "Rejected", "mavlink"]

AUTOPILOT_COMPONENT = 1


@dataclass(frozen=True, slots=True)
class Rejected:
    """Bytes of a datagram that were not a usable message, and why (a stats key)."""

    reason: str
    size: int


class _Collect:
    """The file pymavlink writes an encoded message to."""

    def __init__(self) -> None:
        self.data = b""

    def write(self, data: bytes) -> None:
        self.data += data


class Codec:
    """Encodes this vehicle's messages and decodes datagrams from anyone.

    Args:
        system_id: the vehicle's MAVLink system id.
    """

    def __init__(self, system_id: int) -> None:
        self._out = _Collect()
        self._encoder = mavlink.MAVLink(self._out, srcSystem=system_id, srcComponent=1)
        self.system_id = system_id

    def encode(self, message: mavlink.MAVLink_message) -> bytes:
        """The datagram for one message (sequence numbers advance per vehicle)."""
        self._out.data = b""
        self._encoder.send(message)
        return self._out.data

    def decode(self, datagram: bytes) -> tuple[list[mavlink.MAVLink_message], list[Rejected]]:
        """The messages in a datagram, and what in it was not one."""
        decoder = mavlink.MAVLink(None)
        decoder.robust_parsing = True
        messages: list[mavlink.MAVLink_message] = []
        rejected: list[Rejected] = []
        try:
            parsed = decoder.parse_buffer(datagram) or []
        except (mavlink.MAVError, ValueError, IndexError) as exc:  # pymavlink raises on a few
            return [], [Rejected(_reason(str(exc)), len(datagram))]
        for message in parsed:
            if isinstance(message, mavlink.MAVLink_bad_data):
                rejected.append(Rejected(_reason(message.reason), len(message.data)))
            elif message.get_type() == "UNKNOWN" or message.get_msgId() < 0:
                rejected.append(Rejected("unknown_message", 0))
            else:
                messages.append(message)
        left = decoder.buf_len()
        if left:
            rejected.append(Rejected("truncated", left))
        return messages, rejected


def _reason(text: str) -> str:
    """pymavlink's words for a bad message as a short stats key."""
    lowered = text.lower()
    for key, words in (
        ("bad_prefix", "prefix"),
        ("bad_crc", "crc"),
        ("unknown_message", "unknown"),
        ("bad_signature", "signature"),
        ("bad_flags", "incompat"),
    ):
        if words in lowered:
            return key
    return "malformed"
