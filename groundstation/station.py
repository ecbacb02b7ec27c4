"""The station: one asyncio loop, one tick per mocap frame.

Each frame: estimate (box pose, velocity, yaw and tilt; quads' motion; cable forces), check
freshness and links (safety monitor), run the plan step's state machine, clamp its setpoints
to the safety limits, send them, forward the mocap, and publish the tick to subscribers
(progress printer, recorder, dashboard). The tick never waits on I/O: drivers queue their
sends. Its compute time is measured (the frame budget is 1 / rate).

Stopping: the mission ends, the safety monitor decides to land (stale mocap, lost link),
an emergency stop is requested, or :meth:`Station.request_stop` is called (Ctrl-C, the
dashboard's Land) — then both vehicles land, the loop keeps ticking until they are down, and
:meth:`run` returns. Landed vehicles are disarmed (not after an emergency stop: they are
locked), and the loop ticks on the ground until they report it.

The operator's controls (the dashboard) are requests the loop takes at its next tick: start
(a station made with ``wait_for_start`` ticks on the ground until then), hold and resume,
switch the current box step between drag and roll, land, emergency stop. They only set
flags, so they are safe to call from the asyncio loop's thread between ticks.

Before arming, the vehicles' onboard estimators are reset and the loop ticks on the ground,
forwarding the mocap, until every vehicle reports its estimator settled (a Crazyflie's Kalman
filter starts from its boot position otherwise); a vehicle that does not settle within
:data:`ESTIMATOR_SETTLE_TIMEOUT_S` ends the flight before take-off. Then the loop arms them and
ticks on the ground until each reports armed; a vehicle that refuses (an autopilot's words in
``VehicleStatus.fault``) or does not arm within :data:`ARM_TIMEOUT_S` ends it there, every
vehicle told to disarm. A fault reported in flight (a vehicle that left the mode it was flown
in) makes the safety monitor land both.
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

import numpy as np

from drivers.base import FleetDriver
from groundstation.estimation import Estimator
from groundstation.lateness import MissedFramesWatch
from groundstation.metrics import FlightMetrics, FlightRecorder, compute_metrics
from groundstation.mission.plan import (
    BoxPose,
    box_geometry,
    build_plan,
    switch_action,
    vehicle_profiles,
)
from groundstation.mission.schema import Mission
from groundstation.mission.semantics import pull_warnings
from groundstation.mocap.source import MocapSource
from groundstation.reports import State, TickReport, Transition
from groundstation.safety import (
    SafetyAction,
    SafetyLimits,
    SafetyMonitor,
    SafetyVerdict,
    clamp_setpoints,
    hold_setpoints,
)
from groundstation.state_machine import Command, Flight, StepRunner, make_runner
from groundstation.types import (
    VEHICLES,
    LinkState,
    MocapFrame,
    Setpoint,
    VehicleStatus,
    vector,
)

ABORT_LAND_S = 3.0
ABORT_WAIT_S = ABORT_LAND_S + 1.5
ESTIMATOR_SETTLE_TIMEOUT_S = 5.0
"""Longest wait after the start for the onboard estimators to settle on the mocap (s)."""
ARM_TIMEOUT_S = 12.0
"""Longest wait after the arming request for every vehicle to report armed (s)."""
DISARM_TIMEOUT_S = 1.0
"""Longest wait after landing for the vehicles to report themselves disarmed (s)."""


class Outcome(Enum):
    """How a flight ended; the CLI maps it to an exit code."""

    COMPLETED = "completed"
    FAILED = "failed"
    ABORTED = "aborted by safety"
    INTERRUPTED = "interrupted"


@dataclass(frozen=True, slots=True)
class FlightResult:
    """The flight's end: outcome, why, and its metrics."""

    outcome: Outcome
    reason: str
    metrics: FlightMetrics


class Station:
    """Flies one mission with a fleet driver and a mocap source."""

    def __init__(
        self,
        mission: Mission,
        fleet: FleetDriver,
        mocap: MocapSource,
        *,
        wait_for_start: bool = False,
    ) -> None:
        self.mission = mission
        self.fleet = fleet
        self.mocap = mocap
        profiles = vehicle_profiles(mission)
        masses = (profiles[0].mass_kg, profiles[1].mass_kg)
        self.flight = Flight(mission, box_geometry(mission), masses)
        self.plan = build_plan(mission)
        self.estimator = Estimator(
            dict(zip(VEHICLES, masses, strict=True)), mission.box.initial_yaw_rad
        )
        self.limits = SafetyLimits.from_mission(mission)
        self.monitor = SafetyMonitor(self.limits)
        self.recorder = FlightRecorder()
        self.lateness = MissedFramesWatch()
        """Warns while flying when the loop falls behind real time — read-only outside."""
        self.transition_subscribers: list[Callable[[Transition], None]] = []
        self.tick_subscribers: list[Callable[[TickReport], None]] = []
        self._stop_reason: str | None = None
        self._estop = False
        self._last_setpoints: dict[str, Setpoint] = {}
        self._missed_seen = 0
        self.waiting = wait_for_start
        """On the ground until :meth:`request_start` (or a stop) — read-only outside."""
        self.held = False
        """The operator holds the vehicles — read-only outside."""
        self._start_requested = False
        self._hold_requested = False
        self._switch_requested = False
        self._safety_hold = False
        self._faces_before = 0  # rolled in the steps already over
        self.flight_start_s: float | None = None
        """When the flight began (armed), on the frames' clock — read-only outside."""

    # --- control from outside the loop (signal handlers, dashboard) ----------------------

    def request_stop(self, reason: str = "interrupted by the user") -> None:
        """Land both vehicles and end the flight (Ctrl-C)."""
        self._stop_reason = self._stop_reason or reason

    def request_emergency_stop(self) -> None:
        """Motors off now."""
        self._estop = True

    def request_start(self) -> None:
        """Take off and fly the plan (a station waiting for start); ignored otherwise."""
        self._start_requested = True

    def request_hold(self, hold: bool = True) -> None:
        """Hold the vehicles where they are (True) or carry on with the step (False)."""
        self._hold_requested = hold

    def request_switch(self) -> None:
        """Do the current box step the other way: drag ↔ roll."""
        self._switch_requested = True

    # --- the loop ------------------------------------------------------------------------

    async def run(self) -> FlightResult:
        """Fly the plan; always returns (never raises for a flight problem).

        The heap as it is when the flight starts (the lab, the plan, every library) is frozen
        for the flight: a full garbage collection walking it holds the GIL for 20-30 ms here,
        three frames at 120 Hz, and the collector's own thresholds start one in the middle of
        a drag. Frozen, a collection walks only what the flight has made since.
        """
        gc.collect()
        gc.freeze()
        try:
            return await self._fly()
        finally:
            gc.unfreeze()  # a process that flies again collects this flight's garbage

    async def _fly(self) -> FlightResult:
        wall_start = time.perf_counter()
        await self.fleet.connect()
        if self.waiting and not await self._wait_for_start():
            refused: tuple[Outcome, str] | None = (Outcome.INTERRUPTED, self._stop_reason or "")
        else:
            refused = await self._settle_estimators()
        if refused is not None:
            metrics = compute_metrics(
                self.recorder, success=False, wall_time_s=time.perf_counter() - wall_start
            )
            return FlightResult(*refused, metrics)
        self.fleet.arm()
        refused = await self._wait_armed()
        if refused is not None:
            metrics = compute_metrics(
                self.recorder, success=False, wall_time_s=time.perf_counter() - wall_start
            )
            return FlightResult(*refused, metrics)
        wall_start = time.perf_counter()  # the flight's own wall time: not the wait on the ground
        index, runner = 0, None
        outcome, reason = Outcome.COMPLETED, "every step done"
        abort_until: float | None = None
        ending: State | None = None  # what the vehicles do once aborting: landing or stopped
        phase_start = 0.0
        while True:
            frame = await self.mocap.next_frame()
            started = time.perf_counter()
            now = frame.time_s
            missed = self._missed_since_last_tick()
            if self.flight_start_s is None:
                self.flight_start_s = now
            statuses = self.fleet.status()
            thrusts = {name: status.thrust_n for name, status in statuses.items()}
            self.estimator.update(now, frame.poses, thrusts)
            if runner is None:
                runner, phase_start = self._start(index, now)
            if (words := self.lateness.update(missed)) is not None:
                step, behind = runner.step, self.lateness.behind
                self._emit(Transition(now, step.index, step.action, runner.state, words, behind))
            command = Command()
            if abort_until is not None and self._estop and ending is not State.STOPPED:
                reason = self._cut_motors_while_ending(now, runner, reason, ending)
                ending = State.STOPPED
            elif abort_until is None:
                verdict = self.monitor.update(
                    now,
                    self.estimator.last_seen(),
                    {name: s.link for name, s in statuses.items()},
                    self._estop,
                    required=self._required(runner),
                    faults={name: s.fault for name, s in statuses.items() if s.fault},
                )
                abort = self._abort_reason(verdict)
                if abort is not None:
                    outcome, reason = abort
                    self._record_phase(runner, phase_start, now, False)
                    abort_until = now + ABORT_WAIT_S
                    self._emit(
                        Transition(
                            now,
                            runner.step.index,
                            runner.step.action,
                            runner.state,
                            f"aborting: {reason}",
                            warning=True,
                        )
                    )
                    if verdict.action is SafetyAction.EMERGENCY_STOP:
                        self.fleet.emergency_stop()
                        ending = State.STOPPED
                    else:
                        self.fleet.land(ABORT_LAND_S)
                        ending = State.LANDING
                else:
                    self._note_safety_hold(now, runner, verdict)
                    if self._switch_requested:
                        runner, phase_start = self._switch(runner, phase_start, now)
                    command = self._operate(runner, verdict, now)
            sent = self._execute(command)
            self.fleet.forward_mocap(frame)
            compute_ms = (time.perf_counter() - started) * 1e3
            tip = self._tip(runner)  # once a tick: the recorder and the subscribers share it
            self._record_tick(frame, runner, index, compute_ms, missed, tip[0])
            self._publish(frame, runner, sent, statuses, compute_ms, ending, missed, tip)
            if abort_until is not None:
                if now >= abort_until:
                    break
                continue
            if runner.finished:
                self._record_phase(runner, phase_start, now, runner.success)
                if not runner.success:
                    outcome, reason = Outcome.FAILED, f"step {index + 1} ({runner.step.action}): "
                    reason += runner.reason
                    abort_until = now + ABORT_WAIT_S
                    self.fleet.land(ABORT_LAND_S)
                    ending = State.LANDING
                    words = f"landing: step {index + 1} failed"
                    self._emit(Transition(now, index, runner.step.action, ending, words, True))
                    continue
                self._faces_before += runner.faces_rolled
                index += 1
                runner = None
                if index >= len(self.plan):
                    break
        if runner is not None:  # an aborted step: its faces count as rolled too
            self._faces_before += runner.faces_rolled
        if ending is not State.STOPPED:  # an emergency stop has locked them already
            await self._disarm(min(index, len(self.plan) - 1))
        wall = time.perf_counter() - wall_start
        self.recorder.faces_rolled = self._faces_before
        success = outcome is Outcome.COMPLETED
        metrics = compute_metrics(self.recorder, success=success, wall_time_s=wall)
        return FlightResult(outcome, reason, metrics)

    async def _disarm(self, step: int) -> None:
        """Disarm the landed vehicles and tick on the ground until they say so (or
        :data:`DISARM_TIMEOUT_S` passes: a warning names the vehicles still armed)."""
        self.fleet.disarm()
        action = self.plan[step].action
        deadline: float | None = None
        while True:
            frame, started, statuses, missed = await self._ground_frame()
            now = frame.time_s
            if self._estop:
                self.fleet.emergency_stop()
            armed = [
                name
                for name, status in statuses.items()
                if status.armed and status.link is LinkState.CONNECTED
            ]
            deadline = now + DISARM_TIMEOUT_S if deadline is None else deadline
            self._publish_ground(frame, started, statuses, State.DONE, missed, step)
            # Still the flight (the vehicles were armed): counted like its other ticks.
            ms = (time.perf_counter() - started) * 1e3
            tilt = self._tip(None)[0]  # cheap on the ground: no face is being tipped
            tip = None if math.isnan(tilt) else tilt
            self.recorder.add_tick(self._flight_time(now), ms, missed, step, box_tilt=tip)
            if not armed:
                unreachable = [
                    name for name, st in statuses.items() if st.link is not LinkState.CONNECTED
                ]
                if not unreachable:
                    self._emit(Transition(now, step, action, State.DONE, "landed and disarmed"))
                    return
                words = f"landed; {', '.join(unreachable)} not disarmed: its link is lost — "
                words += "disarm it by hand before approaching"
                self._emit(Transition(now, step, action, State.DONE, words, True))
                return
            if now > deadline:
                words = f"{', '.join(armed)} still reports armed {DISARM_TIMEOUT_S:.0f} s after "
                words += "the disarm request: disarm it by hand before approaching"
                self._emit(Transition(now, step, action, State.DONE, words, True))
                return

    def _cut_motors_while_ending(
        self, now: float, runner: StepRunner, reason: str, ending: State | None
    ) -> str:
        """An emergency stop while the vehicles land (an abort, Land, Ctrl-C): motors off now.

        The safety monitor no longer runs once an abort is under way, so the request is taken
        here; it wins over the landing. Returns the flight's reason with the stop added.
        """
        self.fleet.emergency_stop()
        during = "the landing" if ending is State.LANDING else "the abort"
        words = f"emergency stop requested during {during}: motors off"
        self._emit(
            Transition(now, runner.step.index, runner.step.action, runner.state, words, True)
        )
        return f"{reason}; then {words}"

    async def _wait_for_start(self) -> bool:
        """Tick on the ground until the operator starts (True) or stops (False) the flight.

        A start is refused (with a warning) while mocap does not see every body fresh.
        """
        first = self.plan[0]
        while True:
            frame, started, statuses, missed = await self._ground_frame()
            now = frame.time_s
            if self._estop:
                self.fleet.emergency_stop()  # nothing should be armed; cut anyway
                self._stop_reason = self._stop_reason or "emergency stop before take-off"
            if self._stop_reason is not None:
                self.waiting = False
                return False
            if self._start_requested:
                self._start_requested = False
                unseen = [
                    name
                    for name, seen in self.estimator.last_seen().items()
                    if seen is None or now - seen > self.limits.mocap_timeout_s
                ]
                if unseen:
                    words = f"cannot start: mocap does not see {', '.join(unseen)}"
                    self._emit(Transition(now, 0, first.action, State.WAITING, words, True))
                else:
                    self.waiting = False
                    return True
            self._publish_ground(frame, started, statuses, State.WAITING, missed)

    async def _settle_estimators(self) -> tuple[Outcome, str] | None:
        """Reset the onboard estimators and tick on the ground until they settle on the mocap.

        Returns None once every vehicle reports its estimator settled (at once for vehicles
        that estimate from something else), or why the flight ends before take-off.
        """
        self.fleet.reset_estimators()
        deadline: float | None = None
        while unsettled := [n for n, s in self.fleet.status().items() if not s.estimator_ready]:
            frame, started, statuses, missed = await self._ground_frame()
            now = frame.time_s
            if deadline is None:
                deadline = now + ESTIMATOR_SETTLE_TIMEOUT_S
                words = f"waiting for the onboard estimators of {', '.join(unsettled)} to settle"
                self._emit(Transition(now, 0, self.plan[0].action, State.PREFLIGHT, words))
            if self._estop:
                self.fleet.emergency_stop()
                return Outcome.INTERRUPTED, "emergency stop before take-off"
            if self._stop_reason is not None:
                return Outcome.INTERRUPTED, self._stop_reason
            lost = [
                name for name, status in statuses.items() if status.link is not LinkState.CONNECTED
            ]
            if lost:
                return Outcome.ABORTED, f"link lost before take-off: {', '.join(lost)}"
            if now > deadline:
                return Outcome.FAILED, (
                    f"the onboard estimator of {', '.join(unsettled)} did not settle on the "
                    f"mocap within {ESTIMATOR_SETTLE_TIMEOUT_S:.0f} s: check that mocap tracks "
                    "it under the name in the mission and that its poses reach it"
                )
            self._publish_ground(frame, started, statuses, State.PREFLIGHT, missed)
        return None

    async def _wait_armed(self) -> tuple[Outcome, str] | None:
        """Tick on the ground until every vehicle reports armed (at once for vehicles that
        arm as they are told; an autopilot may take a moment, or refuse).

        Returns None once all are armed, or why the flight ends before take-off: a vehicle's
        refusal in its words (then every vehicle is told to disarm), a lost link, a stop, or
        :data:`ARM_TIMEOUT_S` without it.
        """
        deadline: float | None = None
        while True:
            statuses = self.fleet.status()
            faults = [f"{name}: {s.fault}" for name, s in statuses.items() if s.fault]
            if faults:
                self.fleet.disarm()
                return Outcome.FAILED, "; ".join(faults)
            unarmed = [name for name, status in statuses.items() if not status.armed]
            if not unarmed:
                return None
            frame, started, statuses, missed = await self._ground_frame()
            now = frame.time_s
            deadline = now + ARM_TIMEOUT_S if deadline is None else deadline
            if self._estop:
                self.fleet.emergency_stop()
                return Outcome.INTERRUPTED, "emergency stop before take-off"
            if self._stop_reason is not None:
                self.fleet.disarm()
                return Outcome.INTERRUPTED, self._stop_reason
            lost = [n for n, status in statuses.items() if status.link is not LinkState.CONNECTED]
            if lost:
                self.fleet.disarm()
                return Outcome.ABORTED, f"link lost before take-off: {', '.join(lost)}"
            if now > deadline:
                self.fleet.disarm()
                return Outcome.FAILED, (
                    f"{', '.join(unarmed)} did not report armed within {ARM_TIMEOUT_S:.0f} s"
                )
            self._publish_ground(frame, started, statuses, State.PREFLIGHT, missed)

    async def _ground_frame(self) -> tuple[MocapFrame, float, dict[str, VehicleStatus], int]:
        """The next frame on the ground, estimated and forwarded: frame, start time, statuses
        and the frames missed since the previous tick."""
        frame = await self.mocap.next_frame()
        started = time.perf_counter()
        missed = self._missed_since_last_tick()
        statuses = self.fleet.status()
        thrusts = {name: status.thrust_n for name, status in statuses.items()}
        self.estimator.update(frame.time_s, frame.poses, thrusts)
        self.fleet.forward_mocap(frame)  # onboard estimators converge before take-off
        self._hold_requested = self._switch_requested = False  # nothing to hold or switch
        return frame, started, statuses, missed

    def _publish_ground(
        self,
        frame: MocapFrame,
        started: float,
        statuses: dict[str, VehicleStatus],
        state: State,
        missed: int,
        step: int = 0,
    ) -> None:
        """Publish a tick on the ground (nothing sent) to the subscribers."""
        report = TickReport(
            frame,
            step,
            self.plan[step].action,
            state.value,
            {},
            statuses,
            (time.perf_counter() - started) * 1e3,
            None,
            self.estimator.box(frame.time_s),
            None,
            False,
            self._tensions(statuses),
            box_tip_rad=self._tip(None)[0],
            faces_rolled=self._faces_before,
            missed_frames=missed,
            flight_start_s=self.flight_start_s,
        )
        for subscriber in self.tick_subscribers:
            subscriber(report)

    def _operate(self, runner: StepRunner, verdict: SafetyVerdict, now: float) -> Command:
        """This tick's command when no abort is under way: hold or fly the step."""
        if verdict.action is SafetyAction.HOLD:
            return Command(hold_setpoints(self._last_setpoints, self._cable_feedforward()))
        if self._hold_requested != self.held:
            self.held = self._hold_requested
            words = "held by the operator" if self.held else "resumed by the operator"
            self._emit(Transition(now, runner.step.index, runner.step.action, runner.state, words))
            if not self.held:
                command = runner.resume(now, self.estimator)
                self._flush(runner)
                return command
        if self.held:
            return Command(self._hold_here(now))
        command = runner.tick(now, self.estimator)
        self._flush(runner)
        return command

    def _hold_here(self, now: float) -> dict[str, Setpoint]:
        """Hold the last setpoints, or where the vehicles are (during a high-level command)."""
        if self._last_setpoints:
            return hold_setpoints(self._last_setpoints, self._cable_feedforward())
        here = {}
        for name in VEHICLES:
            state = self.estimator.vehicle(name, now)
            if state is not None:
                here[name] = Setpoint(vector(state.position), yaw_rad=state.yaw_rad)
        return hold_setpoints(here, self._cable_feedforward())

    def _cable_feedforward(self) -> dict[str, np.ndarray]:
        """Per quad, the vertical part of −F/m of the estimated cable force (m/s²), for holds.

        It keeps a held quad at its height under the cable's weight and downward pull; the
        horizontal part is left out: fed forward against a box it would keep dragging it.
        Empty when the mission turns tension feed-forward off.
        """
        if not self.mission.controller.tension_feedforward:
            return {}
        feedforward = {}
        for name, mass in zip(VEHICLES, self.flight.masses_kg, strict=True):
            force = self.estimator.cable_force(name)
            if force is not None:
                feedforward[name] = np.array([0.0, 0.0, -force[2] / mass])
        return feedforward

    def _switch(
        self, runner: StepRunner, phase_start: float, now: float
    ) -> tuple[StepRunner, float]:
        """Replace a drag by rolls or a roll by a drag, from where the box is now."""
        self._switch_requested = False
        step = runner.step
        box = self.estimator.box(now)
        if box is None or step.action not in ("drag", "roll"):
            why = "mocap does not see the box" if box is None else f"this is a {step.action} step"
            words = f"cannot switch between drag and roll: {why}"
            self._emit(Transition(now, step.index, step.action, runner.state, words, True))
            return runner, phase_start
        here = BoxPose(float(box.position[0]), float(box.position[1]), box.yaw_rad)
        switched = switch_action(self.mission, step, here)
        words = f"switched to {switched.action} by the operator"
        self._emit(Transition(now, step.index, step.action, runner.state, words))
        for doubt in pull_warnings(switched, self.limits.min_altitude_m):
            words = f"the switched {switched.action} may fail here: {doubt}"
            self._emit(Transition(now, step.index, step.action, runner.state, words, True))
        self._record_phase(runner, phase_start, now, False)
        self._faces_before += runner.faces_rolled
        self.plan = (*self.plan[: step.index], switched, *self.plan[step.index + 1 :])
        self.held = self._hold_requested = False
        return self._start(step.index, now)

    def _note_safety_hold(self, now: float, runner: StepRunner, verdict: SafetyVerdict) -> None:
        """Tell the operator when stale mocap starts and stops holding the vehicles."""
        holding = verdict.action is SafetyAction.HOLD
        if holding == self._safety_hold:
            return
        self._safety_hold = holding
        words = verdict.reason if holding else "mocap fresh again: carrying on"
        self._emit(
            Transition(now, runner.step.index, runner.step.action, runner.state, words, holding)
        )

    def _tensions(self, statuses: dict[str, VehicleStatus]) -> dict[str, float]:
        """Estimated cable tension per quad (N); nan while it is not flying (the floor then
        carries what the estimate would count as the cable's pull)."""
        tensions = {}
        for name in VEHICLES:
            status = statuses.get(name)
            flying = status is not None and status.flying
            tensions[name] = self.estimator.tension_n(name) if flying else math.nan
        return tensions

    def _publish(
        self,
        frame: MocapFrame,
        runner: StepRunner,
        sent: dict[str, Setpoint],
        statuses: dict[str, VehicleStatus],
        compute_ms: float,
        ending: State | None,
        missed: int,
        tip: tuple[float, float],
    ) -> None:
        """Publish a flying tick; once aborting, its state is ``ending`` and no reference."""
        aborting = ending is not None
        report = TickReport(
            frame,
            runner.step.index,
            runner.step.action,
            runner.state.value if ending is None else ending.value,
            sent,
            statuses,
            compute_ms,
            None if aborting else runner.desired_box(),
            self.estimator.box(frame.time_s),
            runner.step.contact,
            not aborting and runner.state in (State.INITIAL_CONTACT, State.ACTION),
            self._tensions(statuses),
            self.held,
            *tip,
            self._faces_before + runner.faces_rolled,
            missed,
            self.flight_start_s,
        )
        for subscriber in self.tick_subscribers:
            subscriber(report)

    def _tip(self, runner: StepRunner | None) -> tuple[float, float]:
        """The box's reported tip and the wanted one (see :class:`TickReport`): a quarter turn
        for each face rolled in the flight, plus the face being tipped now, or else the box's
        de-noised tilt off the face it rests on (the wanted tip: nan)."""
        faces = self._faces_before + (0 if runner is None else runner.faces_rolled)
        rolled = faces * math.pi / 2
        face = None if runner is None else runner.face_tip(self.estimator)
        if face is None:
            return rolled + self.estimator.steady_box_tilt_rad, math.nan
        return rolled + face[0], rolled + face[1]

    def _start(self, index: int, now: float) -> tuple[StepRunner, float]:
        runner = make_runner(self.plan[index], self.flight)
        command = runner.begin(now, self.estimator)
        self._flush(runner)
        self._execute(command)
        return runner, now

    def _required(self, runner: StepRunner) -> tuple[str, ...]:
        """Bodies whose mocap the current step cannot do without."""
        if runner.step.contact is not None:
            return (*VEHICLES, "box")
        return VEHICLES

    def _abort_reason(self, verdict: SafetyVerdict) -> tuple[Outcome, str] | None:
        if self._stop_reason is not None:
            return Outcome.INTERRUPTED, self._stop_reason
        if verdict.action in (SafetyAction.LAND, SafetyAction.EMERGENCY_STOP):
            return Outcome.ABORTED, verdict.reason
        return None

    def _execute(self, command: Command) -> dict[str, Setpoint]:
        if command.high_level is not None:
            hl = command.high_level
            if hl.kind == "takeoff":
                self.fleet.takeoff(hl.height_m, hl.duration_s)
            else:
                self.fleet.land(hl.duration_s)
            self._last_setpoints = {}
        if not command.setpoints:
            return {}
        setpoints, _ = clamp_setpoints(command.setpoints, self.limits)
        self.fleet.send_setpoints(setpoints)
        self._last_setpoints = setpoints
        return setpoints

    def _flush(self, runner: StepRunner) -> None:
        for transition in runner.transitions:
            self._emit(transition)
        runner.transitions.clear()

    def _emit(self, transition: Transition) -> None:
        for subscriber in self.transition_subscribers:
            subscriber(transition)

    def _flight_time(self, time_s: float) -> float:
        """``time_s`` (the frames' clock) as time since the flight began (s)."""
        return time_s - (time_s if self.flight_start_s is None else self.flight_start_s)

    def _record_phase(self, runner: StepRunner, start: float, end: float, success: bool) -> None:
        name = f"{runner.step.index + 1}:{runner.step.action}"
        start, end = self._flight_time(start), self._flight_time(end)
        self.recorder.add_phase(name, runner.step.action, start, end, success)

    def _missed_since_last_tick(self) -> int:
        """Frames the mocap source counted as missed since this was last asked."""
        missed = self.mocap.missed_frames - self._missed_seen
        self._missed_seen = self.mocap.missed_frames
        return missed

    def _record_tick(
        self,
        frame: MocapFrame,
        runner: StepRunner,
        index: int,
        ms: float,
        missed: int,
        tip_rad: float,
    ) -> None:
        desired = runner.desired_box()
        box = self.estimator.box(frame.time_s)
        flight_time_s = self._flight_time(frame.time_s)
        tip = None if math.isnan(tip_rad) else tip_rad
        if desired is not None and box is not None:
            self.recorder.add_tick(
                flight_time_s,
                ms,
                missed,
                index,
                np.array(box.position),
                desired[0],
                box.yaw_rad,
                desired[1],
                tip,
            )
        else:
            self.recorder.add_tick(flight_time_s, ms, missed, index, box_tilt=tip)
