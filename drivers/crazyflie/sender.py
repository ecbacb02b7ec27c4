"""The cflib calls a vehicle's worker thread makes for each kind of mail.

Every function here may block (cflib's radio link takes a packet only when its one-slot queue
is free), so only the worker calls them.
"""

from __future__ import annotations

import math
from typing import Any

from drivers.crazyflie.setup import RESET_ESTIMATION_PARAM
from drivers.crazyflie.telemetry import clamp_wire, yaw_quaternion
from groundstation.types import Pose, Setpoint

ESTOP = ("estop",)
ARM = ("arm",)
DISARM = ("disarm",)
RESET_ESTIMATOR = ("reset_estimator",)


def takeoff_command(height_m: float, duration_s: float) -> tuple[str, float, float]:
    """The mail for a high-level take-off to ``height_m`` (absolute, m) in ``duration_s``."""
    return ("takeoff", float(height_m), float(duration_s))


def land_command(duration_s: float) -> tuple[str, float]:
    """The mail for a high-level landing (to height 0) in ``duration_s``."""
    return ("land", float(duration_s))


def send_setpoint(cf: Any, sp: Setpoint) -> bool:
    """One full-state setpoint; False (nothing sent) if any value is not finite."""
    values = (*sp.position, *sp.velocity, *sp.acceleration, sp.yaw_rad, sp.yaw_rate_rad_s)
    if not all(math.isfinite(v) for v in values):
        return False
    (yaw_rate,) = clamp_wire((sp.yaw_rate_rad_s,))
    # cflib multiplies the rates by 1000 and the firmware reads mrad/s: pass rad/s.
    cf.commander.send_full_state_setpoint(
        clamp_wire(sp.position),
        clamp_wire(sp.velocity),
        clamp_wire(sp.acceleration),
        yaw_quaternion(sp.yaw_rad),
        0.0,
        0.0,
        yaw_rate,
    )
    return True


def send_pose(cf: Any, pose: Pose, with_orientation: bool) -> bool:
    """One mocap pose for the onboard estimator (extpose, or extpos without orientation)."""
    x, y, z = (float(v) for v in pose.position)
    if with_orientation:
        qx, qy, qz, qw = (float(v) for v in pose.quaternion_xyzw)
        cf.extpos.send_extpose(x, y, z, qx, qy, qz, qw)
    else:
        cf.extpos.send_extpos(x, y, z)
    return True


def send_command(cf: Any, command: tuple[Any, ...]) -> bool:
    """Emergency stop, estimator reset, arm, disarm, take-off or land; False if unknown."""
    match command:
        case ("estop",):
            cf.supervisor.send_emergency_stop()
        case ("reset_estimator",):
            cf.param.set_value(RESET_ESTIMATION_PARAM, 1)
        case ("arm",):
            cf.supervisor.send_arming_request(True)
        case ("disarm",):
            cf.supervisor.send_arming_request(False)
        case ("takeoff", height_m, duration_s):
            # Relax the low-level priority, then give the high-level commander its goal at once:
            # after a notify-stop alone the planner idles with its null setpoint (motors off).
            cf.commander.send_notify_setpoint_stop()
            cf.high_level_commander.takeoff(height_m, duration_s, yaw=None)
        case ("land", duration_s):
            cf.commander.send_notify_setpoint_stop()
            cf.high_level_commander.land(0.0, duration_s, yaw=None)
        case _:
            return False
    return True
