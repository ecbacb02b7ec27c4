"""Decoding of the localization port (port 6; reference §B6, cflib ``crazyflie/localization.py``).

* 6:0 EXT_POSITION ``<fff>``: x, y, z (m, world frame).
* 6:1 generic ``[type][...]``: 8 EXT_POSE ``<fffffff>`` x, y, z (m), qx, qy, qz, qw;
  3 EMERGENCY_STOP and 4 EMERGENCY_STOP_WATCHDOG (no payload; deprecated, forwarded to the
  supervisor); 9 EXT_POSE_PACKED ``(<B hhh I>)*``: id, x, y, z (mm), compressed quaternion.
  Range, LPP, GNSS and Lighthouse types are recognised but not emulated.
* 6:2 EXT_POSITION_PACKED ``(<B hhh>)*``: id, x, y, z (mm).

The sim's onboard estimate is exact, so external poses are only recorded (the emulator keeps
the last one and counts them) and settle the modelled position variance (:mod:`.estimator`).
"""

from __future__ import annotations

import math
import struct
from typing import NamedTuple

from sim.crtp.commander import UnsupportedCommand, decompress_quaternion
from sim.crtp.packets import MalformedPacketError, unpack

__all__ = [
    "EmergencyStop",
    "EmergencyStopWatchdog",
    "ExternalPose",
    "decode_ext_position",
    "decode_ext_position_packed",
    "decode_localization_generic",
]

TYPE_EMERGENCY_STOP = 3
TYPE_EMERGENCY_STOP_WATCHDOG = 4
TYPE_EXT_POSE = 8
TYPE_EXT_POSE_PACKED = 9
_KNOWN_UNEMULATED = {
    0: "range_stream",
    1: "range_stream_fp16",
    2: "lps_short_lpp",
    6: "gnss_nmea",
    7: "gnss_proprietary",
    10: "lh_angle_stream",
    11: "lh_persist_data",
    12: "lh_matched_angle_stream",
}

_POSITION = struct.Struct("<fff")
_POSE = struct.Struct("<fffffff")
_POSE_PACKED_ITEM = struct.Struct("<BhhhI")
_POSITION_PACKED_ITEM = struct.Struct("<Bhhh")


class ExternalPose(NamedTuple):
    """A pose measurement the client sent.

    Attributes:
        kind: ``extpos``, ``extpose``, ``extpos_packed`` or ``extpose_packed``.
        position: world frame (m).
        quaternion_xyzw: attitude (body to world), or None for position-only kinds.
        peer_id: the item id of a packed measurement (None otherwise).
    """

    kind: str
    position: tuple[float, float, float]
    quaternion_xyzw: tuple[float, float, float, float] | None
    peer_id: int | None = None


class EmergencyStop(NamedTuple):
    """Localization-port emergency stop (deprecated path)."""


class EmergencyStopWatchdog(NamedTuple):
    """Localization-port emergency-stop keep-alive (deprecated path)."""


LocalizationMessage = (
    ExternalPose
    | EmergencyStop
    | EmergencyStopWatchdog
    | UnsupportedCommand
    | tuple[ExternalPose, ...]
)
"""What a 6:1 payload decodes to (a packed pose message is a tuple of poses)."""


def decode_ext_position(payload: bytes) -> ExternalPose:
    """Decode a 6:0 payload.

    Raises:
        MalformedPacketError: ``truncated`` or ``non_finite``.
    """
    position = unpack(_POSITION, payload)
    _check_finite(position)
    return ExternalPose("extpos", position, None)


def decode_ext_position_packed(payload: bytes) -> tuple[ExternalPose, ...]:
    """Decode a 6:2 payload: one to four (id, mm position) items.

    Raises:
        MalformedPacketError: ``truncated`` unless a whole number of items (at least one).
    """
    size = _POSITION_PACKED_ITEM.size
    if not payload or len(payload) % size:
        raise MalformedPacketError("truncated")
    items = []
    for offset in range(0, len(payload), size):
        peer, x, y, z = _POSITION_PACKED_ITEM.unpack_from(payload, offset)
        items.append(ExternalPose("extpos_packed", (x / 1000, y / 1000, z / 1000), None, peer))
    return tuple(items)


def decode_localization_generic(payload: bytes) -> LocalizationMessage:
    """Decode a 6:1 payload.

    Raises:
        MalformedPacketError: ``truncated``, ``non_finite`` or ``unknown_localization_type``.
    """
    if not payload:
        raise MalformedPacketError("truncated")
    kind = payload[0]
    if kind == TYPE_EXT_POSE:
        x, y, z, *q = unpack(_POSE, payload, 1)
        _check_finite((x, y, z, *q))
        norm = math.sqrt(sum(c * c for c in q))
        if norm < 1e-6:
            raise MalformedPacketError("zero_quaternion")
        quaternion = (q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm)
        return ExternalPose("extpose", (x, y, z), quaternion)
    if kind == TYPE_EMERGENCY_STOP:
        return EmergencyStop()
    if kind == TYPE_EMERGENCY_STOP_WATCHDOG:
        return EmergencyStopWatchdog()
    if kind == TYPE_EXT_POSE_PACKED:
        body = payload[1:]
        size = _POSE_PACKED_ITEM.size
        if not body or len(body) % size:
            raise MalformedPacketError("truncated")
        items = []
        for offset in range(0, len(body), size):
            peer, x, y, z, comp = _POSE_PACKED_ITEM.unpack_from(body, offset)
            position = (x / 1000, y / 1000, z / 1000)
            quaternion = decompress_quaternion(comp)
            items.append(ExternalPose("extpose_packed", position, quaternion, peer))
        return tuple(items)
    if kind in _KNOWN_UNEMULATED:
        return UnsupportedCommand(f"localization_{_KNOWN_UNEMULATED[kind]}")
    raise MalformedPacketError("unknown_localization_type")


def _check_finite(values: tuple[float, ...]) -> None:
    if not all(math.isfinite(v) for v in values):
        raise MalformedPacketError("non_finite")
