"""Decoding of the setpoint ports: generic setpoints (7:0), meta commands (7:1), legacy RPYT
(3:0) and the high-level commander (8:0). Pure functions from payload to a typed command.

Byte layouts (little-endian), reference §B4 and §B6, cflib 0.1.34 ``crazyflie/commander.py`` and
``crazyflie/high_level_commander.py``:

* 7:0 ``[type u8][...]``: 0 STOP (no payload); 6 FULL_STATE ``<9h I 3h>``: position (mm),
  velocity (mm/s), acceleration (mm/s²), compressed quaternion (x, y, z, w), roll/pitch/yaw
  rates (mrad/s; cflib multiplies whatever it is given by 1000, so pass rad/s); 7 POSITION
  ``<ffff>``: x, y, z (m), yaw (deg). Other types (velocity, z-distance, hover, manual) are
  recognised but not emulated.
* 7:1 ``[0, remainValidMillisecs u32]``: notify setpoint stop.
* 3:0 ``<fffH>``: roll (deg), pitch (deg, cflib sends −pitch), yaw rate (deg/s), thrust (u16).
* 8:0 ``[cmd u8][...]``: 0 SET_GROUP_MASK ``<B>``; 3 STOP ``<B>`` mask; 4 GO_TO ``<BBfffff>``
  (mask, relative, x, y, z [m], yaw [rad], duration [s]); 7 TAKEOFF_2 / 8 LAND_2
  ``<Bff?f>`` (mask, absolute height [m], yaw [rad], useCurrentYaw, duration [s]); 12 GO_TO_2
  ``<BBBfffff>`` (mask, relative, linear, x, y, z, yaw, duration). Trajectories, spirals and
  the velocity take-off/land variants are recognised but not emulated.

Compressed quaternion (reference §B5, firmware ``quatcompress.h``): bits 31-30 hold the index
of the largest-magnitude component (its sign made positive); the other three follow in index
order, 10 bits each: a sign bit and a 9-bit magnitude in units of (1/√2)/511. The largest
component is recovered from the unit norm.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from typing import NamedTuple, TypeVar

from sim.crtp.packets import MalformedPacketError, unpack

__all__ = [
    "FullStateSetpoint",
    "GoTo",
    "HighLevelStop",
    "Land",
    "NotifySetpointStop",
    "PositionSetpoint",
    "Rpyt",
    "SetGroupMask",
    "StopSetpoint",
    "Takeoff",
    "UnsupportedCommand",
    "decode_generic_setpoint",
    "decode_high_level",
    "decode_meta",
    "decode_rpyt",
    "decompress_quaternion",
]

Vec3 = tuple[float, float, float]
_Floats = TypeVar("_Floats", bound=Sequence[float])

TYPE_STOP = 0
TYPE_FULL_STATE = 6
TYPE_POSITION = 7
_KNOWN_UNEMULATED_SETPOINTS = {
    1: "velocity_world_legacy",
    2: "zdistance_legacy",
    3: "cppm_emu",
    4: "altitude_hold",
    5: "hover_legacy",
    8: "velocity_world",
    9: "zdistance",
    10: "hover",
    11: "manual",
}

META_NOTIFY_SETPOINT_STOP = 0

HL_SET_GROUP_MASK = 0
HL_STOP = 3
HL_GO_TO = 4
HL_TAKEOFF_2 = 7
HL_LAND_2 = 8
HL_GO_TO_2 = 12
_KNOWN_UNEMULATED_HL = {
    1: "takeoff_legacy",
    2: "land_legacy",
    5: "start_trajectory",
    6: "define_trajectory",
    9: "takeoff_with_velocity",
    10: "land_with_velocity",
    11: "spiral",
    13: "start_trajectory_2",
}

_FULL_STATE = struct.Struct("<9hI3h")
_FOUR_FLOATS = struct.Struct("<ffff")
_NOTIFY = struct.Struct("<I")
_RPYT = struct.Struct("<fffH")
_MASK = struct.Struct("<B")
_TAKEOFF_LAND_2 = struct.Struct("<Bff?f")
_GO_TO = struct.Struct("<BBfffff")
_GO_TO_2 = struct.Struct("<BBBfffff")

_MAG_MASK = (1 << 9) - 1
_MAG_SCALE = math.sqrt(0.5) / _MAG_MASK


# --- commands ---------------------------------------------------------------------------------


class StopSetpoint(NamedTuple):
    """Generic STOP: motors off, low-level priority."""


class FullStateSetpoint(NamedTuple):
    """Generic FULL_STATE, scaled to SI.

    Attributes:
        position: world frame (m), from mm.
        velocity: world frame (m/s), from mm/s.
        acceleration: world frame (m/s²), from mm/s².
        quaternion_xyzw: desired attitude, body to world, unit norm.
        body_rates_rad_s: roll, pitch, yaw rates (rad/s), from mrad/s.
    """

    position: Vec3
    velocity: Vec3
    acceleration: Vec3
    quaternion_xyzw: tuple[float, float, float, float]
    body_rates_rad_s: Vec3

    @property
    def yaw_rad(self) -> float:
        """Heading of the quaternion about world z (rad); what the Mellinger controller uses."""
        x, y, z, w = self.quaternion_xyzw
        return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class PositionSetpoint(NamedTuple):
    """Generic POSITION: world-frame position (m) and yaw (deg, as on the wire)."""

    x: float
    y: float
    z: float
    yaw_deg: float


class NotifySetpointStop(NamedTuple):
    """Meta NOTIFY_SETPOINT_STOP; the firmware ignores ``remain_valid_ms``."""

    remain_valid_ms: int


class Rpyt(NamedTuple):
    """Legacy RPYT setpoint: angles (deg) and yaw rate (deg/s) as sent; thrust in PWM units."""

    roll_deg: float
    pitch_deg: float
    yaw_rate_deg_s: float
    thrust: int


class SetGroupMask(NamedTuple):
    """High-level SET_GROUP_MASK."""

    group_mask: int


class HighLevelStop(NamedTuple):
    """High-level STOP: planner idle, motors off."""

    group_mask: int


class Takeoff(NamedTuple):
    """High-level TAKEOFF_2 to an absolute height (m) over ``duration_s``; yaw (rad)."""

    group_mask: int
    height_m: float
    yaw_rad: float
    use_current_yaw: bool
    duration_s: float


class Land(NamedTuple):
    """High-level LAND_2 to an absolute height (m) over ``duration_s``; yaw (rad)."""

    group_mask: int
    height_m: float
    yaw_rad: float
    use_current_yaw: bool
    duration_s: float


class GoTo(NamedTuple):
    """High-level GO_TO / GO_TO_2: world-frame goal (m) and yaw (rad), or offsets if relative."""

    group_mask: int
    relative: bool
    linear: bool
    x: float
    y: float
    z: float
    yaw_rad: float
    duration_s: float


class UnsupportedCommand(NamedTuple):
    """A well-formed command of a kind the emulator recognises but does not emulate."""

    kind: str


GenericSetpoint = StopSetpoint | FullStateSetpoint | PositionSetpoint | UnsupportedCommand
HighLevelCommand = SetGroupMask | HighLevelStop | Takeoff | Land | GoTo | UnsupportedCommand


# --- decoders ---------------------------------------------------------------------------------


def decompress_quaternion(comp: int) -> tuple[float, float, float, float]:
    """Decode a 32-bit compressed quaternion into (x, y, z, w) (reference §B5)."""
    largest = (comp >> 30) & 0x3
    q = [0.0, 0.0, 0.0, 0.0]
    sum_squares = 0.0
    for i in (3, 2, 1, 0):
        if i == largest:
            continue
        magnitude = (comp & _MAG_MASK) * _MAG_SCALE
        negative = (comp >> 9) & 0x1
        comp >>= 10
        q[i] = -magnitude if negative else magnitude
        sum_squares += q[i] * q[i]
    q[largest] = math.sqrt(max(0.0, 1.0 - sum_squares))
    return q[0], q[1], q[2], q[3]


def decode_generic_setpoint(payload: bytes) -> GenericSetpoint:
    """Decode a port 7 channel 0 payload.

    Raises:
        MalformedPacketError: ``truncated`` payloads, ``unknown_setpoint_type``, non-finite floats.
    """
    if not payload:
        raise MalformedPacketError("truncated")
    kind = payload[0]
    if kind == TYPE_STOP:
        return StopSetpoint()
    if kind == TYPE_FULL_STATE:
        raw = unpack(_FULL_STATE, payload, 1)
        mm = [v / 1000.0 for v in raw[:9]]
        rates = tuple(v / 1000.0 for v in raw[10:])
        return FullStateSetpoint(
            (mm[0], mm[1], mm[2]),
            (mm[3], mm[4], mm[5]),
            (mm[6], mm[7], mm[8]),
            decompress_quaternion(raw[9]),
            (rates[0], rates[1], rates[2]),
        )
    if kind == TYPE_POSITION:
        return PositionSetpoint(*_finite(unpack(_FOUR_FLOATS, payload, 1)))
    if kind in _KNOWN_UNEMULATED_SETPOINTS:
        return UnsupportedCommand(f"setpoint_{_KNOWN_UNEMULATED_SETPOINTS[kind]}")
    raise MalformedPacketError("unknown_setpoint_type")


def decode_meta(payload: bytes) -> NotifySetpointStop:
    """Decode a port 7 channel 1 payload.

    Raises:
        MalformedPacketError: ``truncated`` or ``unknown_meta_type``.
    """
    if not payload:
        raise MalformedPacketError("truncated")
    if payload[0] != META_NOTIFY_SETPOINT_STOP:
        raise MalformedPacketError("unknown_meta_type")
    return NotifySetpointStop(*unpack(_NOTIFY, payload, 1))


def decode_rpyt(payload: bytes) -> Rpyt:
    """Decode a port 3 channel 0 payload.

    Raises:
        MalformedPacketError: ``truncated`` or ``non_finite``.
    """
    roll, pitch, yaw_rate, thrust = unpack(_RPYT, payload)
    _finite((roll, pitch, yaw_rate))
    return Rpyt(roll, pitch, yaw_rate, thrust)


def decode_high_level(payload: bytes) -> HighLevelCommand:
    """Decode a port 8 channel 0 payload.

    Raises:
        MalformedPacketError: ``truncated``, ``unknown_hl_command`` or ``non_finite``.
    """
    if not payload:
        raise MalformedPacketError("truncated")
    command = payload[0]
    if command == HL_SET_GROUP_MASK:
        return SetGroupMask(*unpack(_MASK, payload, 1))
    if command == HL_STOP:
        return HighLevelStop(*unpack(_MASK, payload, 1))
    if command in (HL_TAKEOFF_2, HL_LAND_2):
        mask, height, yaw, use_current, duration = unpack(_TAKEOFF_LAND_2, payload, 1)
        _finite((height, yaw, duration))
        cls = Takeoff if command == HL_TAKEOFF_2 else Land
        return cls(mask, height, yaw, use_current, duration)
    if command == HL_GO_TO:
        mask, relative, *goal = unpack(_GO_TO, payload, 1)
        return GoTo(mask, bool(relative), False, *_finite(goal))
    if command == HL_GO_TO_2:
        mask, relative, linear, *goal = unpack(_GO_TO_2, payload, 1)
        return GoTo(mask, bool(relative), bool(linear), *_finite(goal))
    if command in _KNOWN_UNEMULATED_HL:
        return UnsupportedCommand(f"hl_{_KNOWN_UNEMULATED_HL[command]}")
    raise MalformedPacketError("unknown_hl_command")


def _finite(values: _Floats) -> _Floats:
    """``values`` unchanged if every element is finite, else ``MalformedPacketError``."""
    if not all(math.isfinite(v) for v in values):
        raise MalformedPacketError("non_finite")
    return values
