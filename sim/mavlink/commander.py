"""The simulated PX4's commander: flight modes, arming, the offboard stream and its failsafe.

Behaviour follows PX4 where a ground station can get it wrong (``Commander.cpp``,
``commander_params.c``, ``docs/en/flight_modes/offboard.md``):

* **Modes** by MAV_CMD_DO_SET_MODE: param1 must carry MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
  param2 is the main mode and param3 the sub mode, each cast to a byte as PX4 does — so the
  packed heartbeat word (0x60000) in param2 becomes main mode 0 and is accepted without
  effect. OFFBOARD needs a valid local position and a setpoint stream that has run for at least
  ``STREAM_MIN_S`` with no gap over ``STREAM_MAX_GAP_S`` (faster than 2 Hz): else
  TEMPORARILY_REJECTED. POSCTL and AUTO.LOITER hold position, AUTO.LAND descends at
  MPC_LAND_SPEED; manual modes are denied (there is no stick), other AUTO modes too (no
  global position).
* **Arming** (MAV_CMD_COMPONENT_ARM_DISARM, param1 1/0): refused without a valid local position,
  and in OFFBOARD without the stream (TEMPORARILY_REJECTED). Disarming in the air is refused
  unless forced (param2 = 21196), which stops the motors at once wherever the vehicle is.
  Auto-disarm: COM_DISARM_LAND after landing, COM_DISARM_PRFLT when armed and never airborne.
* **Offboard loss**: in OFFBOARD, no valid setpoint for COM_OF_LOSS_T → hold position
  (AUTO.LOITER) for COM_FAIL_ACT_T, then the COM_OBL_RC_ACT action: 5 hold on, 6 terminate
  (motors off), anything else land — Position, Altitude and Manual need a stick and Return a
  home, which this vehicle lacks, so PX4 falls back to Land.

Setpoints arrive in EKF2's local frame (z down) and are flown in the world through the
estimator's frame (:mod:`.estimator`). Pure: every call takes the time; the vehicle's
commands go to a :class:`Vehicle` (a :class:`sim.lab.SimVehicle`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

from sim.mavlink.estimator import VisionEstimator
from sim.mavlink.params import ParamStore
from sim.onboard import FirmwareStatus, FullState
from sim.world import QUAD_HALF_HEIGHT_M

__all__ = ["CommandResult", "Commander", "LocalSetpoint", "Mode", "TrueState", "Vehicle"]

ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED = 0, 1, 2, 3  # MAV_RESULT
CUSTOM_MODE_ENABLED = 1
FORCE_MAGIC = 21196
STREAM_MIN_S = 1.0
STREAM_MAX_GAP_S = 0.5
LANDED_MARGIN_M = 0.03
LANDED_SPEED_M_S = 0.2
AIRBORNE_M = 0.1
LAND_BELOW_FLOOR_M = 0.1
"""AUTO.LAND aims this far below the floor, so the vehicle settles on it."""

MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_AUTO, MAIN_ACRO = 1, 2, 3, 4, 5
MAIN_OFFBOARD, MAIN_STABILIZED, MAIN_RATTITUDE = 6, 7, 8
SUB_LOITER, SUB_LAND = 3, 6


@dataclass(frozen=True, slots=True)
class Mode:
    """A PX4 mode: main and sub (AUTO only) numbers, as in the heartbeat's custom_mode."""

    main: int
    sub: int = 0

    @property
    def custom_mode(self) -> int:
        return self.main << 16 | self.sub << 24


POSCTL = Mode(MAIN_POSCTL)
OFFBOARD = Mode(MAIN_OFFBOARD)
LOITER = Mode(MAIN_AUTO, SUB_LOITER)
LAND = Mode(MAIN_AUTO, SUB_LAND)


class Vehicle(Protocol):
    """The commands the commander gives the simulated quad (:class:`sim.lab.SimVehicle`)."""

    @property
    def status(self) -> FirmwareStatus: ...

    def arm(self, armed: bool = True) -> None: ...

    def send_full_state(self, setpoint: FullState) -> None: ...


@dataclass(frozen=True, slots=True)
class TrueState:
    """The quad's exact state: world position (m), velocity (m/s), heading (rad)."""

    position: tuple[float, float, float]
    velocity: tuple[float, float, float]
    yaw_rad: float


@dataclass(frozen=True, slots=True)
class LocalSetpoint:
    """SET_POSITION_TARGET_LOCAL_NED after its type_mask: ignored fields are None."""

    position: tuple[float, float, float] | None
    velocity: tuple[float, float, float] | None
    acceleration: tuple[float, float, float] | None
    yaw_rad: float | None
    yaw_rate_rad_s: float | None


@dataclass(frozen=True, slots=True)
class CommandResult:
    """A COMMAND_ACK's result and, on a refusal, PX4's words for it (a STATUSTEXT)."""

    result: int
    text: str = ""


class Commander:
    """One vehicle's modes, arming and failsafes.

    Args:
        vehicle: the simulated quad.
        estimator: its EKF2 model.
        params: its parameters.
    """

    def __init__(self, vehicle: Vehicle, estimator: VisionEstimator, params: ParamStore) -> None:
        self.vehicle = vehicle
        self.estimator = estimator
        self.params = params
        self.mode = POSCTL
        self.failsafe = False
        """In the offboard-loss failsafe (its hold, then its action)."""
        self.failsafe_started_s: float | None = None
        """When the last offboard-loss failsafe began."""
        self.messages: list[str] = []
        """STATUSTEXTs not yet sent (the emulator drains them)."""
        self._target: FullState | None = None
        self._hold: FullState | None = None
        self._land_from: tuple[float, tuple[float, float, float], float] | None = None
        self._stream_start_s: float | None = None
        self._stream_last_s: float | None = None
        self._failsafe_since_s: float | None = None
        self._armed_since_s: float | None = None
        self._landed_since_s: float | None = None
        self._airborne = False
        self._state = TrueState((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)

    # --- what the heartbeat and telemetry say ---------------------------------------------

    @property
    def armed(self) -> bool:
        return self.vehicle.status.armed

    @property
    def landed(self) -> bool:
        """On the floor and still (the land detector)."""
        state = self._state
        speed = math.sqrt(sum(v * v for v in state.velocity))
        low = state.position[2] <= QUAD_HALF_HEIGHT_M + LANDED_MARGIN_M
        return low and speed < LANDED_SPEED_M_S

    @property
    def last_setpoint_s(self) -> float | None:
        """When the last valid setpoint came."""
        return self._stream_last_s

    def stream_alive(self, now_s: float) -> bool:
        """Setpoints have come faster than 2 Hz for at least ``STREAM_MIN_S``."""
        start, last = self._stream_start_s, self._stream_last_s
        if start is None or last is None:
            return False
        return now_s - last <= STREAM_MAX_GAP_S and now_s - start >= STREAM_MIN_S

    # --- inputs ------------------------------------------------------------------------------

    def setpoint(self, now_s: float, setpoint: LocalSetpoint) -> None:
        """A valid setpoint: proof of life; the target while in OFFBOARD."""
        last = self._stream_last_s
        if last is None or now_s - last > STREAM_MAX_GAP_S:
            self._stream_start_s = now_s
        self._stream_last_s = now_s
        if self.mode == OFFBOARD and not self.failsafe:
            self._target = self._in_world(setpoint)

    def set_mode(self, now_s: float, base: float, main: float, sub: float) -> CommandResult:
        """MAV_CMD_DO_SET_MODE with its first three params."""
        if not int(base) & CUSTOM_MODE_ENABLED:
            return CommandResult(DENIED, "mode change denied: custom mode flag not set")
        wanted = Mode(int(main) & 0xFF, int(sub) & 0xFF)
        if wanted.main == 0:
            return CommandResult(ACCEPTED)  # PX4 ignores main mode 0 silently
        if wanted.main in (MAIN_MANUAL, MAIN_ALTCTL, MAIN_ACRO, MAIN_STABILIZED, MAIN_RATTITUDE):
            return CommandResult(DENIED, "mode change denied: no manual control input")
        if wanted not in (POSCTL, OFFBOARD, LOITER, LAND):
            return CommandResult(DENIED, "mode change denied: no global position")
        if not self.estimator.valid(now_s) and wanted != LAND:
            return CommandResult(TEMPORARILY_REJECTED, "mode change denied: no local position")
        if wanted == OFFBOARD and not self.stream_alive(now_s):
            return CommandResult(TEMPORARILY_REJECTED, "mode change denied: no offboard signal")
        self._enter(now_s, wanted)
        return CommandResult(ACCEPTED)

    def arm_disarm(self, now_s: float, arm: float, force: float) -> CommandResult:
        """MAV_CMD_COMPONENT_ARM_DISARM: param1 1 arm, 0 disarm; param2 21196 forces."""
        forced = int(force) == FORCE_MAGIC
        if int(arm) == 1:
            if self.armed:
                return CommandResult(ACCEPTED)
            if not forced and not self.estimator.valid(now_s):
                return CommandResult(TEMPORARILY_REJECTED, "arming denied: no local position")
            if not forced and self.mode == OFFBOARD and not self.stream_alive(now_s):
                return CommandResult(TEMPORARILY_REJECTED, "arming denied: no offboard signal")
            self.vehicle.arm(True)
            self.messages.append("armed by command" + (" (forced)" if forced else ""))
            self._armed_since_s = now_s
            self._airborne = False
            self._landed_since_s = None
            return CommandResult(ACCEPTED)
        if int(arm) != 0:
            return CommandResult(DENIED, f"arming: param1 {arm:g} is neither 1 nor 0")
        if self.armed and not forced and not self.landed:
            return CommandResult(TEMPORARILY_REJECTED, "disarming denied: not landed")
        was_armed = self.armed
        self._disarm()
        if forced:
            self.messages.append("forced disarm: motors off")
        elif was_armed:
            self.messages.append("disarmed by command")
        return CommandResult(ACCEPTED)

    def land_now(self, now_s: float) -> CommandResult:
        """MAV_CMD_NAV_LAND: AUTO.LAND where the vehicle is."""
        self._enter(now_s, LAND)
        return CommandResult(ACCEPTED)

    # --- the periodic step -------------------------------------------------------------------

    def step(self, now_s: float, state: TrueState) -> None:
        """Run the failsafes and auto-disarm, and give the quad this instant's setpoint."""
        self._state = state
        if not self.armed:
            self._target = None
            return
        if self.landed:
            if self._landed_since_s is None:
                self._landed_since_s = now_s
        else:
            self._landed_since_s = None
        if state.position[2] > QUAD_HALF_HEIGHT_M + AIRBORNE_M:
            self._airborne = True
        if self._auto_disarm(now_s):
            return
        self._offboard_loss(now_s)
        setpoint = self._current_setpoint(now_s)
        if setpoint is not None:
            self.vehicle.send_full_state(setpoint)

    def _auto_disarm(self, now_s: float) -> bool:
        landed, armed = self._landed_since_s, self._armed_since_s
        if self._airborne and landed is not None:
            limit, since, words = self.params.value("COM_DISARM_LAND"), landed, "landed"
        elif not self._airborne and armed is not None:
            limit, since, words = self.params.value("COM_DISARM_PRFLT"), armed, "no take-off"
        else:
            return False
        if now_s - since < limit:
            return False
        self._disarm()
        self.messages.append(f"{words}: disarmed")
        return True

    def _offboard_loss(self, now_s: float) -> None:
        if self.mode == OFFBOARD and not self.failsafe:
            last = self._stream_last_s
            if last is None or now_s - last > self.params.value("COM_OF_LOSS_T"):
                self.failsafe = True
                self._failsafe_since_s = self.failsafe_started_s = now_s
                self._enter(now_s, LOITER)
                self.messages.append("failsafe: offboard signal lost, holding")
        since = self._failsafe_since_s
        if not self.failsafe or since is None or self.mode != LOITER:
            return
        if now_s - since < self.params.value("COM_FAIL_ACT_T"):
            return
        action = int(self.params.value("COM_OBL_RC_ACT"))
        self._failsafe_since_s = None
        if action == 6:
            self._disarm()
            self.messages.append("failsafe: terminate, motors off")
        elif action in (-1, 5):
            self.messages.append("failsafe: holding position")
        else:
            self._enter(now_s, LAND)
            self.messages.append("failsafe: landing")

    def _current_setpoint(self, now_s: float) -> FullState | None:
        if self.mode == OFFBOARD:
            return self._target or self._hold
        if self.mode == LAND and self._land_from is not None:
            start_s, (x, y, z), yaw = self._land_from
            speed = self.params.value("MPC_LAND_SPEED")
            floor = -LAND_BELOW_FLOOR_M
            height = max(floor, z - speed * (now_s - start_s))
            velocity = (0.0, 0.0, -speed if height > floor else 0.0)
            return FullState(position=(x, y, height), velocity=velocity, yaw_rad=yaw)
        return self._hold

    # --- helpers -----------------------------------------------------------------------------

    def _enter(self, now_s: float, mode: Mode) -> None:
        state = self._state
        self._hold = FullState(position=state.position, yaw_rad=state.yaw_rad)
        self._target = None
        if mode == LAND:
            self._land_from = (now_s, state.position, state.yaw_rad)
        if mode != LOITER:
            self.failsafe = False
            self._failsafe_since_s = None
        self.mode = mode

    def _disarm(self) -> None:
        self.vehicle.arm(False)
        self._target = None
        self._armed_since_s = None
        self._landed_since_s = None
        self._airborne = False
        if self.mode in (LAND, LOITER):
            self._enter(0.0, POSCTL)

    def _in_world(self, sp: LocalSetpoint) -> FullState:
        """A local-frame setpoint as the world-frame full state the quad flies."""
        frame = self.estimator.frame
        state = self._state
        position = state.position if sp.position is None else frame.to_world(sp.position)
        return FullState(
            position=position,
            velocity=_world_or_zero(frame.rotate_to_world, sp.velocity),
            acceleration=_world_or_zero(frame.rotate_to_world, sp.acceleration),
            yaw_rad=state.yaw_rad if sp.yaw_rad is None else frame.heading_to_world(sp.yaw_rad),
            yaw_rate_rad_s=0.0 if sp.yaw_rate_rad_s is None else -sp.yaw_rate_rad_s,
        )


def _world_or_zero(
    rotate: Callable[[Sequence[float]], tuple[float, float, float]], v: Sequence[float] | None
) -> tuple[float, float, float]:
    return (0.0, 0.0, 0.0) if v is None else rotate(v)
