"""High-level commander: the onboard planner behind takeoff, land, go-to and stop.

This layer is the firmware's ``crtp_commander_high_level.c`` reduced to what the station uses:
each command plans one smooth rest-to-rest segment (a minimum-jerk quintic in position and
yaw) from where the planner is now — its current setpoint, or the vehicle's pose when it is
idle — to a goal, and :meth:`HighLevelCommander.setpoint` samples it. Past its end a segment
holds its goal, except a landing, after which the planner is idle (motors off), as in the
firmware. All times are the caller's clock (s); nothing here reads a clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.onboard.controller import FullState, Vec3

__all__ = ["HighLevelCommander", "Pose", "wrap_angle"]

Pose = tuple[Vec3, float]
"""A position (world frame, m) and a yaw (rad)."""

_ZERO: Vec3 = (0.0, 0.0, 0.0)


def wrap_angle(angle_rad: float) -> float:
    """``angle_rad`` wrapped to [−π, π) (rad)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True, slots=True)
class _Segment:
    """A rest-to-rest quintic from ``start`` to ``start + delta`` over [t0_s, t_end_s].

    ``rate_hz`` is 1 / duration. A hold is a segment that ended long ago (t0_s = t_end_s = −∞):
    it always samples ``goal``.
    """

    t0_s: float
    t_end_s: float
    rate_hz: float
    start: Vec3
    delta: Vec3
    yaw0_rad: float
    dyaw_rad: float
    goal: FullState
    ends_idle: bool

    def sample(self, t_s: float) -> FullState:
        """The setpoint at ``t_s``; at rest at an end outside the segment."""
        if t_s >= self.t_end_s:
            return self.goal
        rate = self.rate_hz
        tau = (t_s - self.t0_s) * rate if t_s > self.t0_s else 0.0
        tau2 = tau * tau
        s = tau2 * tau * (10.0 - 15.0 * tau + 6.0 * tau2)
        ds = 30.0 * tau2 * (1.0 - 2.0 * tau + tau2) * rate
        dds = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * tau2) * rate * rate
        (x0, y0, z0), (dx, dy, dz) = self.start, self.delta
        return FullState(  # positional: keywords nearly double the cost at 500 Hz
            (x0 + dx * s, y0 + dy * s, z0 + dz * s),
            (dx * ds, dy * ds, dz * ds),
            (dx * dds, dy * dds, dz * dds),
            self.yaw0_rad + self.dyaw_rad * s,
            self.dyaw_rad * ds,
        )


class HighLevelCommander:
    """The planner of one quad; idle (no setpoint, motors off) until commanded.

    Every command takes the current time ``t_s`` (s) and the vehicle's pose ``here``, used as
    the start when the planner is idle.
    """

    __slots__ = ("_segment",)

    def __init__(self) -> None:
        self._segment: _Segment | None = None

    @property
    def idle(self) -> bool:
        """No plan: motors off until the next command."""
        return self._segment is None

    def setpoint(self, t_s: float) -> FullState | None:
        """The setpoint at ``t_s``, or None when idle (motors off); ends finished landings."""
        segment = self._segment
        if segment is None:
            return None
        if segment.ends_idle and t_s >= segment.t_end_s:
            self._segment = None
            return None
        return segment.sample(t_s)

    def takeoff(
        self,
        height_m: float,
        duration_s: float,
        t_s: float,
        here: Pose,
    ) -> None:
        """Climb (or descend) to ``height_m`` (world z, m), keeping x, y and yaw."""
        self._vertical(height_m, duration_s, t_s, here, ends_idle=False)

    def land(
        self,
        height_m: float,
        duration_s: float,
        t_s: float,
        here: Pose,
    ) -> None:
        """Descend to ``height_m`` (world z, m), keeping x, y and yaw; then go idle."""
        self._vertical(height_m, duration_s, t_s, here, ends_idle=True)

    def go_to(
        self,
        goal: Vec3,
        yaw_rad: float,
        duration_s: float,
        t_s: float,
        here: Pose,
        relative: bool = False,
    ) -> None:
        """Fly to ``goal`` (world frame, m) and ``yaw_rad``, or by them if ``relative``.

        An absolute yaw is reached the short way round; a relative one turns by exactly
        ``yaw_rad``.
        """
        start, yaw0 = self._start(t_s, here)
        if relative:
            goal = (start[0] + goal[0], start[1] + goal[1], start[2] + goal[2])
            dyaw = yaw_rad
        else:
            dyaw = wrap_angle(yaw_rad - yaw0)
        self._plan(t_s, duration_s, start, yaw0, goal, dyaw, ends_idle=False)

    def hold(self, position: Vec3, yaw_rad: float) -> None:
        """Hold ``position`` (world frame, m) and ``yaw_rad`` from now on."""
        goal = FullState(position=position, yaw_rad=yaw_rad)
        self._segment = _Segment(
            -math.inf, -math.inf, 0.0, position, _ZERO, yaw_rad, 0.0, goal, False
        )

    def stop(self) -> None:
        """Go idle at once: no setpoint, motors off."""
        self._segment = None

    def _start(self, t_s: float, here: Pose) -> Pose:
        """Where a new segment starts: the current setpoint, else the vehicle's pose."""
        current = self.setpoint(t_s)
        if current is None:
            return here
        return current.position, current.yaw_rad

    def _vertical(
        self,
        height_m: float,
        duration_s: float,
        t_s: float,
        here: Pose,
        ends_idle: bool,
    ) -> None:
        start, yaw0 = self._start(t_s, here)
        goal = (start[0], start[1], height_m)
        self._plan(t_s, duration_s, start, yaw0, goal, 0.0, ends_idle)

    def _plan(
        self,
        t_s: float,
        duration_s: float,
        start: Vec3,
        yaw0_rad: float,
        goal: Vec3,
        dyaw_rad: float,
        ends_idle: bool,
    ) -> None:
        if not duration_s > 0.0:
            raise ValueError(f"duration_s must be positive, got {duration_s}")
        delta = (goal[0] - start[0], goal[1] - start[1], goal[2] - start[2])
        final = FullState(position=goal, yaw_rad=yaw0_rad + dyaw_rad)
        self._segment = _Segment(
            t_s,
            t_s + duration_s,
            1.0 / duration_s,
            start,
            delta,
            yaw0_rad,
            dyaw_rad,
            final,
            ends_idle,
        )
