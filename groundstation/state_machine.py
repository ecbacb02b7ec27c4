"""The plan, step by step: take-off, free-catenary moves, drag and roll, hold, land.

Each plan step runs in a :class:`StepRunner` that turns the estimates of one tick into a
:class:`Command` (setpoints to stream, or a high-level take-off / land). Drag and roll steps
run the paper's interaction states (§III):

- FREE: fly the free catenary to the approach pose behind the box — cable across the box's
  heading, its lowest point just above the contact height, on the side opposite the motion;
- INITIAL_CONTACT: close in until the legs are straight at the contact angles, the cable
  pressed on the rear face (checked from geometry and the estimated cable tension): first
  level, until the quads are just past the rear face and the cable's loop meets it at the
  contact height, then in to the contact places;
- ACTION: track the drag path with the box controller, or tip the box over its front edge.

A box that stops following (the cable slipped off) sends the step back to FREE for a bounded
number of retries. Every transition carries a reason for people.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from groundstation.box import (
    BoxGeometry,
    BoxReference,
    centre_travel_when_tipped_m,
    pivot_point,
    reference_along,
    tipping_reference,
)
from groundstation.control.box_control import BoxController, Placer, placement_setpoints
from groundstation.control.free_flight import (
    FormationMove,
    FormationPose,
    formation_of,
    formation_setpoints,
)
from groundstation.estimation import Estimator
from groundstation.formation import sag_profile
from groundstation.mission.plan import PlannedStep
from groundstation.mission.schema import Mission, MoveStep, TakeoffStep
from groundstation.reports import State, Transition
from groundstation.trajectories import TipProfile, time_scaling
from groundstation.types import VEHICLES, Setpoint, vector

APPROACH_SPEED_M_S = 0.3
APPROACH_CLEARANCE_M = 0.2
"""How far behind the box's rear face the approach ends (beyond the box's half length)."""
PAST_FACE_M = 0.03
"""How far past the rear face the quads close in level before they go to their places."""
REACH_FACE_S = 1.2
CONTACT_DURATION_S = 2.0
SETTLE_S = 0.4
SLIP_DISTANCE_M = 0.3
ENGAGED_TENSION_N = 0.03
BALANCE_RAD = math.pi / 4
TIP_GAIN = 1.0
ROLL_REST_TILT_RAD = 0.15
ROLL_SLIDE_M = 0.03
"""A roll whose box moves this much further than tipping alone explains has slid (m)."""
LANDED_HEIGHT_M = 0.1
"""A quad lower than this (its mocap body, m) is on the floor."""
LANDED_DRIFT_M = 0.01
"""A quad that stays this close (m) to where it came down is standing still (slower than
4 cm/s over the hold): a bound on the distance, not on the speed estimate, which 1 mm of
mocap noise alone keeps near 5 cm/s."""
LANDED_HOLD_S = 0.25
"""How long both quads stay down and still before the landing counts as done (s)."""
LANDED_TIMEOUT_S = 1.0
"""How long after the landing's duration the station waits for both quads to be down (s)."""


@dataclass(frozen=True, slots=True)
class HighLevel:
    """A command to the vehicles' own commanders."""

    kind: Literal["takeoff", "land"]
    height_m: float
    duration_s: float


@dataclass(frozen=True, slots=True)
class Command:
    """What the station sends this tick (nothing, setpoints, or a high-level command)."""

    setpoints: dict[str, Setpoint] | None = None
    high_level: HighLevel | None = None


@dataclass(frozen=True, slots=True)
class Flight:
    """What every runner needs of the mission: geometry, masses, controller settings."""

    mission: Mission
    box: BoxGeometry
    masses_kg: tuple[float, float]

    @property
    def cable_length_m(self) -> float:
        return self.mission.cable.length_m


class StepRunner:
    """Runs one plan step; subclasses implement ``_begin`` and ``_tick``."""

    def __init__(self, step: PlannedStep, flight: Flight) -> None:
        self.step = step
        self.flight = flight
        self.state = State.FLYING
        self.finished = False
        self.success = False
        self.reason = ""
        self.transitions: list[Transition] = []
        self.started_s = 0.0
        self.faces_rolled = 0
        """Faces the box has been rolled over in this step (box steps)."""

    def face_tip(self, estimator: Estimator) -> tuple[float, float] | None:
        """While a roll tips the box over a face: how far it has tipped about the pivot edge
        since the face began, and how far the profile wants it now (rad). None otherwise."""
        return None

    def _enter(self, now_s: float, state: State, reason: str, warning: bool = False) -> None:
        self.state = state
        self.transitions.append(
            Transition(now_s, self.step.index, self.step.action, state, reason, warning)
        )

    def _finish(self, now_s: float, success: bool, reason: str, warning: bool = False) -> None:
        self.finished, self.success, self.reason = True, success, reason
        self._enter(now_s, State.DONE, reason, warning)

    def begin(self, now_s: float, estimator: Estimator) -> Command:
        """Start the step."""
        self.started_s = now_s
        return self._begin(now_s, estimator)

    def tick(self, now_s: float, estimator: Estimator) -> Command:
        """One tick of the step."""
        return self._tick(now_s, estimator)

    def resume(self, now_s: float, estimator: Estimator) -> Command:
        """Carry on after the operator held the vehicles: by default the step starts again
        from where the vehicles are (a move flies to its goal in its full time)."""
        return self.begin(now_s, estimator)

    def desired_box(self) -> tuple[np.ndarray, float] | None:
        """The box reference being tracked now (position, yaw), or None."""
        return None

    def _begin(self, now_s: float, estimator: Estimator) -> Command:
        raise NotImplementedError

    def _tick(self, now_s: float, estimator: Estimator) -> Command:
        raise NotImplementedError


def _positions(estimator: Estimator, now_s: float) -> list[np.ndarray]:
    states = [estimator.vehicle(name, now_s) for name in VEHICLES]
    return [np.array(s.position) if s else np.zeros(3) for s in states]


class TakeoffRunner(StepRunner):
    """High-level take-off of both quads; done when both hover at the height."""

    _climb: _Segment | None = None

    def _begin(self, now_s: float, estimator: Estimator) -> Command:
        spec = self.step.spec
        assert isinstance(spec, TakeoffStep)
        self._enter(now_s, State.TAKING_OFF, f"climbing to {spec.height_m:g} m")
        return Command(high_level=HighLevel("takeoff", spec.height_m, spec.duration_s))

    def resume(self, now_s: float, estimator: Estimator) -> Command:
        """After a hold the vehicles follow streamed setpoints, which the high-level commander
        cannot take back (a take-off would be refused): climb on with streamed setpoints."""
        spec = self.step.spec
        assert isinstance(spec, TakeoffStep)
        here = tuple(_positions(estimator, now_s))
        goal = tuple(np.array([p[0], p[1], spec.height_m]) for p in here)
        self.started_s = now_s
        self._climb = _Segment(here, goal, now_s, spec.duration_s)  # type: ignore[arg-type]
        self._enter(now_s, State.TAKING_OFF, f"climbing on to {spec.height_m:g} m")
        return Command(self._climb.setpoints(now_s))

    def _tick(self, now_s: float, estimator: Estimator) -> Command:
        spec = self.step.spec
        assert isinstance(spec, TakeoffStep)
        if now_s - self.started_s >= spec.duration_s + SETTLE_S:
            heights = [p[2] for p in _positions(estimator, now_s)]
            ok = all(abs(h - spec.height_m) < 0.1 for h in heights)
            words = ", ".join(f"{h:.2f}" for h in heights)
            self._finish(now_s, ok, f"hovering at {words} m" if ok else f"stuck at {words} m")
        return Command(None if self._climb is None else self._climb.setpoints(now_s))


class LandRunner(StepRunner):
    """High-level landing of both quads; their commanders stop the motors.

    Done once the landing's duration has passed and the mocap has seen both quads down
    (below :data:`LANDED_HEIGHT_M`) and still (within :data:`LANDED_DRIFT_M` of where they
    came down) for :data:`LANDED_HOLD_S`; failed if they are not down
    :data:`LANDED_TIMEOUT_S` later.
    """

    _down: tuple[float, list[np.ndarray]] | None = None
    """Since when (s) and where both quads have stood down and still, if they have."""

    def _begin(self, now_s: float, estimator: Estimator) -> Command:
        self._enter(now_s, State.LANDING, "descending")
        return Command(high_level=HighLevel("land", 0.0, self.step.duration_s))

    def _tick(self, now_s: float, estimator: Estimator) -> Command:
        states = [estimator.vehicle(name, now_s) for name in VEHICLES]
        here = [state.position for state in states if state is not None]
        down = len(here) == len(states) and all(p[2] < LANDED_HEIGHT_M for p in here)
        if not down:
            self._down = None
        elif self._down is None or any(
            float(np.linalg.norm(p - q)) > LANDED_DRIFT_M
            for p, q in zip(here, self._down[1], strict=True)
        ):
            self._down = (now_s, here)
        elapsed = now_s - self.started_s
        if elapsed < self.step.duration_s:
            return Command()
        if self._down is not None and now_s - self._down[0] >= LANDED_HOLD_S:
            self._finish(now_s, True, "landed")
        elif elapsed >= self.step.duration_s + LANDED_TIMEOUT_S:
            heights = [p[2] for p in _positions(estimator, now_s)]
            ok = all(h < LANDED_HEIGHT_M for h in heights)
            words = ", ".join(f"{h:.2f}" for h in heights)
            reason = "landed, still moving" if ok else f"still in the air at {words} m"
            self._finish(now_s, ok, reason)
        return Command()


class FormationRunner(StepRunner):
    """Free-catenary move (or hold: a move to where it is) with cable feed-forward."""

    def _begin(self, now_s: float, estimator: Estimator) -> Command:
        cf1, cf2 = _positions(estimator, now_s)
        length = self.flight.cable_length_m
        span = min(float(np.hypot(*(cf2 - cf1)[:2])), 0.98 * length)
        start = formation_of(cf1, cf2, sag_profile(max(span, 0.05), length).sag_m)
        spec = self.step.spec
        if isinstance(spec, MoveStep):
            goal = formation_of_goal(spec)
            reason = f"moving the cable to its lowest point {tuple(spec.lowest_point_m)}"
        else:
            goal, reason = start, "holding"
        self._move = FormationMove(start, goal, self.step.duration_s)
        self._enter(now_s, State.FLYING, reason)
        return self._tick(now_s, estimator)

    def _tick(self, now_s: float, estimator: Estimator) -> Command:
        elapsed = now_s - self.started_s
        if elapsed >= self.step.duration_s + SETTLE_S:
            self._finish(now_s, True, "formation reached")
        cable = self.flight.mission.cable
        return Command(
            formation_setpoints(
                self._move.reference(elapsed),
                cable.length_m,
                cable.linear_density_kg_m,
                self.flight.masses_kg,
                self.flight.mission.safety.max_span_ratio,
            )
        )


def formation_of_goal(spec: MoveStep) -> FormationPose:
    """The formation pose a move step asks for."""
    return FormationPose(vector(spec.lowest_point_m), spec.yaw_rad, spec.span_m)


@dataclass(frozen=True, slots=True)
class _Segment:
    """A rest-to-rest min-jerk move of both quads from one pair of places to another."""

    start: tuple[np.ndarray, np.ndarray]
    goal: tuple[np.ndarray, np.ndarray]
    start_s: float
    duration_s: float

    def setpoints(self, now_s: float) -> dict[str, Setpoint]:
        tau = min(max((now_s - self.start_s) / self.duration_s, 0.0), 1.0)
        s, ds, dds = time_scaling(tau, "min_jerk")
        result = {}
        for name, a, b in zip(VEHICLES, self.start, self.goal, strict=True):
            delta = b - a
            result[name] = Setpoint(
                vector(a + s * delta),
                vector(delta * ds / self.duration_s),
                vector(delta * dds / self.duration_s**2),
            )
        return result

    def done(self, now_s: float) -> bool:
        return now_s - self.start_s >= self.duration_s + SETTLE_S


class BoxRunner(StepRunner):
    """Drag or roll: FREE → INITIAL_CONTACT → ACTION, with retries."""

    def __init__(self, step: PlannedStep, flight: Flight) -> None:
        super().__init__(step, flight)
        assert step.contact is not None
        self.contact = step.contact
        self._placer = Placer(flight.box, step.contact)
        self._retries_left = getattr(step.spec, "max_retries", 2)
        self._path_time_s = 0.0
        self._last_tick_s = 0.0
        self._desired: tuple[np.ndarray, float] | None = None
        self._face_pivot: np.ndarray | None = None
        self._face_start_rotation = np.eye(3)
        self._wanted_tip_rad = 0.0
        self._closing_in = False
        gains = flight.mission.controller
        self._controller = BoxController(gains, 3.0, flight.mission.box.mass_kg)
        self._feedforward = 1.0 if gains.tension_feedforward else 0.0

    # --- geometry ------------------------------------------------------------------------

    def _heading(self) -> float:
        if self.step.roll is not None:
            return self.step.roll.heading_rad
        assert self.step.box_path is not None
        return self.step.box_path.sample(self._path_time_s).yaw_rad

    def _resting_reference(self, estimator: Estimator, now_s: float) -> BoxReference:
        box = estimator.box(now_s)
        centre = np.array(box.position) if box else np.zeros(3)
        centre[2] = self.flight.box.height_m / 2.0
        return BoxReference(centre, yaw_rad=self._heading())

    def _approach(self, action: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Behind the box along its heading, high enough for the cable to clear the floor."""
        heading = self._heading()
        c = self.contact
        back = c.leg_length_m * math.cos(c.gamma_rad) * math.cos(c.alpha_rad)
        back += self._approach_to_face_m()
        behind = back * np.array([math.cos(heading), math.sin(heading), 0.0])
        span = float(np.hypot(*(action[1] - action[0])[:2]))
        sag = sag_profile(
            min(span, 0.95 * self.flight.cable_length_m), self.flight.cable_length_m
        ).sag_m
        height = c.height_m + 0.03 + sag
        return tuple(np.array([p[0], p[1], height]) - behind for p in action)  # type: ignore[return-value]

    def _approach_to_face_m(self) -> float:
        """How far the approach pose is behind the box's rear face, along its heading."""
        return self.flight.box.length_m / 2.0 + APPROACH_CLEARANCE_M

    # --- states --------------------------------------------------------------------------

    def _begin(self, now_s: float, estimator: Estimator) -> Command:
        self._last_tick_s = now_s
        self._free(now_s, estimator, f"approaching the box for {self.step.action}")
        return self._tick(now_s, estimator)

    def _free(self, now_s: float, estimator: Estimator, reason: str, warning: bool = False) -> None:
        self._action = self._placer.places(self._resting_reference(estimator, now_s))
        goal = self._approach((self._action[0].position, self._action[1].position))
        here = tuple(_positions(estimator, now_s))
        distance = max(float(np.linalg.norm(g - h)) for g, h in zip(goal, here, strict=True))
        self._segment = _Segment(here, goal, now_s, max(2.5, distance / APPROACH_SPEED_M_S))
        self._enter(now_s, State.FREE, reason, warning)

    def _contact(self, now_s: float) -> None:
        """Close in: level to just past the rear face, then to the contact places.

        The cable's loop hangs under the quads, its lowest point just above the contact height
        at the approach height. Closing in on a straight line from there lowers the loop with
        the quads, and it met the face 2 cm above the floor whatever the contact height: a
        roll pulled there slid the box instead of tipping it (3 of 8 seeds of
        drag_then_roll). Level until the quads are past the face, the loop meets the face at
        its height; going in to the places from there tightens the legs around it.
        """
        start = self._segment.goal
        heading = self._heading()
        travel = self._approach_to_face_m() + PAST_FACE_M
        ahead = travel * np.array([math.cos(heading), math.sin(heading), 0.0])
        past_face = (start[0] + ahead, start[1] + ahead)
        self._segment = _Segment(start, past_face, now_s, REACH_FACE_S)
        self._closing_in = True
        self._enter(now_s, State.INITIAL_CONTACT, "closing in on the rear face")

    def _engaged(self, estimator: Estimator) -> tuple[bool, str]:
        tensions = []
        for name in VEHICLES:
            force = estimator.cable_force(name)
            tensions.append(math.nan if force is None else float(np.linalg.norm(force)))
        words = "/".join(f"{t:.2f}" for t in tensions)
        if all(math.isnan(t) for t in tensions):
            return True, "in place (no tension estimate)"
        ok = all(t > ENGAGED_TENSION_N for t in tensions if not math.isnan(t))
        return ok, f"cable tension {words} N"

    def _retry_or_fail(self, now_s: float, estimator: Estimator, why: str) -> None:
        if self._retries_left <= 0:
            self._finish(now_s, False, f"{why}; no retries left", warning=True)
            return
        self._retries_left -= 1
        self._free(now_s, estimator, f"{why}; retrying ({self._retries_left} left)", True)

    def resume(self, now_s: float, estimator: Estimator) -> Command:
        """A drag in progress carries on along its path from where it stopped; anything else
        approaches the box again (a roll restarts the face it was on)."""
        self._last_tick_s = now_s
        if self.state is State.ACTION and self.step.roll is None:
            return self._tick(now_s, estimator)
        self._face_pivot = None
        self._desired = None
        self._free(now_s, estimator, "resuming: approaching the box again")
        return self._tick(now_s, estimator)

    def _tick(self, now_s: float, estimator: Estimator) -> Command:
        dt = max(now_s - self._last_tick_s, 1e-3)
        self._last_tick_s = now_s
        if self.state is State.FREE:
            if self._segment.done(now_s):
                self._contact(now_s)
            return Command(self._segment.setpoints(now_s))
        if self.state is State.INITIAL_CONTACT:
            if self._closing_in and self._segment.done(now_s):
                goal = (self._action[0].position, self._action[1].position)
                self._segment = _Segment(self._segment.goal, goal, now_s, CONTACT_DURATION_S)
                self._closing_in = False
            if self._segment.done(now_s):
                engaged, words = self._engaged(estimator)
                if engaged:
                    self._controller.reset()
                    self._action_start_s = now_s
                    self._enter(now_s, State.ACTION, f"cable pressed on the box: {words}")
                else:
                    self._retry_or_fail(now_s, estimator, f"cable not engaged ({words})")
            return Command(self._segment.setpoints(now_s))
        if self.state is State.ACTION:
            if self.step.roll is not None:
                return self._roll(now_s, dt, estimator)
            return self._drag(now_s, dt, estimator)
        return Command()

    def _drag(self, now_s: float, dt: float, estimator: Estimator) -> Command:
        path = self.step.box_path
        assert path is not None
        self._path_time_s += dt
        sample = path.sample(self._path_time_s)
        desired = reference_along(sample)
        self._desired = (sample.position, sample.yaw_rad)
        box = estimator.box(now_s)
        if box is None:
            return Command()
        (wanted_x, wanted_y, _), (x, y, _) = desired.position.tolist(), box.position.tolist()
        error = math.hypot(wanted_x - x, wanted_y - y)
        if error > SLIP_DISTANCE_M:
            self._desired = None
            self._retry_or_fail(now_s, estimator, f"the box stopped following ({error:.2f} m)")
            return Command()
        if self._path_time_s >= path.duration_s + 1.0:
            ok = error < 0.1
            self._finish(now_s, ok, f"path done, box {error:.3f} m from its goal")
        virtual = self._controller.correct(dt, desired, box)
        return self._place(virtual, estimator)

    def _place(self, reference: BoxReference, estimator: Estimator) -> Command:
        places = self._placer.places(reference)
        forces = (estimator.cable_force("cf1"), estimator.cable_force("cf2"))
        return Command(
            placement_setpoints(places, forces, self.flight.masses_kg, self._feedforward)
        )

    def _roll(self, now_s: float, dt: float, estimator: Estimator) -> Command:
        roll = self.step.roll
        assert roll is not None
        box = estimator.box(now_s)
        if box is None:
            return Command()
        pose = estimator.box_pose()
        assert pose is not None
        if self._face_pivot is None:
            start = self._resting_reference(estimator, now_s)
            self._face_pivot = pivot_point(self.flight.box, start.position, roll.heading_rad)
            self._face_start_s = now_s
            self._face_start_position = np.array(box.position)
            self._face_start_rotation = pose.rotation()
            self._past_balance = False
        t = now_s - self._face_start_s
        profile = TipProfile(math.pi / 2, roll.duration_per_face_s)
        wanted = profile.sample(t)
        tipped = tip_since(self._face_start_rotation, pose.rotation(), roll.heading_rad)
        self._wanted_tip_rad = wanted.angle_rad
        if tipped > BALANCE_RAD + 0.1:
            self._past_balance = True
        moved = (box.position - self._face_start_position)[:2]
        travelled = float(np.linalg.norm(moved))
        face_travel = (self.flight.box.length_m + self.flight.box.height_m) / 2.0
        forward = moved[0] * math.cos(roll.heading_rad) + moved[1] * math.sin(roll.heading_rad)
        slid = forward - centre_travel_when_tipped_m(self.flight.box, max(tipped, 0.0))
        if not self._past_balance and slid > ROLL_SLIDE_M:
            # Retrying would only push it further: the floor does not hold the pivot edge.
            self._face_pivot = None
            self._finish(
                now_s,
                False,
                f"the box slides instead of tipping ({slid:.2f} m at a tip of "
                f"{math.degrees(tipped):.0f}°): the floor is too slippery to roll it; drag it",
                warning=True,
            )
            return Command()
        if self._past_balance and box.tilt_rad < ROLL_REST_TILT_RAD and tipped > 1.2:
            self._face_pivot = None
            if travelled < 0.5 * face_travel:
                self._retry_or_fail(now_s, estimator, "the box fell back onto its face")
                return Command()
            self.faces_rolled += 1
            if self.faces_rolled >= roll.faces:
                self._finish(now_s, True, f"rolled {self.faces_rolled} face(s); box at rest")
            else:
                self._free(now_s, estimator, f"face {self.faces_rolled} done; next face")
            return Command()
        if not self._past_balance and t > roll.duration_per_face_s + 3.0:
            self._face_pivot = None
            self._retry_or_fail(
                now_s, estimator, f"the box did not tip over (only {tipped:.2f} rad)"
            )
            return Command()
        # Drive the contact along the tip the profile wants, corrected by the tip error; past
        # the balance point the box falls by itself: stop turning the contact.
        tip = min(
            max(wanted.angle_rad + TIP_GAIN * (wanted.angle_rad - box.tilt_rad), 0.0),
            BALANCE_RAD + 0.15,
        )
        if self._past_balance:
            tip = BALANCE_RAD + 0.15
        reference = tipping_reference(
            self.flight.box, self._face_pivot, roll.heading_rad, tip, 0.0, 0.0
        )
        self._desired = (np.array(reference.position), roll.heading_rad)
        return self._place(reference, estimator)

    def desired_box(self) -> tuple[np.ndarray, float] | None:
        return self._desired if self.state is State.ACTION else None

    def face_tip(self, estimator: Estimator) -> tuple[float, float] | None:
        roll, pose = self.step.roll, estimator.box_pose()
        if roll is None or self._face_pivot is None or pose is None:
            return None
        tipped = tip_since(self._face_start_rotation, pose.rotation(), roll.heading_rad)
        return tipped, self._wanted_tip_rad


def make_runner(step: PlannedStep, flight: Flight) -> StepRunner:
    """The runner for a plan step."""
    if step.action == "takeoff":
        return TakeoffRunner(step, flight)
    if step.action == "land":
        return LandRunner(step, flight)
    if step.action in ("move", "hold"):
        return FormationRunner(step, flight)
    return BoxRunner(step, flight)


def tip_since(start: np.ndarray, now: np.ndarray, heading_rad: float) -> float:
    """How far a box has tipped forward along ``heading_rad`` since it had attitude ``start``.

    The rotation from then to now takes the box's old up axis to R e3; its angle from world z
    in the vertical plane along the heading, positive forward (rad).
    """
    up = now @ start.T @ np.array([0.0, 0.0, 1.0])
    forward = up[0] * math.cos(heading_rad) + up[1] * math.sin(heading_rad)
    return math.atan2(forward, up[2])
