"""Reference trajectories for the catenary robot.

This layer describes *where the robot should be, and when*: time-parameterised references
(hold, straight line, horizontal arc, smooth waypoint path, time-scaled replay) for the point
the controllers track, and the angle ramp used to roll a box over one of its edges. The
controllers sample them at 120 Hz, so sampling is cheap and allocation-light.

Conventions:
    * World frame: right-handed, z up; positions in metres, times in seconds, angles in
      radians. Yaw is the rotation about world z, measured from world x, and is continuous
      along a trajectory (it is not wrapped to (-π, π]).
    * Every reference starts at ``t_s = 0`` and ends at ``duration_s``. Outside that closed
      interval it is at rest at the nearest end: the end pose and yaw with zero velocity and
      acceleration (before 0 the start pose, after ``duration_s`` the final pose).

Everything here is pure: no I/O, no clocks, no mutable state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal, Protocol, TypeVar

import numpy as np
import numpy.typing as npt

from groundstation.types import is_frozen_vector, vector

if TYPE_CHECKING:
    from scipy.interpolate import CubicSpline

__all__ = [
    "AngleSample",
    "Arc",
    "Hold",
    "Line",
    "TimeScaled",
    "Timing",
    "TipProfile",
    "Trajectory",
    "TrajectorySample",
    "Waypoints",
    "time_scaling",
]

FloatArray = npt.NDArray[np.float64]

Timing = Literal["linear", "min_jerk"]
"""Timing law along a path: constant speed, or the minimum-jerk quintic (rest to rest)."""

_HEADING_EPS_M = 1e-9
# Shortest duration (s) a trajectory takes: far below a mocap frame, long enough that rates
# (1/T) and accelerations (1/T²) stay finite (5e-324 s made 1/T² a division by zero).
MIN_DURATION_S = 1e-6
"""Horizontal extent (m) below which a direction has no heading; its heading is then 0."""

_ZERO3: FloatArray = np.zeros(3)
_ZERO3.setflags(write=False)

_T = TypeVar("_T", float, FloatArray)


def _finite(name: str, value: float) -> float:
    """Returns ``value`` as a float, raising ValueError if it is NaN or infinite."""
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return number


def _duration(name: str, value: float) -> float:
    """Returns ``value`` as a float, raising ValueError unless it is finite and at least
    ``MIN_DURATION_S``."""
    number = _finite(name, value)
    if number < MIN_DURATION_S:
        raise ValueError(f"{name} must be at least {MIN_DURATION_S:g} s, got {value!r}")
    return number


def _positive(name: str, value: float) -> float:
    """Returns ``value`` as a float, raising ValueError unless it is finite and > 0."""
    number = _finite(name, value)
    if number <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return number


def _frozen_array(name: str, value: npt.ArrayLike, shape: tuple[int | None, ...]) -> FloatArray:
    """Copies ``value`` into a read-only, finite float array of the given shape.

    Args:
        name: Name used in error messages.
        value: Array-like input.
        shape: Expected shape; ``None`` matches any length along that axis.

    Returns:
        A read-only float64 array: ``value`` itself when it already is one that owns its data.

    Raises:
        ValueError: If the shape does not match or an entry is not finite.
    """
    # Already read-only and of its shape (the samples' arithmetic makes them so): only its
    # finiteness to check, no copy.
    frozen = len(shape) == 1 and shape[0] is not None and is_frozen_vector(value, shape[0])
    if frozen and all(map(math.isfinite, value.tolist())):  # type: ignore[union-attr]
        return value  # type: ignore[return-value]
    array = np.array(value, dtype=np.float64)
    if array.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(array.shape, shape, strict=True)
    ):
        expected = ", ".join("N" if n is None else str(n) for n in shape)
        expected = f"({expected},)" if len(shape) == 1 else f"({expected})"
        raise ValueError(f"{name} must have shape {expected}, got {array.shape}")
    if not all(map(math.isfinite, array.ravel().tolist())):
        raise ValueError(f"{name} must be finite, got {array}")
    array.setflags(write=False)
    return array


def _heading(direction: FloatArray) -> float:
    """Heading (rad) of a world-frame direction's xy part; 0 if it is (near) vertical."""
    dx, dy = float(direction[0]), float(direction[1])
    return math.atan2(dy, dx) if math.hypot(dx, dy) > _HEADING_EPS_M else 0.0


def _lerp(start: _T, end: _T, s: float) -> _T:
    """Blends ``start`` (s = 0) into ``end`` (s = 1); both ends are reproduced exactly."""
    return (1.0 - s) * start + s * end


def time_scaling(tau: float, timing: Timing) -> tuple[float, float, float]:
    """Evaluates a timing law at normalised time.

    Args:
        tau: Normalised time in [0, 1] (elapsed time divided by duration).
        timing: ``"linear"`` (s = τ) or ``"min_jerk"`` (s = 10τ³ − 15τ⁴ + 6τ⁵, which starts
            and ends with zero first and second derivatives).

    Returns:
        ``(s, ds/dτ, d²s/dτ²)``, the path progress in [0, 1] and its derivatives.

    Raises:
        ValueError: If ``tau`` is outside [0, 1] (or NaN) or ``timing`` is unknown.
    """
    if not 0.0 <= tau <= 1.0:
        raise ValueError(f"tau must be in [0, 1], got {tau!r}")
    if timing == "linear":
        return tau, 1.0, 0.0
    if timing == "min_jerk":
        tau2 = tau * tau
        rest = 1.0 - tau
        # s ≤ 1 on [0, 1], but the polynomial rounds past 1 just short of the end (at
        # τ = 0.999997 by 2e-16): a roll's tip would end a hair beyond π/2.
        return (
            min(tau2 * tau * (10.0 - 15.0 * tau + 6.0 * tau2), 1.0),
            30.0 * tau2 * rest * rest,
            60.0 * tau * rest * (1.0 - 2.0 * tau),
        )
    raise ValueError(f"timing must be 'linear' or 'min_jerk', got {timing!r}")


def _clamp_time(t_s: float, duration_s: float) -> tuple[float, bool]:
    """Clamps a time (s) to [0, duration_s] and reports whether it was inside.

    Raises:
        ValueError: If ``t_s`` is NaN.
    """
    if math.isnan(t_s):
        raise ValueError("t_s must not be NaN")
    if t_s < 0.0:
        return 0.0, False
    if t_s > duration_s:
        return duration_s, False
    return t_s, True


def _progress(t_s: float, duration_s: float, timing: Timing) -> tuple[float, float, float]:
    """Path progress at time ``t_s`` (s) and its time derivatives (1/s, 1/s²).

    Outside [0, duration_s] the progress is held at 0 or 1 with zero derivatives.
    """
    t, moving = _clamp_time(t_s, duration_s)
    s, ds_dtau, d2s_dtau2 = time_scaling(t / duration_s, timing)
    if not moving:
        return s, 0.0, 0.0
    return s, ds_dtau / duration_s, d2s_dtau2 / duration_s**2


@dataclass(frozen=True, slots=True)
class TrajectorySample:
    """Reference state at one instant, in the world frame.

    Attributes:
        position: Position (3,), m.
        velocity: Velocity (3,), m/s.
        acceleration: Acceleration (3,), m/s².
        yaw_rad: Yaw about world z, rad.
        yaw_rate_rad_s: Yaw rate, rad/s.
        yaw_acceleration_rad_s2: Yaw acceleration, rad/s².
    """

    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    yaw_rad: float
    yaw_rate_rad_s: float
    yaw_acceleration_rad_s2: float

    def __post_init__(self) -> None:
        for name in ("position", "velocity", "acceleration"):
            object.__setattr__(self, name, _frozen_array(name, getattr(self, name), (3,)))
        for name in ("yaw_rad", "yaw_rate_rad_s", "yaw_acceleration_rad_s2"):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))


class Trajectory(Protocol):
    """A time-parameterised world-frame reference for position and yaw."""

    @property
    def duration_s(self) -> float:
        """Duration (s); the reference is at rest outside [0, duration_s]."""
        ...

    def sample(self, t_s: float) -> TrajectorySample:
        """Reference at time ``t_s`` (s) since the start of the trajectory."""
        ...


@dataclass(frozen=True, slots=True)
class Hold:
    """Stay at one pose.

    Attributes:
        position: World position (3,), m.
        yaw_rad: Yaw, rad.
        duration_s: Duration, s (> 0).
    """

    position: FloatArray
    yaw_rad: float
    duration_s: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _frozen_array("position", self.position, (3,)))
        object.__setattr__(self, "yaw_rad", _finite("yaw_rad", self.yaw_rad))
        object.__setattr__(self, "duration_s", _duration("duration_s", self.duration_s))

    def sample(self, t_s: float) -> TrajectorySample:
        """The held pose with zero velocity and acceleration, at any time ``t_s`` (s)."""
        return TrajectorySample(self.position, _ZERO3, _ZERO3, self.yaw_rad, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class Line:
    """Straight segment from ``start`` to ``end`` with constant yaw.

    Attributes:
        start: World start position (3,), m.
        end: World end position (3,), m (may equal ``start``).
        duration_s: Duration, s (> 0).
        timing: Timing law along the segment.
        yaw_rad: Fixed yaw (rad), or None for the heading of ``end - start`` (0 if the
            segment is vertical or has no horizontal extent).
    """

    start: FloatArray
    end: FloatArray
    duration_s: float
    timing: Timing = "min_jerk"
    yaw_rad: float | None = None
    _yaw: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _frozen_array("start", self.start, (3,)))
        object.__setattr__(self, "end", _frozen_array("end", self.end, (3,)))
        object.__setattr__(self, "duration_s", _duration("duration_s", self.duration_s))
        time_scaling(0.0, self.timing)  # Rejects an unknown timing law.
        if self.yaw_rad is not None:
            object.__setattr__(self, "yaw_rad", _finite("yaw_rad", self.yaw_rad))
        yaw = _heading(self.end - self.start) if self.yaw_rad is None else self.yaw_rad
        object.__setattr__(self, "_yaw", yaw)

    def sample(self, t_s: float) -> TrajectorySample:
        """Reference at time ``t_s`` (s); see the module docstring for times outside."""
        s, s_dot, s_ddot = _progress(t_s, self.duration_s, self.timing)
        delta = self.end - self.start
        return TrajectorySample(
            _lerp(self.start, self.end, s), s_dot * delta, s_ddot * delta, self._yaw, 0.0, 0.0
        )


@dataclass(frozen=True, slots=True)
class Arc:
    """Horizontal circular arc at the height of ``center``.

    The point is ``center + radius_m * [cos θ, sin θ, 0]`` with
    ``θ = start_angle_rad + sweep_rad * s(τ)``; positive sweep is counter-clockwise seen from
    above.

    Attributes:
        center: World centre of the circle (3,), m; its z is the height of the arc.
        radius_m: Radius, m (> 0).
        start_angle_rad: Polar angle θ of the start point about world z from world x, rad.
        sweep_rad: Signed swept angle, rad (non-zero; may exceed a full turn).
        duration_s: Duration, s (> 0).
        timing: Timing law along the arc.
        yaw_rad: Fixed yaw (rad), or None to face along the direction of motion
            (θ + π/2 for positive sweep, θ − π/2 for negative), with exact rate and
            acceleration.
    """

    center: FloatArray
    radius_m: float
    start_angle_rad: float
    sweep_rad: float
    duration_s: float
    timing: Timing = "linear"
    yaw_rad: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _frozen_array("center", self.center, (3,)))
        object.__setattr__(self, "radius_m", _positive("radius_m", self.radius_m))
        angle = _finite("start_angle_rad", self.start_angle_rad)
        object.__setattr__(self, "start_angle_rad", angle)
        sweep = _finite("sweep_rad", self.sweep_rad)
        if sweep == 0.0:
            raise ValueError("sweep_rad must be non-zero (use Hold to stay in place)")
        object.__setattr__(self, "sweep_rad", sweep)
        object.__setattr__(self, "duration_s", _duration("duration_s", self.duration_s))
        time_scaling(0.0, self.timing)  # Rejects an unknown timing law.
        if self.yaw_rad is not None:
            object.__setattr__(self, "yaw_rad", _finite("yaw_rad", self.yaw_rad))

    def sample(self, t_s: float) -> TrajectorySample:
        """Reference at time ``t_s`` (s); see the module docstring for times outside."""
        s, s_dot, s_ddot = _progress(t_s, self.duration_s, self.timing)
        theta = self.start_angle_rad + self.sweep_rad * s
        theta_dot = self.sweep_rad * s_dot
        theta_ddot = self.sweep_rad * s_ddot
        cos_t, sin_t = math.cos(theta), math.sin(theta)  # radial (cos, sin, 0)
        r = self.radius_m
        if self.yaw_rad is None:
            yaw = (theta + math.copysign(0.5 * math.pi, self.sweep_rad), theta_dot, theta_ddot)
        else:
            yaw = (self.yaw_rad, 0.0, 0.0)
        cx, cy, cz = self.center.tolist()
        speed, along, inward = r * theta_dot, r * theta_ddot, r * theta_dot * theta_dot
        # The tangent is (−sin, cos, 0); its and the radial's zero z kept as products (their
        # sign) so that these equal the vector arithmetic to the bit.
        return TrajectorySample(
            vector((cx + r * cos_t, cy + r * sin_t, cz + r * 0.0)),
            vector((speed * -sin_t, speed * cos_t, speed * 0.0)),
            vector(
                (
                    along * -sin_t - inward * cos_t,
                    along * cos_t - inward * sin_t,
                    along * 0.0 - inward * 0.0,
                )
            ),
            *yaw,
        )


@dataclass(frozen=True, slots=True)
class Waypoints:
    """Smooth path through waypoints, at rest at both ends.

    Position and yaw are clamped cubic splines in time (zero first derivative at the first
    and last waypoint), so velocity and yaw rate are zero at both ends.

    Attributes:
        points: World waypoints (N, 3), m, N >= 2.
        times_s: Time of each waypoint (N,), s; starts at 0 and strictly increases. The
            duration is the last time.
        yaw_rad: Yaw at each waypoint (N,), rad, splined as given (so the caller chooses the
            direction of each turn); or None for the heading of the chord to the next
            waypoint (the last waypoint repeats the previous chord), unwrapped so that yaw
            never jumps by more than π between waypoints.
    """

    points: FloatArray
    times_s: FloatArray
    yaw_rad: FloatArray | None = None
    _spline: CubicSpline = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        points = _frozen_array("points", self.points, (None, 3))
        count = points.shape[0]
        if count < 2:
            raise ValueError(f"points must hold at least 2 waypoints, got {count}")
        times = _frozen_array("times_s", self.times_s, (count,))
        if times[0] != 0.0:
            raise ValueError(f"times_s must start at 0, got {times[0]!r}")
        if not np.all(np.diff(times) >= MIN_DURATION_S):
            raise ValueError(
                f"times_s must be strictly increasing, by {MIN_DURATION_S:g} s or more, got {times}"
            )
        if self.yaw_rad is None:
            chords = np.diff(points, axis=0)
            headings = [_heading(chord) for chord in chords]
            yaw = np.unwrap([*headings, headings[-1]])
        else:
            yaw = _frozen_array("yaw_rad", self.yaw_rad, (count,))
            object.__setattr__(self, "yaw_rad", yaw)
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "times_s", times)
        # Imported here, not at the top: scipy costs every command 0.7 s to import, and only
        # missions with waypoint paths need it.
        from scipy.interpolate import CubicSpline

        spline = CubicSpline(times, np.column_stack([points, yaw]), axis=0, bc_type="clamped")
        object.__setattr__(self, "_spline", spline)

    @property
    def duration_s(self) -> float:
        """Duration (s): the time of the last waypoint."""
        return float(self.times_s[-1])

    def sample(self, t_s: float) -> TrajectorySample:
        """Reference at time ``t_s`` (s); see the module docstring for times outside."""
        t, moving = _clamp_time(t_s, self.duration_s)
        value = self._spline(t)
        rate = self._spline(t, 1) if moving else np.zeros(4)
        accel = self._spline(t, 2) if moving else np.zeros(4)
        return TrajectorySample(value[:3], rate[:3], accel[:3], value[3], rate[3], accel[3])


@dataclass(frozen=True, slots=True)
class TimeScaled:
    """Replays another trajectory ``rate`` times faster (``rate`` < 1 plays it slower).

    The path is unchanged; velocities scale by ``rate`` and accelerations by ``rate²``.

    Attributes:
        inner: The trajectory to replay.
        rate: Playback rate (> 0).
    """

    inner: Trajectory
    rate: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "rate", _positive("rate", self.rate))

    @property
    def duration_s(self) -> float:
        """Duration (s): the inner duration divided by ``rate``."""
        return self.inner.duration_s / self.rate

    def sample(self, t_s: float) -> TrajectorySample:
        """Inner reference at time ``rate * t_s`` with derivatives rescaled to ``t_s`` (s)."""
        inner = self.inner.sample(t_s * self.rate)
        rate, rate2 = self.rate, self.rate * self.rate
        return TrajectorySample(
            inner.position,
            rate * inner.velocity,
            rate2 * inner.acceleration,
            inner.yaw_rad,
            rate * inner.yaw_rate_rad_s,
            rate2 * inner.yaw_acceleration_rad_s2,
        )


@dataclass(frozen=True, slots=True)
class AngleSample:
    """A scalar angle reference at one instant.

    Attributes:
        angle_rad: Angle, rad.
        rate_rad_s: Angular rate, rad/s.
        acceleration_rad_s2: Angular acceleration, rad/s².
    """

    angle_rad: float
    rate_rad_s: float
    acceleration_rad_s2: float


@dataclass(frozen=True, slots=True)
class TipProfile:
    """Minimum-jerk ramp of the box's tip angle, for rolling it over an edge.

    The tip angle is the box's rotation about the edge it pivots on (typically 0 → π/2). The
    ramp starts and ends with zero rate and acceleration; outside [0, duration_s] it rests
    at the nearest end angle.

    Attributes:
        final_angle_rad: Angle at the end, rad.
        duration_s: Duration, s (> 0).
        initial_angle_rad: Angle at the start, rad.
    """

    final_angle_rad: float
    duration_s: float
    initial_angle_rad: float = 0.0

    def __post_init__(self) -> None:
        for name in ("final_angle_rad", "initial_angle_rad"):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))
        object.__setattr__(self, "duration_s", _duration("duration_s", self.duration_s))

    def sample(self, t_s: float) -> AngleSample:
        """Angle reference at time ``t_s`` (s) since the start of the ramp."""
        s, s_dot, s_ddot = _progress(t_s, self.duration_s, "min_jerk")
        span = self.final_angle_rad - self.initial_angle_rad
        return AngleSample(
            _lerp(self.initial_angle_rad, self.final_angle_rad, s), span * s_dot, span * s_ddot
        )
