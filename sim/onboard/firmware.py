"""The onboard firmware of one simulated quad: supervisor, commander arbitration, control loop.

This layer gives the simulated vehicle the Crazyflie's observable behaviour, so the station
meets the same rules in the lab as on hardware:

* **Supervisor** (:class:`SupervisorState`): PRE_FLIGHT until armed; READY_TO_FLY armed with
  the motors idle; FLYING while the motors produce thrust above idle; WARNING_LEVEL_OUT when
  the low-level setpoint stream stalls; LOCKED (motors off) after a stall of more than 2 s or
  an emergency stop, left only by :meth:`Firmware.reset` (a reboot).
* **Priority**: low-level (CRTP) setpoints outrank the high-level commander. Accepting one
  stops the planner; high-level commands are refused until :meth:`Firmware.notify_setpoint_stop`
  hands control back.
* **Watchdog**: while the low-level stream owns a flying quad, no setpoint for more than
  0.5 s levels it (roll = pitch = 0, yaw rate 0, height held at the last setpoint, no xy
  control); a fresh setpoint resumes flight; more than 2 s locks it.

Every command and :meth:`Firmware.step` takes the caller's clock ``t_s`` (sim time, s); the
control loop assumes ``step`` is called at ``rate_hz``.
"""

from __future__ import annotations

import enum
from typing import Literal, NamedTuple

from groundstation.vehicles import VehicleProfile
from sim.onboard.commander import HighLevelCommander, Pose
from sim.onboard.controller import (
    BodyState,
    FullState,
    MellingerController,
    MellingerGains,
    Vec3,
    yaw_of,
)
from sim.onboard.mixer import Mixer

__all__ = ["Actuation", "Firmware", "FirmwareStatus", "Priority", "SupervisorState"]

WATCHDOG_LEVEL_OUT_S = 0.5
"""Low-level setpoint age beyond which a flying quad levels out (s)."""

WATCHDOG_LOCK_S = 2.0
"""Low-level setpoint age beyond which the quad locks (s)."""

FLYING_THRUST_FRACTION = 0.02
"""Collective thrust, as a fraction of the maximum, above which the quad counts as flying."""

Priority = Literal["none", "high_level", "low_level"]
"""Which setpoint source drives the controller."""


class SupervisorState(enum.Enum):
    """The supervisor's state, as the firmware's ``supervisorState``."""

    PRE_FLIGHT = "pre_flight"
    READY_TO_FLY = "ready_to_fly"
    FLYING = "flying"
    WARNING_LEVEL_OUT = "warning_level_out"
    LOCKED = "locked"


# Module-level aliases: an enum member looked up through its class costs ~0.2 µs in the hot path.
_PRE_FLIGHT = SupervisorState.PRE_FLIGHT
_READY_TO_FLY = SupervisorState.READY_TO_FLY
_FLYING = SupervisorState.FLYING
_WARNING_LEVEL_OUT = SupervisorState.WARNING_LEVEL_OUT
_LOCKED = SupervisorState.LOCKED


class Actuation(NamedTuple):
    """What the motors apply this step (a named tuple: one is built every step).

    Attributes:
        thrust_n: collective thrust along body z (N).
        torque_body_nm: torques about the body axes (N·m).
        motors_on: whether the motors are running.
    """

    thrust_n: float
    torque_body_nm: Vec3
    motors_on: bool


MOTORS_OFF = Actuation(0.0, (0.0, 0.0, 0.0), False)
"""The actuation of a quad whose motors are stopped."""


class FirmwareStatus(NamedTuple):
    """A snapshot of the supervisor, as the station would read it from telemetry (a named
    tuple: the simulated fleet reads one of each quad every frame).

    Attributes:
        state: supervisor state.
        armed: whether the motors may run.
        flying: FLYING or WARNING_LEVEL_OUT.
        locked: LOCKED; only a reset leaves it.
        priority: the setpoint source in charge.
        thrust_n: collective thrust of the last step (N).
        setpoint_age_s: time since the last low-level setpoint at the last step (s), or None
            if there has been none since the last stop of the stream.
    """

    state: SupervisorState
    armed: bool
    flying: bool
    locked: bool
    priority: Priority
    thrust_n: float
    setpoint_age_s: float | None


class Firmware:
    """The onboard software of one quad, stepped by the simulator at ``rate_hz``.

    Args:
        profile: the vehicle.
        requires_arming: start disarmed (PRE_FLIGHT) and wait for :meth:`arm`; if False the
            quad starts armed, as a Crazyflie without the arming requirement.
        rate_hz: control-loop rate (Hz) the caller steps at.
        gains: controller gains; ``MellingerGains.for_profile(profile)`` when omitted.
    """

    def __init__(
        self,
        profile: VehicleProfile,
        requires_arming: bool = True,
        rate_hz: float = 500.0,
        gains: MellingerGains | None = None,
    ) -> None:
        self.profile = profile
        self.requires_arming = requires_arming
        self._controller = MellingerController(profile, gains, dt_s=1.0 / rate_hz)
        self._mixer = Mixer(profile)
        self._planner = HighLevelCommander()
        self._flying_thrust_n = FLYING_THRUST_FRACTION * profile.max_thrust_n
        self.reset()

    def reset(self) -> None:
        """Reboot: forget setpoints and integrals; PRE_FLIGHT, or READY_TO_FLY if no arming."""
        self._state = (
            SupervisorState.PRE_FLIGHT if self.requires_arming else SupervisorState.READY_TO_FLY
        )
        self._priority: Priority = "none"
        self._low_level: FullState | None = None
        self._low_level_t_s: float | None = None
        self._level_hold: FullState | None = None
        self._planner.stop()
        self._controller.reset()
        self._last_state: BodyState | None = None
        self._last_t_s = 0.0
        self._thrust_n = 0.0

    # ---------------------------------------------------------------- supervisor

    @property
    def status(self) -> FirmwareStatus:
        """The supervisor's state as of the last step and command."""
        state = self._state
        sent = self._low_level_t_s
        return FirmwareStatus(
            state,
            self._armed,
            self._flying,
            state is _LOCKED,
            self._priority,
            self._thrust_n,
            None if sent is None else self._last_t_s - sent,
        )

    @property
    def _flying(self) -> bool:
        state = self._state
        return state is _FLYING or state is _WARNING_LEVEL_OUT

    @property
    def _armed(self) -> bool:
        state = self._state
        return state is not _PRE_FLIGHT and state is not _LOCKED

    def arm(self, armed: bool) -> bool:
        """Arm or disarm; disarming stops the motors and drops every setpoint.

        Returns:
            False if locked (only :meth:`reset` leaves LOCKED), else True.
        """
        if self._state is SupervisorState.LOCKED:
            return False
        if armed:
            if self._state is SupervisorState.PRE_FLIGHT:
                self._state = SupervisorState.READY_TO_FLY
        else:
            self._drop_setpoints()
            self._state = SupervisorState.PRE_FLIGHT
        return True

    def emergency_stop(self, t_s: float) -> None:
        """Stop the motors and lock until :meth:`reset`, at ``t_s`` (s)."""
        self._drop_setpoints()
        self._state = SupervisorState.LOCKED
        self._last_t_s = max(self._last_t_s, t_s)

    def _drop_setpoints(self) -> None:
        self._planner.stop()
        self._priority = "none"
        self._low_level = self._low_level_t_s = self._level_hold = None
        self._thrust_n = 0.0

    # ---------------------------------------------------------------- low-level setpoints

    def send_full_state(self, setpoint: FullState, t_s: float) -> bool:
        """Accept a low-level tracking setpoint at ``t_s`` (s); stops the planner.

        Returns:
            False (ignored) when disarmed or locked.
        """
        return self._accept_low_level(setpoint, t_s)

    def send_position(self, x: float, y: float, z: float, yaw_rad: float, t_s: float) -> bool:
        """Accept a position-only setpoint (world frame, m; zero velocity and acceleration)."""
        return self._accept_low_level(FullState(position=(x, y, z), yaw_rad=yaw_rad), t_s)

    def send_stop(self, t_s: float) -> bool:
        """Accept a low-level stop setpoint: motors off, low-level priority kept."""
        return self._accept_low_level(None, t_s)

    def notify_setpoint_stop(self, t_s: float) -> bool:
        """End the low-level stream and hand priority to the high-level commander.

        The planner takes over from the current state: holding the current position and yaw
        if flying, idle (motors off) otherwise. Follow it with a high-level command.

        Returns:
            False if the low-level stream was not in charge.
        """
        if self._priority != "low_level":
            return False
        self._priority = "high_level"
        self._low_level = self._low_level_t_s = self._level_hold = None
        self._last_t_s = max(self._last_t_s, t_s)
        state = self._last_state
        if self._flying and state is not None:
            self._planner.hold(state.position, yaw_of(state.quaternion_xyzw))
        else:
            self._planner.stop()
        if self._state is SupervisorState.WARNING_LEVEL_OUT:
            self._state = SupervisorState.FLYING
        return True

    def _accept_low_level(self, setpoint: FullState | None, t_s: float) -> bool:
        if not self._armed:
            return False
        self._planner.stop()
        self._priority = "low_level"
        self._low_level = setpoint
        self._low_level_t_s = t_s
        self._last_t_s = max(self._last_t_s, t_s)
        return True

    # ---------------------------------------------------------------- high-level commands

    def takeoff(self, height_m: float, duration_s: float, t_s: float) -> bool:
        """Plan a climb to ``height_m`` (world z, m) over ``duration_s`` (s), keeping x, y, yaw.

        Returns:
            False (ignored) when disarmed, locked, under low-level priority, before the
            first :meth:`step` (no state estimate yet), or when the planner is not idle: as
            the firmware's planner (plan_takeoff), a vehicle in the air refuses a take-off.

        Raises:
            ValueError: if ``duration_s`` is not positive.
        """
        if not self._planner.idle:
            return False
        here = self._claim_high_level(t_s)
        if here is None:
            return False
        self._planner.takeoff(height_m, duration_s, t_s, here)
        return True

    def land(self, height_m: float, duration_s: float, t_s: float) -> bool:
        """Plan a descent to ``height_m`` (m) over ``duration_s`` (s); motors off at the end.

        Returns:
            False (ignored) when disarmed, locked, under low-level priority, or before the
            first :meth:`step`.

        Raises:
            ValueError: if ``duration_s`` is not positive.
        """
        here = self._claim_high_level(t_s)
        if here is None:
            return False
        self._planner.land(height_m, duration_s, t_s, here)
        return True

    def go_to(
        self,
        x: float,
        y: float,
        z: float,
        yaw_rad: float,
        duration_s: float,
        t_s: float,
        relative: bool = False,
    ) -> bool:
        """Plan a flight to (x, y, z) (world frame, m) and ``yaw_rad`` over ``duration_s``.

        With ``relative`` the goal is an offset from the current setpoint. Returns and raises
        as :meth:`takeoff`.
        """
        here = self._claim_high_level(t_s)
        if here is None:
            return False
        self._planner.go_to((x, y, z), yaw_rad, duration_s, t_s, here, relative=relative)
        return True

    def hl_stop(self, t_s: float) -> bool:
        """Stop the planner: motors off. Returns as :meth:`takeoff`."""
        if self._claim_high_level(t_s) is None:
            return False
        self._planner.stop()
        return True

    def _claim_high_level(self, t_s: float) -> Pose | None:
        """Give the planner priority and return the pose a plan starts from, if allowed.

        None (nothing changed) when disarmed, locked, under low-level priority or before
        the first step.
        """
        state = self._last_state
        if not self._armed or self._priority == "low_level" or state is None:
            return None
        self._priority = "high_level"
        self._last_t_s = max(self._last_t_s, t_s)
        return state.position, yaw_of(state.quaternion_xyzw)

    # ---------------------------------------------------------------- control loop

    def step(self, state: BodyState, t_s: float) -> Actuation:
        """Run one control period at ``t_s`` (s) on the estimate ``state``.

        Runs the supervisor, picks the setpoint source, then the controller and the mixer.

        Returns:
            The realised thrust and torques (motors off: zeros).
        """
        self._last_state = state
        self._last_t_s = t_s
        sup = self._state
        if sup is _PRE_FLIGHT or sup is _LOCKED:
            return MOTORS_OFF
        level = False
        if self._priority == "low_level":
            setpoint = self._low_level
            if sup is _FLYING or sup is _WARNING_LEVEL_OUT:
                sent = self._low_level_t_s
                age = 0.0 if sent is None else t_s - sent
                if age > WATCHDOG_LOCK_S:
                    self.emergency_stop(t_s)
                    return MOTORS_OFF
                if age > WATCHDOG_LEVEL_OUT_S:
                    if sup is _FLYING:
                        sup = self._state = _WARNING_LEVEL_OUT
                        z = state.position[2] if setpoint is None else setpoint.position[2]
                        self._level_hold = FullState(position=(0.0, 0.0, z))
                    setpoint, level = self._level_hold, True
                elif sup is _WARNING_LEVEL_OUT:
                    sup = self._state = _FLYING
        elif self._priority == "high_level":
            setpoint = self._planner.setpoint(t_s)
        else:
            setpoint = None

        if setpoint is None:
            self._controller.reset()
            thrust, actuation = 0.0, MOTORS_OFF
        else:
            wanted, torque = self._controller.update(state, setpoint, level)
            thrust, torque = self._mixer.saturate(wanted, torque)
            actuation = Actuation(thrust, torque, True)
        self._thrust_n = thrust
        if sup is not _WARNING_LEVEL_OUT:
            self._state = _FLYING if thrust > self._flying_thrust_n else _READY_TO_FLY
        return actuation
