"""The supervisor info bitfield, from the simulated firmware's status (reference §A8).

Bits as the firmware's ``supervisor.c`` ``updateLogData`` sets them, mapped onto
:class:`sim.onboard.FirmwareStatus` (the sim has no Landed, Crashed or tumble detection):

| bit | meaning | here |
|---|---|---|
| 0 | can be armed | state PRE_FLIGHT (the firmware's pre-flight checks passed) |
| 1 | is armed | ``status.armed`` |
| 2 | auto-armed | the vehicle needs no arming request |
| 3 | can fly | READY_TO_FLY, FLYING or WARNING_LEVEL_OUT (motors allowed to run) |
| 4 | is flying | ``status.flying`` |
| 5 | tumbled | never |
| 6 | locked | ``status.locked`` |
| 7 | crashed | never |
| 8 | HL control active | high-level priority and thrust above zero (the planner flying) |
| 9 | HL trajectory finished | the last accepted high-level plan's duration has elapsed |
| 10 | HL disabled | motors not allowed to run (the stabilizer blocks the planner) |
"""

from __future__ import annotations

from sim.onboard import FirmwareStatus, SupervisorState

__all__ = ["info_bitfield"]

CAN_BE_ARMED = 1 << 0
IS_ARMED = 1 << 1
AUTO_ARMED = 1 << 2
CAN_FLY = 1 << 3
IS_FLYING = 1 << 4
IS_LOCKED = 1 << 6
HL_ACTIVE = 1 << 8
HL_TRAJECTORY_FINISHED = 1 << 9
HL_DISABLED = 1 << 10

_MOTORS_ALLOWED = (
    SupervisorState.READY_TO_FLY,
    SupervisorState.FLYING,
    SupervisorState.WARNING_LEVEL_OUT,
)


def info_bitfield(status: FirmwareStatus, *, auto_armed: bool, hl_finished: bool) -> int:
    """The u16 ``supervisor.info`` value for ``status``.

    Args:
        status: the firmware's supervisor snapshot.
        auto_armed: the vehicle flies without an arming request.
        hl_finished: the last high-level plan has run its duration.
    """
    bits = 0
    if status.state is SupervisorState.PRE_FLIGHT:
        bits |= CAN_BE_ARMED
    if status.armed:
        bits |= IS_ARMED
    if auto_armed:
        bits |= AUTO_ARMED
    can_fly = status.state in _MOTORS_ALLOWED
    if can_fly:
        bits |= CAN_FLY
    else:
        bits |= HL_DISABLED
    if status.flying:
        bits |= IS_FLYING
    if status.locked:
        bits |= IS_LOCKED
    if status.priority == "high_level" and status.thrust_n > 0.0:
        bits |= HL_ACTIVE
    if hl_finished:
        bits |= HL_TRAJECTORY_FINISHED
    return bits
