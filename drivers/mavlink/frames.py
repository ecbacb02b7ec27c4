"""The station's frames to the autopilot's and back: pure functions, no pymavlink.

The station's world is ENU-like (x, y horizontal, z up) and its bodies FLU (x forward, y left,
z up); quaternions are (x, y, z, w). PX4 wants a local frame with z down (NED, or FRD of the
mocap room: its heading is whatever the external vision says) and FRD bodies; MAVLink carries
quaternions as (w, x, y, z). The map used here is the usual ENU → NED one: north is the
station's y, east its x, down its −z. Applied to positions, velocities, accelerations,
attitudes and headings alike, it puts mocap, setpoints and telemetry in one z-down frame, which
is all the autopilot's estimator needs when external vision is its only position and heading
source (``EKF2_EV_CTRL`` with the yaw bit).

Every function has its inverse here; ``tests/drivers/test_mavlink_frames.py`` checks both
directions against vectors worked by hand.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

_HALF_SQRT2 = math.sqrt(0.5)


def enu_to_ned(v: Sequence[float]) -> Vec3:
    """A position, velocity or acceleration in the station's world → the autopilot's local."""
    x, y, z = (float(c) for c in v)
    return (y, x, -z)


def ned_to_enu(v: Sequence[float]) -> Vec3:
    """A position, velocity or acceleration in the autopilot's local frame → the station's."""
    north, east, down = (float(c) for c in v)
    return (east, north, -down)


def flu_to_frd(v: Sequence[float]) -> Vec3:
    """A body-frame vector (angular velocity, say) FLU → FRD."""
    x, y, z = (float(c) for c in v)
    return (x, -y, -z)


def frd_to_flu(v: Sequence[float]) -> Vec3:
    """A body-frame vector FRD → FLU."""
    x, y, z = (float(c) for c in v)
    return (x, -y, -z)


def quaternion_enu_to_ned(q_xyzw: Sequence[float]) -> Quat:
    """Attitude (x, y, z, w), FLU body in the ENU world → (w, x, y, z), FRD body in NED.

    The rotation is ``R_ned = M R_enu F`` with M the ENU → NED swap and F the FLU → FRD flip;
    in quaternion terms a product with the fixed quaternion of M on the left and of F on the
    right, which works out to the four sums below.
    """
    x, y, z, w = (float(c) for c in q_xyzw)
    k = _HALF_SQRT2
    return (k * (w + z), k * (x + y), k * (x - y), k * (w - z))


def quaternion_ned_to_enu(q_wxyz: Sequence[float]) -> Quat:
    """Attitude (w, x, y, z), FRD body in NED → (x, y, z, w), FLU body in the ENU world."""
    w, x, y, z = (float(c) for c in q_wxyz)
    k = _HALF_SQRT2
    return (k * (x + y), k * (x - y), k * (w - z), k * (w + z))


def wrap_angle(angle_rad: float) -> float:
    """``angle_rad`` in [−π, π)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def yaw_enu_to_ned(yaw_rad: float) -> float:
    """Heading about z up from x (the station's) → about z down from north (the autopilot's)."""
    return wrap_angle(math.pi / 2.0 - yaw_rad)


def yaw_ned_to_enu(yaw_rad: float) -> float:
    """Heading about z down from north → about z up from the station's x."""
    return wrap_angle(math.pi / 2.0 - yaw_rad)


def yaw_rate_enu_to_ned(rate_rad_s: float) -> float:
    """A yaw rate about z up → about z down."""
    return -float(rate_rad_s)


def yaw_rate_ned_to_enu(rate_rad_s: float) -> float:
    """A yaw rate about z down → about z up."""
    return -float(rate_rad_s)


def euler_of(q_wxyz: Sequence[float]) -> Vec3:
    """Roll, pitch, yaw (rad, ZYX) of a quaternion (w, x, y, z), as VISION_POSITION_ESTIMATE
    carries an attitude."""
    w, x, y, z = (float(c) for c in q_wxyz)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (roll, pitch, yaw)
