"""What a MAVLink vehicle's telemetry says, as an immutable snapshot, and the estimator check.

:class:`Telemetry` is replaced whole by the receiver thread for each message it folds in
(:func:`fold`), so the station's thread reads a consistent value without a lock. Frames: the
snapshot keeps the autopilot's local position as sent (NED, m) and converts only what the
station reads (:meth:`Telemetry.position_enu`).

:class:`EstimateSettling` is the pre-flight check: since the last estimator reset, the
vehicle's own local position must have agreed with the mocap pose last forwarded to it (in its
frame) for ``samples`` LOCAL_POSITION_NED messages in a row, with the estimator's flags saying
its horizontal and vertical position are valid. A vehicle fusing the mocap in another frame
(or not at all) never settles, and the station does not arm it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from drivers.mavlink.frames import ned_to_enu
from drivers.mavlink.messages import mavlink, px4_mode_name
from drivers.settling import Settling

POSITION_FLAGS = mavlink.ESTIMATOR_POS_HORIZ_REL | mavlink.ESTIMATOR_POS_VERT_ABS
"""ESTIMATOR_STATUS flags of a valid local position (horizontal relative, vertical)."""
_IN_AIR = (
    mavlink.MAV_LANDED_STATE_IN_AIR,
    mavlink.MAV_LANDED_STATE_TAKEOFF,
    mavlink.MAV_LANDED_STATE_LANDING,
)


@dataclass(frozen=True, slots=True)
class Telemetry:
    """The latest of each telemetry message (nan / None until it came).

    Attributes:
        armed: HEARTBEAT base_mode's MAV_MODE_FLAG_SAFETY_ARMED.
        custom_mode: HEARTBEAT's custom_mode (PX4: main << 16 | sub << 24).
        autopilot: HEARTBEAT's MAV_AUTOPILOT.
        position_ned, velocity_ned: LOCAL_POSITION_NED (m, m/s), None until it came.
        quaternion_wxyz: ATTITUDE_QUATERNION (FRD body → local).
        estimator_flags: ESTIMATOR_STATUS flags, None until it came.
        landed_state: EXTENDED_SYS_STATE's MAV_LANDED_STATE, None until it came.
        battery_v: SYS_STATUS voltage (V).
        thrust_fraction: ATTITUDE_TARGET collective thrust, 0–1 of the maximum.
        status_text: the last STATUSTEXT.
    """

    armed: bool = False
    custom_mode: int = 0
    autopilot: int = mavlink.MAV_AUTOPILOT_INVALID
    position_ned: tuple[float, float, float] | None = None
    velocity_ned: tuple[float, float, float] | None = None
    quaternion_wxyz: tuple[float, float, float, float] | None = None
    estimator_flags: int | None = None
    landed_state: int | None = None
    battery_v: float = math.nan
    thrust_fraction: float = math.nan
    status_text: str = ""

    @property
    def mode(self) -> str:
        """The flight mode's PX4 name."""
        return px4_mode_name(self.custom_mode) if self.custom_mode else ""

    @property
    def in_air(self) -> bool:
        """Taking off, flying or landing (EXTENDED_SYS_STATE); False until it came."""
        return self.landed_state in _IN_AIR

    @property
    def position_valid(self) -> bool:
        flags = self.estimator_flags
        return flags is not None and flags & POSITION_FLAGS == POSITION_FLAGS

    def position_enu(self) -> tuple[float, float, float] | None:
        """The vehicle's own position estimate in the station's world (m)."""
        p = self.position_ned
        return None if p is None else ned_to_enu(p)


def fold(telemetry: Telemetry, message: Any) -> Telemetry:
    """The snapshot with one message folded in (unchanged for other message types)."""
    kind = message.get_type()
    if kind == "HEARTBEAT":
        return replace(
            telemetry,
            armed=bool(message.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED),
            custom_mode=int(message.custom_mode),
            autopilot=int(message.autopilot),
        )
    if kind == "LOCAL_POSITION_NED":
        return replace(
            telemetry,
            position_ned=(message.x, message.y, message.z),
            velocity_ned=(message.vx, message.vy, message.vz),
        )
    if kind == "ATTITUDE_QUATERNION":
        q = (message.q1, message.q2, message.q3, message.q4)
        return replace(telemetry, quaternion_wxyz=q)
    if kind == "ESTIMATOR_STATUS":
        return replace(telemetry, estimator_flags=int(message.flags))
    if kind == "EXTENDED_SYS_STATE":
        return replace(telemetry, landed_state=int(message.landed_state))
    if kind == "SYS_STATUS":
        mv = message.voltage_battery
        return replace(telemetry, battery_v=math.nan if mv in (0, 0xFFFF) else mv / 1000.0)
    if kind == "ATTITUDE_TARGET":
        return replace(telemetry, thrust_fraction=float(message.thrust))
    if kind == "STATUSTEXT":
        text = message.text
        text = text.decode(errors="replace") if isinstance(text, bytes) else str(text)
        return replace(telemetry, status_text=text.rstrip("\0"))
    return telemetry


class EstimateSettling(Settling):
    """Whether the vehicle's estimate has settled on the mocap since the last reset
    (:class:`drivers.settling.Settling` over its LOCAL_POSITION_NED messages).

    Args:
        clock: monotonic time (s).
        tolerance_m: largest distance between its estimate and the forwarded pose (m).
        samples: consecutive agreeing messages needed.
        ignore_s: messages this soon after a reset are not counted (they may predate it).
    """

    def __init__(
        self,
        clock: Callable[[], float],
        tolerance_m: float = 0.05,
        samples: int = 10,
        ignore_s: float = 0.15,
    ) -> None:
        super().__init__(clock, samples, ignore_s)
        self.tolerance_m = tolerance_m

    def feed(
        self,
        estimate_ned: Sequence[float],
        forwarded_ned: Sequence[float] | None,
        position_valid: bool,
    ) -> None:
        """A LOCAL_POSITION_NED arrived; ``forwarded_ned`` is the last pose sent (None: none)."""
        agrees = (
            position_valid
            and forwarded_ned is not None
            and math.dist(estimate_ned, forwarded_ned) <= self.tolerance_m
        )
        self.feed_result(agrees)
