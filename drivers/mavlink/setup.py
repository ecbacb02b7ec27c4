"""What a PX4 vehicle is asked for and checked on right after its heartbeat: telemetry streams
and the parameters the station's safety depends on.

Runs on the connecting thread through two callables the vehicle gives it (a command with its
acknowledgement, a parameter read), so it is tested without a link. Failures are
:class:`SetupError` with a message for people; doubts are warnings (logged, one line each).

Parameters (``mavlink-px4.md`` §4, §7):

* ``COM_OF_LOSS_T`` — how long the vehicle flies on after the station's setpoints stop before
  its offboard-loss failsafe: refused above ``MAX_OFFBOARD_LOSS_S`` (two vehicles on one cable
  must not fly blind that long), warned above ``WARN_OFFBOARD_LOSS_S``.
* ``COM_OBL_RC_ACT`` — that failsafe's action: refused when disabled (−1); warned when it
  holds in the air (5) or terminates (6, the vehicle falls with the cable).
* ``EKF2_EV_CTRL`` — refused without the horizontal and vertical position bits (0, 1: the
  mocap would not be fused and the vehicle could not hold position); warned without the yaw bit
  (3: its heading, hence its frame, would be the compass's, not the mocap's).
* ``EKF2_HGT_REF`` — warned unless 3 (vision): height from the barometer drifts.

A parameter the vehicle does not answer for (ArduPilot has none of these) is a warning.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

from drivers.mavlink.messages import mavlink

TELEMETRY_RATES_HZ: Mapping[int, float] = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 20.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 10.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET: 20.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 2.0,
    mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS: 5.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
}
"""Messages asked for with MAV_CMD_SET_MESSAGE_INTERVAL, and their rates (Hz). The station
flies on the mocap, not on these: the estimator check, the thrust (cable tension, as the
Crazyflie's 20 Hz log) and the link watchdog (about 60 messages a second, against the 0.5 s
rule) need no more, and every message costs both ends CPU."""

PARAMETERS = ("COM_OF_LOSS_T", "COM_OBL_RC_ACT", "EKF2_EV_CTRL", "EKF2_HGT_REF")
MAX_OFFBOARD_LOSS_S = 5.0
WARN_OFFBOARD_LOSS_S = 1.5
EV_POSITION_BITS = 0b0011
EV_YAW_BIT = 0b1000
HEIGHT_REF_VISION = 3

Request = Callable[[int, tuple[float, ...]], tuple[int, str]]
"""Sends a COMMAND_LONG and returns its COMMAND_ACK result and the vehicle's words, if any."""
ReadParam = Callable[[str], float | None]
"""Reads a parameter's value; None when the vehicle did not answer."""


class SetupError(Exception):
    """The vehicle refuses or lacks something the station needs (message for people)."""


@dataclass(frozen=True, slots=True)
class ParamVerdict:
    """What the parameters mean for the flight: reasons to refuse it, and doubts."""

    refusals: tuple[str, ...]
    warnings: tuple[str, ...]


def request_telemetry(request: Request) -> None:
    """Ask for every stream of :data:`TELEMETRY_RATES_HZ`.

    Raises:
        SetupError: naming the first message the vehicle refused to stream.
    """
    for message_id, rate_hz in TELEMETRY_RATES_HZ.items():
        result, words = request(
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (float(message_id), 1e6 / rate_hz)
        )
        if result != mavlink.MAV_RESULT_ACCEPTED:
            name = mavlink.mavlink_map[message_id].msgname
            why = f": {words}" if words else ""
            raise SetupError(f"refused to stream {name} at {rate_hz:g} Hz{why}")


def check_parameters(values: Mapping[str, float | None]) -> ParamVerdict:
    """Judge the parameters read from the vehicle (:data:`PARAMETERS`; None: unanswered)."""
    refusals: list[str] = []
    warnings: list[str] = []
    for name in PARAMETERS:
        if values.get(name) is None:
            warnings.append(f"parameter {name} could not be read: check it by hand")
    loss = values.get("COM_OF_LOSS_T")
    if loss is not None:
        if loss > MAX_OFFBOARD_LOSS_S:
            refusals.append(
                f"COM_OF_LOSS_T = {loss:g} s: it would fly on {loss:g} s after the station "
                f"stops; set it to 1 s (at most {MAX_OFFBOARD_LOSS_S:g})"
            )
        elif loss > WARN_OFFBOARD_LOSS_S:
            warnings.append(f"COM_OF_LOSS_T = {loss:g} s: offboard loss is noticed late")
    action = values.get("COM_OBL_RC_ACT")
    if action is not None:
        if action == -1:
            refusals.append("COM_OBL_RC_ACT = -1: the offboard-loss failsafe is disabled")
        elif action == 5:
            warnings.append("COM_OBL_RC_ACT = 5: on offboard loss it hovers until the battery")
        elif action == 6:
            warnings.append("COM_OBL_RC_ACT = 6: on offboard loss it cuts its motors and falls")
    ev = values.get("EKF2_EV_CTRL")
    if ev is not None:
        bits = int(ev)
        if bits & EV_POSITION_BITS != EV_POSITION_BITS:
            refusals.append(
                f"EKF2_EV_CTRL = {bits}: the mocap position is not fused "
                "(set bits 0 and 1 and 3: 11)"
            )
        elif not bits & EV_YAW_BIT:
            warnings.append(
                f"EKF2_EV_CTRL = {bits}: the heading comes from the compass, not the mocap"
            )
    height = values.get("EKF2_HGT_REF")
    if height is not None and int(height) != HEIGHT_REF_VISION:
        warnings.append(f"EKF2_HGT_REF = {int(height)}: the height reference is not vision (3)")
    return ParamVerdict(tuple(refusals), tuple(warnings))


def read_parameters(read: ReadParam) -> dict[str, float | None]:
    """Every parameter of :data:`PARAMETERS`, read in turn."""
    return {name: read(name) for name in PARAMETERS}
