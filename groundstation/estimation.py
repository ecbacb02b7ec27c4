"""Estimates from mocap: each body's smoothed motion, the box's yaw and tilt, the cable's pull.

Mocap gives poses only. Velocity and acceleration come from least-squares polynomial fits over
short sliding windows (a line over ~50 ms for velocity, a parabola over ~250 ms for
acceleration: double-differencing 1 mm noise at 120 Hz would give tens of m/s²). The box's yaw
is kept continuous and taken modulo its square footprint's symmetry (a quarter turn), so that
it survives rolls onto other faces. The cable's pull on a quad is what its thrust does not
explain of its motion: F = m (a + g e3) − thrust R e3.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from groundstation.box import tilt_of
from groundstation.constants import GRAVITY_M_S2
from groundstation.types import BoxState, Pose, Vector3, VehicleState, vector

_ZERO = vector((0.0, 0.0, 0.0))


_WEIGHTS: dict[tuple[bytes, int], np.ndarray] = {}


def _derivative_weights(offsets_us: np.ndarray, degree: int) -> np.ndarray:
    """Weights that give the ``degree``-th derivative at the last sample of the least-squares
    polynomial fit of that degree through samples at these time offsets (µs, last = 0).

    Mocap frames come on a fixed grid, so the same few offset patterns recur: the fit is a
    cached dot product, not a solve per tick.
    """
    key = (offsets_us.tobytes(), degree)
    weights = _WEIGHTS.get(key)
    if weights is None:
        if len(_WEIGHTS) > 4096:
            _WEIGHTS.clear()
        basis = np.vander(offsets_us * 1e-6, degree + 1, increasing=True)
        weights = _WEIGHTS[key] = np.linalg.pinv(basis)[degree] * math.factorial(degree)
    return weights


def _fit_derivative(offsets_us: np.ndarray, values: np.ndarray, degree: int) -> np.ndarray:
    """The ``degree``-th derivative at the last sample of a least-squares polynomial fit of
    that degree, as a read-only vector."""
    derivative = _derivative_weights(offsets_us, degree) @ values
    derivative.setflags(write=False)
    return derivative


_BOTH: dict[tuple[bytes, int], np.ndarray] = {}


def _fit_velocity_and_acceleration(
    offsets_us: np.ndarray, values: np.ndarray, recent: int
) -> tuple[np.ndarray, np.ndarray]:
    """Both fits of a tick in one product: the line's slope through the samples from index
    ``recent`` on and the parabola's second derivative through all of them (read-only).

    The two rows of weights are cached together (the line's zero before ``recent``), so a
    tick makes one lookup and one small matrix product instead of two of each.
    """
    key = (offsets_us.tobytes(), recent)
    rows = _BOTH.get(key)
    if rows is None:
        if len(_BOTH) > 4096:
            _BOTH.clear()
        rows = np.zeros((2, len(offsets_us)))
        rows[0, recent:] = _derivative_weights(offsets_us[recent:], 1)
        rows[1] = _derivative_weights(offsets_us, 2)
        _BOTH[key] = rows
    both = rows @ values
    both.setflags(write=False)
    return both[0], both[1]


class BodyTracker:
    """Smoothed position, velocity and acceleration of one rigid body from its mocap poses.

    The last ``acceleration_window_s`` of samples live in preallocated arrays (a window that
    slides along them and is moved back to the front when it reaches the end), so a tick
    fits views of them instead of building arrays anew.
    """

    def __init__(self, velocity_window_s: float = 0.05, acceleration_window_s: float = 0.25):
        self._velocity_window_s = velocity_window_s
        self._acceleration_window_s = acceleration_window_s
        self._times = np.empty(64)
        self._points = np.empty((64, 3))
        self._start = self._end = 0
        # The same times as floats, and where the velocity's window starts: the windows only
        # ever move forward, so each bound is found by stepping on from the last one.
        self._time_list: list[float] = []
        self._recent = 0
        self.pose: Pose | None = None
        self.last_seen_s: float | None = None
        self.velocity = _ZERO
        self.acceleration = _ZERO

    def update(self, time_s: float, pose: Pose) -> None:
        """Take a new pose captured at ``time_s`` (capture times increase)."""
        self.pose = pose
        self.last_seen_s = time_s
        if self._end == len(self._times):
            self._make_room()
        end = self._end
        self._times[end] = time_s
        self._points[end] = pose.position
        self._time_list.append(time_s)
        self._end = end = end + 1
        listed, start, recent = self._time_list, self._start, self._recent
        oldest = time_s - self._acceleration_window_s
        while listed[start] < oldest:  # the first sample at or after it (the new one is)
            start += 1
        newest = time_s - self._velocity_window_s
        recent = max(recent, start)
        while listed[recent] < newest:
            recent += 1
        self._start, self._recent = start, recent
        times, points = self._times[start:end], self._points[start:end]
        # One set of offsets for both fits: the velocity's window is the newest part.
        offsets = np.rint((times - time_s) * 1e6)
        recent -= start
        if len(times) >= 5 and len(times) - recent >= 2:
            self.velocity, self.acceleration = _fit_velocity_and_acceleration(
                offsets, points, recent
            )
            return
        if len(times) - recent >= 2:
            self.velocity = _fit_derivative(offsets[recent:], points[recent:], 1)
        if len(times) >= 5:
            self.acceleration = _fit_derivative(offsets, points, 2)

    def _make_room(self) -> None:
        """Move the window to the front of its arrays, doubling them when it fills half."""
        start, end = self._start, self._end
        count = end - start
        if 2 * count > len(self._times):
            times, points = np.empty(2 * len(self._times)), np.empty((2 * len(self._times), 3))
        else:
            times, points = self._times, self._points
        times[:count] = self._times[start:end]
        points[:count] = self._points[start:end]
        self._times, self._points, self._start, self._end = times, points, 0, count
        del self._time_list[:start]
        self._recent -= start

    def age_s(self, now_s: float) -> float:
        """Time since the body was last seen (inf if never)."""
        return math.inf if self.last_seen_s is None else now_s - self.last_seen_s


class TensionEstimator:
    """The cable's pull on a quad, from its commanded thrust and its measured acceleration.

    F = m (a + g e3) − thrust R e3, low-passed with time constant ``time_constant_s``.
    """

    def __init__(self, mass_kg: float, time_constant_s: float = 0.15) -> None:
        self._mass = mass_kg
        self._tau = time_constant_s
        self._last_s: float | None = None
        self._force: tuple[float, float, float] | None = None
        self._force_vector: np.ndarray | None = None

    @property
    def force_n(self) -> np.ndarray | None:
        """The estimate (N, world), None until a thrust is known."""
        if self._force_vector is None and self._force is not None:
            self._force_vector = vector(self._force)  # made when read, not every tick
        return self._force_vector

    @property
    def magnitude_n(self) -> float:
        """|F| (N), nan until a thrust is known."""
        return math.nan if self._force is None else math.hypot(*self._force)

    def update(self, time_s: float, tracker: BodyTracker, thrust_n: float) -> None:
        """Fold in one tick; a NaN thrust (unknown) leaves the estimate unchanged."""
        if tracker.pose is None or not math.isfinite(thrust_n):
            return
        x, y, z, w = tracker.pose.quaternion_xyzw.tolist()
        ax, ay, az = tracker.acceleration.tolist()
        m = self._mass
        # R e3, the body z axis in the world frame: the last column of the rotation.
        raw = (
            m * ax - thrust_n * (2 * (x * z + w * y)),
            m * ay - thrust_n * (2 * (y * z - w * x)),
            m * (az + GRAVITY_M_S2) - thrust_n * (1 - 2 * (x * x + y * y)),
        )
        if self._force is None or self._last_s is None:
            self._force = raw
        else:
            blend = min(1.0, (time_s - self._last_s) / self._tau)
            fx, fy, fz = self._force
            self._force = (
                fx + blend * (raw[0] - fx),
                fy + blend * (raw[1] - fy),
                fz + blend * (raw[2] - fz),
            )
        self._force_vector = None
        self._last_s = time_s


def _first_smallest(a: float, b: float, c: float) -> int:
    """The index of the smallest of three values, the first of equals (as ``min`` picks it,
    without its key function's cost on the tick)."""
    if a <= b and a <= c:
        return 0
    return 1 if b <= c else 2


class BoxYaw:
    """The box's heading, continuous in time and modulo a quarter turn (a square footprint).

    Any face may be the front of a cube, and after a roll its body x axis may point up; the
    heading is that of its most horizontal body axis, shifted by quarter turns to stay nearest
    the previous estimate (initially the mission's yaw).
    """

    def __init__(self, initial_rad: float) -> None:
        self.yaw_rad = initial_rad

    def update(self, pose: Pose) -> float:
        first, second, third = pose.rotation_rows()
        axis = _first_smallest(abs(third[0]), abs(third[1]), abs(third[2]))  # least vertical
        heading = math.atan2(second[axis], first[axis])
        quarter = math.pi / 2
        turns = round((self.yaw_rad - heading) / quarter)
        self.yaw_rad = heading + turns * quarter
        return self.yaw_rad


class SteadyTilt:
    """The box's tilt away from its nearest face, de-noised for reporting (rad).

    The angle from world z of the mean, over the last ``frames`` poses, of the box axis
    nearest to world z (signed to point up). Mocap attitude noise of about 1° a frame would
    otherwise read as a tipped box: the largest of thousands of noisy tilts is several times
    the noise. Only a box at rest is averaged: the window restarts when another axis becomes
    the nearest (the box went over an edge) or a pose turns more than ``moving_rad`` from the
    window's mean (it is moving). nan until the window is full; the controller uses the raw
    tilt, not this.
    """

    def __init__(self, frames: int = 60, moving_rad: float = math.radians(5.0)) -> None:
        self._ups: deque[Vector3] = deque(maxlen=frames)
        self._sum = (0.0, 0.0, 0.0)
        self._axis: int | None = None
        self._moving_cos = math.cos(moving_rad)

    def update(self, pose: Pose) -> None:
        first, second, third = pose.rotation_rows()
        axis = _first_smallest(-abs(third[0]), -abs(third[1]), -abs(third[2]))  # most vertical
        sign = math.copysign(1.0, third[axis])
        up = (first[axis] * sign, second[axis] * sign, third[axis] * sign)
        count = max(len(self._ups), 1)
        sx, sy, sz = self._sum
        mx, my, mz = sx / count, sy / count, sz / count
        moving = bool(self._ups) and up[0] * mx + up[1] * my + up[2] * mz < (
            self._moving_cos * math.sqrt(mx * mx + my * my + mz * mz)
        )
        if axis != self._axis or moving:
            self._ups.clear()
            self._sum = (0.0, 0.0, 0.0)
            self._axis = axis
        sx, sy, sz = self._sum
        if len(self._ups) == self._ups.maxlen:
            ox, oy, oz = self._ups[0]
            sx, sy, sz = sx - ox, sy - oy, sz - oz
        self._ups.append(up)
        self._sum = (sx + up[0], sy + up[1], sz + up[2])

    @property
    def tilt_rad(self) -> float:
        if len(self._ups) < self._ups.maxlen:  # type: ignore[operator]
            return math.nan
        sx, sy, sz = self._sum
        return math.acos(min(1.0, sz / math.sqrt(sx * sx + sy * sy + sz * sz)))


def vehicle_state(tracker: BodyTracker, now_s: float) -> VehicleState | None:
    """The tracker's estimate as a VehicleState, or None before the first pose."""
    if tracker.pose is None:
        return None
    return VehicleState(
        position=vector(tracker.pose.position),
        velocity=tracker.velocity,
        acceleration=tracker.acceleration,
        yaw_rad=tracker.pose.yaw_rad,
        age_s=tracker.age_s(now_s),
    )


def box_state(tracker: BodyTracker, yaw: BoxYaw, yaw_rate: float, now_s: float) -> BoxState | None:
    """The box estimate, or None before the first pose."""
    if tracker.pose is None:
        return None
    return BoxState(
        position=vector(tracker.pose.position),
        velocity=tracker.velocity,
        yaw_rad=yaw.yaw_rad,
        yaw_rate_rad_s=yaw_rate,
        tilt_rad=tilt_of(tracker.pose.quaternion_xyzw.tolist()),
        age_s=tracker.age_s(now_s),
    )


class Estimator:
    """All the station knows of the lab, updated once per mocap frame.

    Args:
        masses_kg: each quad's mass, for its tension estimate.
        initial_box_yaw_rad: the box's yaw at the start (resolves its quarter-turn symmetry).
    """

    def __init__(self, masses_kg: dict[str, float], initial_box_yaw_rad: float) -> None:
        self.trackers = {name: BodyTracker() for name in (*masses_kg, "box")}
        self.tensions = {name: TensionEstimator(mass) for name, mass in masses_kg.items()}
        self._box_yaw = BoxYaw(initial_box_yaw_rad)
        self._steady_tilt = SteadyTilt()
        self._yaw_history: deque[tuple[float, float]] = deque(maxlen=7)
        self._box_cache: tuple[float, BoxState | None] | None = None

    def update(self, time_s: float, poses: dict[str, Pose], thrusts_n: dict[str, float]) -> None:
        """Fold in one frame captured at ``time_s`` and the quads' current thrusts."""
        self._box_cache = None
        for name, pose in poses.items():
            tracker = self.trackers.get(name)
            if tracker is not None:
                tracker.update(time_s, pose)
        box_pose = poses.get("box")
        if box_pose is not None:
            self._yaw_history.append((time_s, self._box_yaw.update(box_pose)))
            self._steady_tilt.update(box_pose)
        for name, tension in self.tensions.items():
            tension.update(time_s, self.trackers[name], thrusts_n.get(name, math.nan))

    def vehicle(self, name: str, now_s: float) -> VehicleState | None:
        """A quad's state, or None before it was seen."""
        return vehicle_state(self.trackers[name], now_s)

    def box(self, now_s: float) -> BoxState | None:
        """The box's state, or None before it was seen (computed once per tick)."""
        if self._box_cache is not None and self._box_cache[0] == now_s:
            return self._box_cache[1]
        state = self._box_state(now_s)
        self._box_cache = (now_s, state)
        return state

    def _box_state(self, now_s: float) -> BoxState | None:
        history = self._yaw_history
        rate = 0.0
        if len(history) >= 2 and history[-1][0] > history[0][0]:
            rate = (history[-1][1] - history[0][1]) / (history[-1][0] - history[0][0])
        return box_state(self.trackers["box"], self._box_yaw, rate, now_s)

    @property
    def steady_box_tilt_rad(self) -> float:
        """The box's tilt de-noised for reports (:class:`SteadyTilt`), nan until known."""
        return self._steady_tilt.tilt_rad

    def box_pose(self) -> Pose | None:
        """The box's last seen pose (for its full attitude), or None."""
        return self.trackers["box"].pose

    def cable_force(self, name: str) -> np.ndarray | None:
        """Estimated force of the cable on a quad (N, world), None until thrust is known."""
        return self.tensions[name].force_n

    def tension_n(self, name: str) -> float:
        """The magnitude of :meth:`cable_force` (N), nan until thrust is known."""
        return self.tensions[name].magnitude_n

    def last_seen(self) -> dict[str, float | None]:
        """When each body was last seen (s), for the safety monitor."""
        return {name: tracker.last_seen_s for name, tracker in self.trackers.items()}
