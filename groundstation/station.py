"""The station: one asyncio loop, one tick per mocap frame.

Each frame: estimate (box pose, velocity, yaw and tilt; quads' motion; cable forces), check
freshness and links (safety monitor), run the plan step's state machine, clamp its setpoints
to the safety limits, send them, forward the mocap, and publish the tick to subscribers
(progress printer, recorder, dashboard). The tick never waits on I/O: drivers queue their
sends. Its compute time is measured (the frame budget is 1 / rate).

Stopping: the mission ends, the safety monitor decides to land (stale mocap, lost link),
an emergency stop is requested, or :meth:`Station.request_stop` is called (Ctrl-C) — then
both vehicles land, the loop keeps ticking until they are down, and :meth:`run` returns.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

import numpy as np

from drivers.base import FleetDriver
from groundstation.box import ContactGeometry
from groundstation.estimation import Estimator
from groundstation.metrics import FlightMetrics, FlightRecorder, compute_metrics
from groundstation.mission.plan import box_geometry, build_plan, vehicle_profiles
from groundstation.mission.schema import Mission
from groundstation.mocap.source import MocapSource
from groundstation.safety import (
    SafetyAction,
    SafetyLimits,
    SafetyMonitor,
    SafetyVerdict,
    clamp_setpoints,
    hold_setpoints,
)
from groundstation.state_machine import (
    Command,
    Flight,
    State,
    StepRunner,
    Transition,
    make_runner,
)
from groundstation.types import VEHICLES, BoxState, MocapFrame, Setpoint, VehicleStatus

ABORT_LAND_S = 3.0
ABORT_WAIT_S = ABORT_LAND_S + 1.5


class Outcome(Enum):
    """How a flight ended; the CLI maps it to an exit code."""

    COMPLETED = "completed"
    FAILED = "failed"
    ABORTED = "aborted by safety"
    INTERRUPTED = "interrupted"


@dataclass(frozen=True, slots=True)
class TickReport:
    """What one tick did, for subscribers (progress printer, recorder, dashboard)."""

    frame: MocapFrame
    step: int
    action: str
    state: str
    setpoints: dict[str, Setpoint]
    statuses: dict[str, VehicleStatus]
    compute_ms: float
    desired_box: tuple[np.ndarray, float] | None
    box: BoxState | None
    contact: ContactGeometry | None
    in_contact: bool


@dataclass(frozen=True, slots=True)
class FlightResult:
    """The flight's end: outcome, why, and its metrics."""

    outcome: Outcome
    reason: str
    metrics: FlightMetrics


class Station:
    """Flies one mission with a fleet driver and a mocap source."""

    def __init__(self, mission: Mission, fleet: FleetDriver, mocap: MocapSource) -> None:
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
        self.transition_subscribers: list[Callable[[Transition], None]] = []
        self.tick_subscribers: list[Callable[[TickReport], None]] = []
        self._stop_reason: str | None = None
        self._estop = False
        self._last_setpoints: dict[str, Setpoint] = {}
        self._missed_seen = 0

    # --- control from outside the loop (signal handlers, dashboard) ----------------------

    def request_stop(self, reason: str = "interrupted by the user") -> None:
        """Land both vehicles and end the flight (Ctrl-C)."""
        self._stop_reason = self._stop_reason or reason

    def request_emergency_stop(self) -> None:
        """Motors off now."""
        self._estop = True

    # --- the loop ------------------------------------------------------------------------

    async def run(self) -> FlightResult:
        """Fly the plan; always returns (never raises for a flight problem)."""
        wall_start = time.perf_counter()
        await self.fleet.connect()
        self.fleet.arm()
        index, runner = 0, None
        outcome, reason = Outcome.COMPLETED, "every step done"
        abort_until: float | None = None
        phase_start = 0.0
        while True:
            frame = await self.mocap.next_frame()
            started = time.perf_counter()
            now = frame.time_s
            statuses = self.fleet.status()
            thrusts = {name: status.thrust_n for name, status in statuses.items()}
            self.estimator.update(now, frame.poses, thrusts)
            if runner is None:
                runner, phase_start = self._start(index, now)
            command = Command()
            if abort_until is None:
                verdict = self.monitor.update(
                    now,
                    self.estimator.last_seen(),
                    {name: s.link for name, s in statuses.items()},
                    self._estop,
                    required=self._required(runner),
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
                        )
                    )
                    if verdict.action is SafetyAction.EMERGENCY_STOP:
                        self.fleet.emergency_stop()
                    else:
                        self.fleet.land(ABORT_LAND_S)
                elif verdict.action is SafetyAction.HOLD:
                    command = Command(hold_setpoints(self._last_setpoints))
                else:
                    command = runner.tick(now, self.estimator)
                    self._flush(runner)
            sent = self._execute(command)
            self.fleet.forward_mocap(frame)
            compute_ms = (time.perf_counter() - started) * 1e3
            self._record_tick(frame, runner, index, compute_ms)
            report = TickReport(
                frame,
                runner.step.index,
                runner.step.action,
                runner.state.value,
                sent,
                statuses,
                compute_ms,
                runner.desired_box(),
                self.estimator.box(now),
                runner.step.contact,
                runner.state in (State.INITIAL_CONTACT, State.ACTION),
            )
            for subscriber in self.tick_subscribers:
                subscriber(report)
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
                    continue
                index += 1
                runner = None
                if index >= len(self.plan):
                    break
        wall = time.perf_counter() - wall_start
        success = outcome is Outcome.COMPLETED
        metrics = compute_metrics(self.recorder, success=success, wall_time_s=wall)
        return FlightResult(outcome, reason, metrics)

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

    def _record_phase(self, runner: StepRunner, start: float, end: float, success: bool) -> None:
        name = f"{runner.step.index + 1}:{runner.step.action}"
        self.recorder.add_phase(name, runner.step.action, start, end, success)

    def _record_tick(self, frame: MocapFrame, runner: StepRunner, index: int, ms: float) -> None:
        desired = runner.desired_box()
        box = self.estimator.box(frame.time_s)
        missed = self.mocap.missed_frames > self._missed_seen
        self._missed_seen = self.mocap.missed_frames
        if desired is not None and box is not None:
            self.recorder.add_tick(
                frame.time_s,
                ms,
                missed,
                index,
                np.array(box.position),
                desired[0],
                box.yaw_rad,
                desired[1],
                box.tilt_rad,
            )
        else:
            tilt = box.tilt_rad if box is not None else None
            self.recorder.add_tick(frame.time_s, ms, missed, index, box_tilt=tilt)
