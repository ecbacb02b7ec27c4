"""Emulated motion capture: poses of cf1, cf2 and the box as a real mocap reports them.

Frames come at the mission's rate with exact timestamps k / rate. Each pose is the body's true
pose ``latency_s`` earlier (interpolated between physics steps), plus seeded Gaussian noise,
and a body may be missing from a frame (random dropouts, or blocked on purpose by a test to
emulate an occluded rigid body). Same seed, same frames.
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

BODIES = ("cf1", "cf2", "box")
MARKER_RADIUS_M = 0.05
"""Typical marker spread; orientation noise is position noise over this lever arm (rad)."""


@dataclass(frozen=True, slots=True)
class BodyPose:
    """A rigid body's pose: position (m, world) and orientation quaternion (x, y, z, w)."""

    position: tuple[float, float, float]
    quaternion_xyzw: tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class MocapFrame:
    """One mocap frame.

    Attributes:
        index: frame number since the start (0, 1, ...).
        time_s: when the frame was captured (sim clock, s); poses are from ``time_s - latency``.
        poses: pose of each body seen in the frame; a missing body is absent.
    """

    index: int
    time_s: float
    poses: dict[str, BodyPose]


def _lerp_pose(a: BodyPose, b: BodyPose, f: float) -> BodyPose:
    """Pose a fraction ``f`` of the way from ``a`` to ``b`` (normalised quaternion lerp)."""
    ax, ay, az = a.position
    bx, by, bz = b.position
    qx, qy, qz, qw = a.quaternion_xyzw
    rx, ry, rz, rw = b.quaternion_xyzw
    if qx * rx + qy * ry + qz * rz + qw * rw < 0.0:
        rx, ry, rz, rw = -rx, -ry, -rz, -rw
    x, y, z, w = qx + f * (rx - qx), qy + f * (ry - qy), qz + f * (rz - qz), qw + f * (rw - qw)
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    return BodyPose(
        (ax + f * (bx - ax), ay + f * (by - ay), az + f * (bz - az)),
        (x / norm, y / norm, z / norm, w / norm),
    )


class EmulatedMocap:
    """Turns the stream of true poses at physics steps into mocap frames."""

    def __init__(
        self,
        rate_hz: float,
        *,
        noise_std_m: float = 0.0,
        latency_s: float = 0.0,
        dropout_rate: float = 0.0,
        seed: int = 0,
    ) -> None:
        self.period_s = 1.0 / rate_hz
        self.noise_std_m = noise_std_m
        self.latency_s = latency_s
        self.dropout_rate = dropout_rate
        self._rng = np.random.default_rng(seed)
        self._draws: list[list[list[float]]] = []
        self._history: deque[tuple[float, dict[str, BodyPose]]] = deque()
        self._blocked_until: dict[str, float] = {}
        self._next_index = 0

    @property
    def next_frame_time_s(self) -> float:
        """Capture time of the next frame (s)."""
        return self._next_index * self.period_s

    def block(self, body: str, until_s: float) -> None:
        """Hide ``body`` from every frame captured before ``until_s`` (emulated occlusion)."""
        if body not in BODIES:
            raise ValueError(f"unknown body '{body}' (bodies: {', '.join(BODIES)})")
        self._blocked_until[body] = until_s

    def record(self, time_s: float, poses: dict[str, BodyPose]) -> None:
        """Feed the true poses after a physics step at ``time_s``."""
        self._history.append((time_s, poses))
        keep_from = time_s - self.latency_s - 2.0 * self.period_s
        while len(self._history) > 2 and self._history[1][0] <= keep_from:
            self._history.popleft()

    @property
    def next_due_s(self) -> float:
        """The clock time from which the next frame may be captured (s): its capture time,
        less a rounding slack (the clock is a multiple of a physics step)."""
        return self.next_frame_time_s - 1e-12

    def capture(self) -> MocapFrame:
        """The next frame, from the recorded history (call once the clock reaches
        :attr:`next_due_s`)."""
        index = self._next_index
        self._next_index += 1
        capture_time = index * self.period_s
        truth = self._true_poses_at(self._pose_time_s(index))
        poses = {}
        # Every random number is drawn whether the body is seen or not: frames stay identical
        # for a seed whatever is blocked.
        for body, draw in zip(BODIES, self._next_draws(), strict=True):
            if draw[0] < self.dropout_rate or capture_time < self._blocked_until.get(body, -1.0):
                continue
            poses[body] = self._noisy(truth[body], draw[1:])
        return MocapFrame(index, capture_time, poses)

    def wants_poses_after(self, step: int, step_s: float) -> bool:
        """Whether the true poses after physics step ``step`` (steps of ``step_s``, the clock
        at ``step * step_s``) must be recorded: a frame still to capture takes its poses
        between the two steps around its pose time, the first step at or after it and the
        one before. No other step is ever read: at 500 Hz and 120 frames a second, two steps
        in 4.2 are recorded, whatever the latency."""
        before, after = (step - 1) * step_s, (step + 1) * step_s
        index = self._next_index
        while (pose_time := self._pose_time_s(index)) <= after:
            if pose_time > before:
                return True
            index += 1
        return False

    def _pose_time_s(self, index: int) -> float:
        """When frame ``index``'s poses were true: its capture time less the latency (s)."""
        return max(index * self.period_s - self.latency_s, 0.0)

    def _next_draws(self) -> list[list[float]]:
        """One frame's random numbers per body: [uniform, 6 × N(0, σ)], drawn in blocks."""
        if not self._draws:
            block = 256
            uniform = self._rng.random((block, len(BODIES), 1))
            normal = self._rng.standard_normal((block, len(BODIES), 6)) * self.noise_std_m
            self._draws = np.concatenate([uniform, normal], axis=2).tolist()[::-1]
        return self._draws.pop()

    def _true_poses_at(self, time_s: float) -> dict[str, BodyPose]:
        history = self._history
        if time_s <= history[0][0]:
            return history[0][1]
        for (t0, p0), (t1, p1) in itertools.pairwise(history):
            if t0 <= time_s <= t1:
                f = (time_s - t0) / (t1 - t0) if t1 > t0 else 0.0
                return {body: _lerp_pose(p0[body], p1[body], f) for body in p0}
        return history[-1][1]

    @staticmethod
    def _noisy(pose: BodyPose, noise: list[float]) -> BodyPose:
        nx, ny, nz, rx, ry, rz = noise
        if not (nx or ny or nz or rx or ry or rz):
            return pose
        px, py, pz = pose.position
        # Small rotation noise: a rotation vector of position noise over the marker lever arm,
        # applied as the quaternion (r/2, 1) times the pose's.
        dx, dy, dz = (
            (0.5 / MARKER_RADIUS_M) * rx,
            (0.5 / MARKER_RADIUS_M) * ry,
            (0.5 / MARKER_RADIUS_M) * rz,
        )
        x, y, z, w = pose.quaternion_xyzw
        qx, qy, qz = (
            x + dx * w + dy * z - dz * y,
            y - dx * z + dy * w + dz * x,
            (z + dx * y - dy * x + dz * w),
        )
        qw = w - dx * x - dy * y - dz * z
        norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        return BodyPose((px + nx, py + ny, pz + nz), (qx / norm, qy / norm, qz / norm, qw / norm))
