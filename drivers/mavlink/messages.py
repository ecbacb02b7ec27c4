"""The MAVLink the driver sends, built from the station's values, and the words for replies.

Pure: each function returns a pymavlink message object (or a plain value); sending is the
vehicle's business. Frames are converted here (:mod:`.frames`), so everything the station
passes in is in its world (ENU-like, z up) and everything built is z down.

* setpoints: SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED with position, velocity,
  acceleration and yaw used, yaw rate ignored (type_mask 2048 = YAW_RATE_IGNORE);
* mocap: ODOMETRY (frame MAV_FRAME_LOCAL_FRD, child MAV_FRAME_BODY_FRD, estimator VISION —
  PX4's EKF2 does not fuse estimator type MOCAP — velocity and covariances unknown: NaN) or
  VISION_POSITION_ESTIMATE (Euler angles, covariance unknown);
* commands: COMMAND_LONG for DO_SET_MODE (param1 MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, param2 the
  PX4 main mode, param3 the sub mode: not the packed heartbeat word), COMPONENT_ARM_DISARM
  (param2 21196 forces a disarm: the emergency stop), SET_MESSAGE_INTERVAL;
* replies: MAV_RESULT and PX4 mode words for people; PX4's bytewise integer parameters.
"""

from __future__ import annotations

import math
import os
import struct
from dataclasses import dataclass

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import common as mavlink

from drivers.mavlink.frames import (
    enu_to_ned,
    euler_of,
    quaternion_enu_to_ned,
    yaw_enu_to_ned,
)
from groundstation.types import Pose, Setpoint

SETPOINT_TYPE_MASK = mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
"""Position, velocity and acceleration feed-forward and yaw used; yaw rate ignored (2048)."""
FORCE_DISARM = 21196
"""COMPONENT_ARM_DISARM param2 that disarms whatever the vehicle is doing."""
PX4_OFFBOARD = (6, 0)
"""PX4's OFFBOARD: main mode 6, no sub mode."""

_NAN = math.nan
_NAN_COVARIANCE = [_NAN] + [0.0] * 20
_PX4_MODES = {
    1: "MANUAL",
    2: "ALTCTL",
    3: "POSCTL",
    5: "ACRO",
    6: "OFFBOARD",
    7: "STABILIZED",
    8: "RATTITUDE",
}
_PX4_AUTO = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND", 7: "RTGS"}
_RESULTS = {
    mavlink.MAV_RESULT_ACCEPTED: "accepted",
    mavlink.MAV_RESULT_TEMPORARILY_REJECTED: "temporarily rejected",
    mavlink.MAV_RESULT_DENIED: "denied",
    mavlink.MAV_RESULT_UNSUPPORTED: "unsupported",
    mavlink.MAV_RESULT_FAILED: "failed",
    mavlink.MAV_RESULT_IN_PROGRESS: "in progress",
}


@dataclass(frozen=True, slots=True)
class Target:
    """Where a message goes: the vehicle's system and component ids."""

    system: int
    component: int


def setpoint_message(
    sp: Setpoint, target: Target, time_boot_ms: int
) -> mavlink.MAVLink_set_position_target_local_ned_message | None:
    """The position target for a full-state setpoint; None if any value is not finite."""
    values = (*sp.position, *sp.velocity, *sp.acceleration, sp.yaw_rad)
    if not all(math.isfinite(float(v)) for v in values):
        return None
    x, y, z = enu_to_ned(sp.position)
    vx, vy, vz = enu_to_ned(sp.velocity)
    ax, ay, az = enu_to_ned(sp.acceleration)
    return mavlink.MAVLink_set_position_target_local_ned_message(
        time_boot_ms & 0xFFFFFFFF,
        target.system,
        target.component,
        mavlink.MAV_FRAME_LOCAL_NED,
        SETPOINT_TYPE_MASK,
        x, y, z, vx, vy, vz, ax, ay, az,
        yaw_enu_to_ned(sp.yaw_rad),
        0.0,
    )  # fmt: skip


def odometry_message(pose: Pose, time_usec: int, reset_counter: int) -> mavlink.MAVLink_message:
    """A mocap pose as ODOMETRY for PX4's EKF2 (external vision)."""
    x, y, z = enu_to_ned(pose.position)
    q = quaternion_enu_to_ned(pose.quaternion_xyzw)
    return mavlink.MAVLink_odometry_message(
        time_usec,
        mavlink.MAV_FRAME_LOCAL_FRD,
        mavlink.MAV_FRAME_BODY_FRD,
        x, y, z, list(q),
        _NAN, _NAN, _NAN, _NAN, _NAN, _NAN,
        _NAN_COVARIANCE, _NAN_COVARIANCE,
        reset_counter & 0xFF,
        mavlink.MAV_ESTIMATOR_TYPE_VISION,
        0,
    )  # fmt: skip


def vision_position_message(
    pose: Pose, time_usec: int, reset_counter: int
) -> mavlink.MAVLink_message:
    """A mocap pose as VISION_POSITION_ESTIMATE (48 bytes: for slow radios)."""
    x, y, z = enu_to_ned(pose.position)
    roll, pitch, yaw = euler_of(quaternion_enu_to_ned(pose.quaternion_xyzw))
    return mavlink.MAVLink_vision_position_estimate_message(
        time_usec, x, y, z, roll, pitch, yaw, _NAN_COVARIANCE, reset_counter & 0xFF
    )


def command_message(
    target: Target, command: int, *params: float
) -> mavlink.MAVLink_command_long_message:
    """COMMAND_LONG with up to seven params (the rest 0)."""
    padded = [float(p) for p in params] + [0.0] * (7 - len(params))
    return mavlink.MAVLink_command_long_message(
        target.system, target.component, command, 0, *padded
    )


def set_mode_params(main: int, sub: int) -> tuple[float, float, float]:
    """DO_SET_MODE's params 1-3 for a PX4 mode (the flag, then main and sub separately)."""
    return (float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub))


def gcs_heartbeat() -> mavlink.MAVLink_heartbeat_message:
    """The station's heartbeat: a ground station with no autopilot, active."""
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
    )


def px4_mode(custom_mode: int) -> tuple[int, int]:
    """(main, sub) of a PX4 heartbeat's custom_mode."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


def px4_mode_name(custom_mode: int) -> str:
    """PX4's name of the mode (``OFFBOARD``, ``AUTO.LAND``); ``MODE m.s`` when unknown."""
    main, sub = px4_mode(custom_mode)
    if main == 4 and sub in _PX4_AUTO:
        return f"AUTO.{_PX4_AUTO[sub]}"
    return _PX4_MODES.get(main, f"MODE {main}.{sub}")


def result_words(result: int) -> str:
    """A COMMAND_ACK result in words."""
    return _RESULTS.get(result, f"result {result}")


def param_value(wire: float, param_type: int) -> float:
    """A PARAM_VALUE's value: PX4 sends INT32 parameters bytewise in the float field."""
    if param_type == mavlink.MAV_PARAM_TYPE_INT32:
        return float(struct.unpack("<i", struct.pack("<f", wire))[0])
    return float(wire)
