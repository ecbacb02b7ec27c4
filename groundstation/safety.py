"""The safety layer: limits on every setpoint the station sends, and what to do on stale inputs.

Two parts, both pure and cheap enough to run on every mocap tick (120 Hz):

* :func:`clamp_setpoints` keeps each quad inside the geofence and at or above the minimum
  altitude, and keeps the two quads no farther apart than ``max_span_ratio`` × cable length
  (a taut cable is stiff and jerks both vehicles). It reports every intervention.
* :class:`SafetyMonitor` turns the age of the mocap bodies, the vehicles' links and the
  emergency-stop request into one :class:`SafetyVerdict` per tick: carry on, hold position,
  land, or stop the motors. Landing and stopping latch.

World frame: z up, metres, seconds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from enum import Enum

import numpy as np

from groundstation.formation import clamp_span
from groundstation.mission.schema import Mission
from groundstation.types import BOX, VEHICLES, LinkState, Setpoint, vector

_AXES = "xyz"
_SPAN_TOLERANCE_M = 1e-9
"""A span this little over the limit (m) is left alone, so clamping twice changes nothing."""
_State = tuple[list[float], list[float], list[float]]
"""A setpoint's position, velocity and acceleration as lists, edited in place while clamping."""


@dataclass(frozen=True, slots=True)
class SafetyLimits:
    """What the safety layer enforces (world frame).

    Attributes:
        min_altitude_m: lowest setpoint height (m).
        fence_min_m: lower corner of the axis-aligned geofence (m).
        fence_max_m: upper corner of the geofence (m).
        cable_length_m: length of the cable joining the quads (m).
        max_span_ratio: largest quad-to-quad distance, as a fraction of the cable length.
        mocap_timeout_s: a body unseen for longer than this makes the station hold (s).
        land_after_s: a body unseen for longer than this makes the station land (s).

    Raises:
        ValueError: if the fence (its floor raised to the minimum altitude) is empty on an axis,
            the cable length is not positive, the span ratio is outside (0, 1) or the timeouts
            are not 0 < mocap_timeout_s <= land_after_s.
    """

    min_altitude_m: float
    fence_min_m: tuple[float, float, float]
    fence_max_m: tuple[float, float, float]
    cable_length_m: float
    max_span_ratio: float
    mocap_timeout_s: float
    land_after_s: float

    def __post_init__(self) -> None:
        if not all(lo < hi for lo, hi in zip(self.lower_m, self.fence_max_m, strict=True)):
            raise ValueError(
                "the geofence, its floor raised to the minimum altitude, must have min below max"
                " on every axis"
            )
        if not self.cable_length_m > 0.0:
            raise ValueError(f"cable length must be positive, got {self.cable_length_m:g} m")
        if not 0.0 < self.max_span_ratio < 1.0:
            raise ValueError(f"max span ratio must be in (0, 1), got {self.max_span_ratio:g}")
        if not 0.0 < self.mocap_timeout_s <= self.land_after_s:
            raise ValueError(
                "timeouts must satisfy 0 < mocap_timeout_s <= land_after_s, got"
                f" {self.mocap_timeout_s:g} s and {self.land_after_s:g} s"
            )

    @classmethod
    def from_mission(cls, mission: Mission) -> SafetyLimits:
        """The limits a mission's ``safety`` and ``cable`` sections set."""
        safety = mission.safety
        return cls(
            min_altitude_m=safety.min_altitude_m,
            fence_min_m=safety.geofence.min_m,
            fence_max_m=safety.geofence.max_m,
            cable_length_m=mission.cable.length_m,
            max_span_ratio=safety.max_span_ratio,
            mocap_timeout_s=safety.mocap_timeout_s,
            land_after_s=safety.land_after_s,
        )

    @property
    def lower_m(self) -> tuple[float, float, float]:
        """Lowest allowed setpoint on each axis (m): the fence, its floor raised to min altitude."""
        x, y, z = self.fence_min_m
        return (x, y, max(z, self.min_altitude_m))

    @property
    def max_span_m(self) -> float:
        """Largest allowed distance between the two quads (m)."""
        return self.max_span_ratio * self.cable_length_m


def clamp_setpoints(
    setpoints: Mapping[str, Setpoint], limits: SafetyLimits
) -> tuple[dict[str, Setpoint], tuple[str, ...]]:
    """Setpoints made safe to send, and why each change was made.

    Every position is clamped into the geofence and to at least the minimum altitude; on an
    axis where a position sits on or beyond a bound, velocity and acceleration components that
    point further out are zeroed. If both cf1 and cf2 are present and farther apart (3-D) than
    ``limits.max_span_m``, both move toward their midpoint until they are exactly that far
    apart, and the components of their relative velocity and acceleration along the line
    joining them shrink by the same factor (their mean is kept).

    Args:
        setpoints: by vehicle name.
        limits: what to enforce.

    Returns:
        The setpoints (the same objects where nothing changed) and one short reason per change,
        e.g. ``"cf1 z raised to min altitude 0.15 m"``; no reasons when nothing changed.

    Raises:
        ValueError: if a setpoint holds a non-finite number.
    """
    reasons: list[str] = []
    lower, upper = limits.lower_m, limits.fence_max_m
    states: dict[str, _State] = {}
    changed: set[str] = set()
    for name, setpoint in setpoints.items():
        state = (
            setpoint.position.tolist(),
            setpoint.velocity.tolist(),
            setpoint.acceleration.tolist(),
        )
        if not all(map(math.isfinite, (*state[0], *state[1], *state[2]))):
            raise ValueError(f"{name} setpoint is not finite: {setpoint}")
        states[name] = state
        if _fence(name, state, lower, upper, limits, reasons):
            changed.add(name)
    first, second = VEHICLES
    if (
        first in states
        and second in states
        and _limit_span(states[first], states[second], limits, reasons)
    ):
        changed |= {first, second}
        # A quad left on a bound (the line to the other is parallel to it, to rounding) may
        # have been handed motion through it.
        for name in VEHICLES:
            _fence(name, states[name], lower, upper, limits, reasons)
    return {
        name: _rebuilt(setpoint, states[name]) if name in changed else setpoint
        for name, setpoint in setpoints.items()
    }, tuple(reasons)


def _rebuilt(setpoint: Setpoint, state: _State) -> Setpoint:
    """The setpoint with its vectors replaced by the state's (read-only rows of one array)."""
    rows = np.array(state, dtype=float)
    rows.setflags(write=False)
    return Setpoint(rows[0], rows[1], rows[2], setpoint.yaw_rad, setpoint.yaw_rate_rad_s)


def _fence(
    name: str,
    state: _State,
    lower: tuple[float, float, float],
    upper: tuple[float, float, float],
    limits: SafetyLimits,
    reasons: list[str],
) -> bool:
    """Clamp one state into the fence and zero outward motion at a bound; whether it changed."""
    position, velocity, acceleration = state
    changed = False
    for axis in range(3):
        lo, hi, value = lower[axis], upper[axis], position[axis]
        if lo < value < hi:
            continue
        at_upper = value >= hi
        bound, outward = (hi, 1.0) if at_upper else (lo, -1.0)
        moved = value != bound
        stopped = False
        for motion in (velocity, acceleration):
            if motion[axis] * outward > 0.0:
                motion[axis] = 0.0
                stopped = True
        if not (moved or stopped):
            continue
        changed = True
        position[axis] = bound
        verb, label = _bound_words(axis, at_upper, limits)
        if moved:
            reasons.append(f"{name} {_AXES[axis]} {verb} to {label} {bound:.2f} m")
        else:
            reasons.append(f"{name} {_AXES[axis]} motion beyond {label} {bound:.2f} m zeroed")
    return changed


def _bound_words(axis: int, at_upper: bool, limits: SafetyLimits) -> tuple[str, str]:
    """How to say a position was moved onto a bound: (verb, name of the bound)."""
    if axis != 2:
        return "clamped", "fence max" if at_upper else "fence min"
    if at_upper:
        return "lowered", "fence ceiling"
    if limits.min_altitude_m >= limits.fence_min_m[2]:
        return "raised", "min altitude"
    return "raised", "fence floor"


def _limit_span(one: _State, other: _State, limits: SafetyLimits, reasons: list[str]) -> bool:
    """Pull both quads symmetrically to the span limit if beyond it; whether they moved.

    Each new coordinate lies between the two old ones (also in floating point), so two
    positions inside the fence stay inside it.
    """
    p1, p2 = one[0], other[0]
    distance = math.dist(p1, p2)
    span = clamp_span(distance, limits.cable_length_m, limits.max_span_ratio)
    if distance - span <= _SPAN_TOLERANCE_M:
        return False
    shrink = span / distance
    step = (1.0 - shrink) / 2.0
    unit = [0.0, 0.0, 0.0]
    for axis in range(3):
        gap = p2[axis] - p1[axis]
        unit[axis] = gap / distance
        p1[axis] += step * gap
        p2[axis] -= step * gap
    _squeeze(one[1], other[1], unit, step)
    _squeeze(one[2], other[2], unit, step)
    reasons.append(f"span clamped to {span:.2f} m (was {distance:.2f} m)")
    return True


def _squeeze(one: list[float], other: list[float], unit: list[float], step: float) -> None:
    """Shrink the component of ``other - one`` along ``unit`` by the fraction 2·step, in place.

    Each vector moves by half the change, so their mean is kept.
    """
    along = (
        (other[0] - one[0]) * unit[0]
        + (other[1] - one[1]) * unit[1]
        + (other[2] - one[2]) * unit[2]
    )
    for axis in range(3):
        one[axis] += step * along * unit[axis]
        other[axis] -= step * along * unit[axis]


def hold_setpoints(
    last: Mapping[str, Setpoint],
    feedforward_m_s2: Mapping[str, np.ndarray] | None = None,
) -> dict[str, Setpoint]:
    """Setpoints that hold position: the same positions and yaw, no motion.

    Args:
        last: the setpoints last sent, by vehicle name.
        feedforward_m_s2: by vehicle name, the acceleration that cancels the cable's pull
            (−F/m, world); without it a loaded quad sags under the cable until its
            controller's integrator catches up.

    Returns:
        By vehicle name: the same position (m) and yaw (rad), zero velocity and yaw rate, the
        feed-forward (or zero) acceleration.
    """
    feedforward = feedforward_m_s2 or {}
    return {
        name: Setpoint(
            position=setpoint.position,
            acceleration=vector(feedforward.get(name, (0.0, 0.0, 0.0))),
            yaw_rad=setpoint.yaw_rad,
        )
        for name, setpoint in last.items()
    }


class SafetyAction(Enum):
    """What the station must do, from least to most drastic."""

    OK = "ok"
    """Fly the plan."""
    HOLD = "hold"
    """Freeze the current setpoints (see :func:`hold_setpoints`) until inputs are fresh."""
    LAND = "land"
    """Land both quads. Latches."""
    EMERGENCY_STOP = "emergency_stop"
    """Stop the motors now. Latches."""


@dataclass(frozen=True, slots=True)
class SafetyVerdict:
    """The supervisor's decision for one tick.

    Attributes:
        action: what to do.
        reason: a sentence naming the body or vehicle at fault and, for stale mocap, its age;
            empty when the action is OK.
    """

    action: SafetyAction
    reason: str = ""


_OK = SafetyVerdict(SafetyAction.OK)


class SafetyMonitor:
    """Decides each tick whether the inputs are fresh enough to fly.

    A required body unseen by mocap for longer than ``mocap_timeout_s`` makes the station HOLD,
    and for longer than ``land_after_s`` LAND; a body never seen counts its age from the first
    :meth:`update`. A vehicle whose link is LOST, or that reports a fault, makes it LAND. An
    emergency-stop request gives EMERGENCY_STOP. LAND and EMERGENCY_STOP latch (an emergency
    stop still overrides a latched LAND); HOLD clears as soon as every required body is fresh
    again.

    Args:
        limits: the timeouts (``mocap_timeout_s``, ``land_after_s``).
        bodies: mocap bodies required unless an update says otherwise.
    """

    __slots__ = ("_bodies", "_latched", "_limits", "_started_s")

    def __init__(self, limits: SafetyLimits, bodies: tuple[str, ...] = (*VEHICLES, BOX)) -> None:
        self._limits = limits
        self._bodies = bodies
        self._started_s: float | None = None
        self._latched: SafetyVerdict | None = None

    def update(
        self,
        now_s: float,
        body_last_seen_s: Mapping[str, float | None],
        links: Mapping[str, LinkState],
        estop_requested: bool,
        *,
        required: tuple[str, ...] | None = None,
        faults: Mapping[str, str] | None = None,
    ) -> SafetyVerdict:
        """The verdict for this tick.

        Args:
            now_s: station clock (s).
            body_last_seen_s: by body name, when mocap last saw it (s, same clock); None or
                absent when never seen.
            links: by vehicle name, the state of its link.
            estop_requested: whether someone asked for an emergency stop.
            required: bodies that must be fresh this tick, instead of the constructor's.
            faults: by vehicle name, a fault it reports (``VehicleStatus.fault``): LAND.

        Returns:
            The verdict: the latched one once LAND or EMERGENCY_STOP has been decided.
        """
        if self._started_s is None:
            self._started_s = now_s
        if estop_requested and (
            self._latched is None or self._latched.action is not SafetyAction.EMERGENCY_STOP
        ):
            self._latched = SafetyVerdict(SafetyAction.EMERGENCY_STOP, "emergency stop requested")
        if self._latched is not None:
            return self._latched
        verdict = self._assess(now_s, self._started_s, body_last_seen_s, links, required)
        if faults and verdict.action is not SafetyAction.LAND:
            words = "; ".join(f"{name}: {fault}" for name, fault in faults.items())
            verdict = SafetyVerdict(SafetyAction.LAND, f"{words}: landing")
        if verdict.action is SafetyAction.LAND:
            self._latched = verdict
        return verdict

    def _assess(
        self,
        now_s: float,
        started_s: float,
        body_last_seen_s: Mapping[str, float | None],
        links: Mapping[str, LinkState],
        required: tuple[str, ...] | None,
    ) -> SafetyVerdict:
        """This tick's verdict from links and mocap ages alone."""
        lost = [name for name, link in links.items() if link is LinkState.LOST]
        if lost:
            return SafetyVerdict(SafetyAction.LAND, f"link to {', '.join(lost)} lost: landing")
        stalest, stalest_age, never_seen = "", -math.inf, False
        for body in self._bodies if required is None else required:
            seen = body_last_seen_s.get(body)
            age = now_s - (started_s if seen is None else seen)
            if age > stalest_age:
                stalest, stalest_age, never_seen = body, age, seen is None
        limits = self._limits
        if stalest_age > limits.land_after_s:
            action, limit, outcome = SafetyAction.LAND, limits.land_after_s, "landing"
        elif stalest_age > limits.mocap_timeout_s:
            action, limit, outcome = SafetyAction.HOLD, limits.mocap_timeout_s, "holding position"
        else:
            return _OK
        if never_seen:
            what = f"mocap has not seen {stalest} in {stalest_age:.2f} s"
        else:
            what = f"mocap lost {stalest} for {stalest_age:.2f} s"
        return SafetyVerdict(action, f"{what} (> {limit:.2f} s): {outcome}")
