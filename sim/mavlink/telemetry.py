"""The simulated PX4's telemetry: which messages stream how often, and what they say.

:class:`Streams` holds the interval of every message the vehicle can stream, changed by
MAV_CMD_SET_MESSAGE_INTERVAL (param2: µs; −1 off; 0 back to the default) and read by
:meth:`Streams.due`. By default only HEARTBEAT (1 Hz) and SYS_STATUS (1 Hz) stream; a client
asks for the rest. Rates above the emulator's poll rate (the mocap's, 120 Hz) are capped by it.

:func:`build` makes one message from a :class:`Snapshot` of the vehicle. Frames: positions,
velocities and attitude in EKF2's local frame (z down, :mod:`.estimator`), bodies FRD,
quaternions (w, x, y, z). LOCAL_POSITION_NED only while the local position is valid (PX4 does
not stream an invalid one). ATTITUDE_TARGET's ``thrust`` is the collective thrust as a fraction
of the vehicle's maximum.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from sim.mavlink.estimator import LocalFrame
from sim.mavlink.wire import mavlink

__all__ = ["DEFAULT_INTERVALS_S", "STREAMABLE", "Snapshot", "Streams", "build"]

HEARTBEAT, SYS_STATUS, ATTITUDE_QUATERNION, LOCAL_POSITION_NED = 0, 1, 31, 32
ATTITUDE_TARGET, POSITION_TARGET_LOCAL_NED, ESTIMATOR_STATUS, EXTENDED_SYS_STATE = 83, 85, 230, 245
STREAMABLE = (
    HEARTBEAT,
    SYS_STATUS,
    ATTITUDE_QUATERNION,
    LOCAL_POSITION_NED,
    ATTITUDE_TARGET,
    POSITION_TARGET_LOCAL_NED,
    ESTIMATOR_STATUS,
    EXTENDED_SYS_STATE,
)
DEFAULT_INTERVALS_S = {HEARTBEAT: 1.0, SYS_STATUS: 1.0}
"""Streams on at boot (s); every other streamable message is off until asked for."""

MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4 = 2, 12
MAV_STATE_STANDBY, MAV_STATE_ACTIVE, MAV_STATE_CRITICAL = 3, 4, 5
CUSTOM_MODE_ENABLED, SAFETY_ARMED = 1, 128
LANDED_ON_GROUND, LANDED_IN_AIR = 1, 2
ESTIMATOR_FLAGS_VALID = 1 | 2 | 4 | 8 | 32  # attitude, velocities, rel. horizontal, vertical
ESTIMATOR_FLAGS_NO_POSITION = 1 | 128  # attitude only, constant position mode
POSITION_TARGET_MASK = 2048  # position, velocity, acceleration, yaw


class Streams:
    """Per message id, its interval (s) and when it was last sent."""

    def __init__(self) -> None:
        self._interval: dict[int, float] = dict(DEFAULT_INTERVALS_S)
        self._next: dict[int, float] = {}

    def set_interval(self, message_id: int, interval_us: float) -> bool:
        """Apply SET_MESSAGE_INTERVAL; False for a message this vehicle does not stream."""
        if message_id not in STREAMABLE or not math.isfinite(interval_us):
            return False
        if interval_us < 0:
            self._interval.pop(message_id, None)
        elif interval_us == 0:
            default = DEFAULT_INTERVALS_S.get(message_id)
            if default is None:
                self._interval.pop(message_id, None)
            else:
                self._interval[message_id] = default
        else:
            self._interval[message_id] = interval_us * 1e-6
        return True

    def interval_s(self, message_id: int) -> float | None:
        """The message's interval (s), None when it does not stream."""
        return self._interval.get(message_id)

    def due(self, now_s: float) -> list[int]:
        """The messages to send now. Sends keep to their interval's grid, so a poll rate that
        is not a multiple of it still gives the asked rate on average."""
        due = []
        for message_id, interval in self._interval.items():
            next_s = self._next.get(message_id)
            if next_s is None or now_s >= next_s - 1e-9:
                late = next_s is None or now_s - next_s > interval
                self._next[message_id] = (now_s if late else next_s) + interval
                due.append(message_id)
        return due


@dataclass(frozen=True, slots=True)
class Snapshot:
    """What the telemetry reports of one vehicle at one instant.

    Attributes:
        time_boot_ms: milliseconds since the vehicle booted.
        custom_mode, armed, failsafe, landed: the commander's state.
        position_valid: the local position is valid.
        frame: EKF2's local frame against the world.
        position, velocity: world frame (m, m/s). quaternion_xyzw: attitude, FLU body → world.
        angular_velocity_flu: body rates (rad/s). thrust_fraction: collective / maximum.
        battery_v: voltage (V). target: the setpoint in the local frame, if any
            (position, velocity, acceleration, yaw).
    """

    time_boot_ms: int
    custom_mode: int
    armed: bool
    failsafe: bool
    landed: bool
    position_valid: bool
    frame: LocalFrame
    position: Sequence[float]
    velocity: Sequence[float]
    quaternion_xyzw: Sequence[float]
    angular_velocity_flu: Sequence[float]
    thrust_fraction: float
    battery_v: float
    target: tuple[Sequence[float], Sequence[float], Sequence[float], float] | None = None


def build(message_id: int, snap: Snapshot) -> mavlink.MAVLink_message | None:
    """The message ``message_id`` now; None when there is nothing to say (an invalid position)."""
    t = snap.time_boot_ms
    if message_id == HEARTBEAT:
        base = CUSTOM_MODE_ENABLED | (SAFETY_ARMED if snap.armed else 0)
        state = (
            MAV_STATE_CRITICAL
            if snap.failsafe
            else (MAV_STATE_ACTIVE if snap.armed else MAV_STATE_STANDBY)
        )
        return mavlink.MAVLink_heartbeat_message(
            MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, base, snap.custom_mode, state, 3
        )
    if message_id == SYS_STATUS:
        millivolts = round(snap.battery_v * 1000.0)
        return mavlink.MAVLink_sys_status_message(0, 0, 0, 0, millivolts, -1, -1, 0, 0, 0, 0, 0, 0)
    q = local_quaternion(snap.frame, snap.quaternion_xyzw)
    if message_id == ATTITUDE_QUATERNION:
        roll_rate, pitch_rate, yaw_rate = snap.angular_velocity_flu
        return mavlink.MAVLink_attitude_quaternion_message(
            t, *q, roll_rate, -pitch_rate, -yaw_rate, [0.0] * 4
        )
    if message_id == LOCAL_POSITION_NED:
        if not snap.position_valid:
            return None
        x, y, z = snap.frame.to_local(snap.position)
        vx, vy, vz = snap.frame.rotate_to_local(snap.velocity)
        return mavlink.MAVLink_local_position_ned_message(t, x, y, z, vx, vy, vz)
    if message_id == ATTITUDE_TARGET:
        thrust = min(1.0, max(0.0, snap.thrust_fraction))
        return mavlink.MAVLink_attitude_target_message(t, 0, list(q), 0.0, 0.0, 0.0, thrust)
    if message_id == POSITION_TARGET_LOCAL_NED:
        if snap.target is None:
            return None
        (x, y, z), (vx, vy, vz), (ax, ay, az), yaw = snap.target
        return mavlink.MAVLink_position_target_local_ned_message(
            t, 1, POSITION_TARGET_MASK, x, y, z, vx, vy, vz, ax, ay, az, yaw, 0.0
        )
    if message_id == ESTIMATOR_STATUS:
        flags = ESTIMATOR_FLAGS_VALID if snap.position_valid else ESTIMATOR_FLAGS_NO_POSITION
        return mavlink.MAVLink_estimator_status_message(t * 1000, flags, 0, 0, 0, 0, 0, 0, 0, 0)
    if message_id == EXTENDED_SYS_STATE:
        landed = LANDED_ON_GROUND if snap.landed or not snap.armed else LANDED_IN_AIR
        return mavlink.MAVLink_extended_sys_state_message(0, landed)
    return None


def _multiply(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    """Hamilton product of quaternions (w, x, y, z)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


_FLIP = (0.0, 1.0, 0.0, 0.0)  # a half turn about x: z up ↔ z down, FLU ↔ FRD


def local_quaternion(
    frame: LocalFrame, q_xyzw: Sequence[float]
) -> tuple[float, float, float, float]:
    """The attitude (x, y, z, w), FLU body → world, as (w, x, y, z), FRD body → local frame.

    R_local = Rz(δ) · flip · R_world · flip (the body axes flip as the world's do).
    """
    x, y, z, w = q_xyzw
    half = 0.5 * frame.delta_rad
    rz = (math.cos(half), 0.0, 0.0, math.sin(half))
    q = _multiply(_multiply(rz, _FLIP), _multiply((w, x, y, z), _FLIP))
    return q if q[0] >= 0.0 else (-q[0], -q[1], -q[2], -q[3])
