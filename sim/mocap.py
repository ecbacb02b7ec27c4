"""Emulated motion capture: poses of cf1, cf2 and the box as a real mocap reports them.

Frames come at the mission's rate with exact timestamps k / rate. Each pose is the body's true
pose ``latency_s`` earlier (interpolated between physics steps), plus seeded Gaussian noise,
and a body may be missing from a frame (random dropouts, or blocked on purpose by a test to
emulate an occluded rigid body). Same seed, same frames.
"""

from __future__ import annotations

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
    position = tuple(pa + f * (pb - pa) for pa, pb in zip(a.position, b.position, strict=True))
    qa, qb = a.quaternion_xyzw, b.quaternion_xyzw
    if sum(x * y for x, y in zip(qa, qb, strict=True)) < 0.0:
        qb = tuple(-x for x in qb)
    q = [x + f * (y - x) for x, y in zip(qa, qb, strict=True)]
    norm = math.sqrt(sum(x * x for x in q))
    return BodyPose(position, tuple(x / norm for x in q))  # type: ignore[arg-type]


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

    def frame_due(self, time_s: float) -> bool:
        """Whether the next frame's capture time has been reached."""
        return time_s >= self.next_frame_time_s - 1e-12

    def capture(self) -> MocapFrame:
        """The next frame, from the recorded history (call once ``frame_due``)."""
        index = self._next_index
        self._next_index += 1
        capture_time = index * self.period_s
        truth = self._true_poses_at(max(capture_time - self.latency_s, 0.0))
        poses = {}
        for body in BODIES:
            # Draw every random number whether the body is seen or not: frames stay identical
            # for a seed whatever is blocked.
            dropped = self._rng.random() < self.dropout_rate
            noise = self._rng.standard_normal(6) * self.noise_std_m
            if dropped or capture_time < self._blocked_until.get(body, -math.inf):
                continue
            poses[body] = self._noisy(truth[body], noise)
        return MocapFrame(index, capture_time, poses)

    def _true_poses_at(self, time_s: float) -> dict[str, BodyPose]:
        history = self._history
        if time_s <= history[0][0]:
            return history[0][1]
        for (t0, p0), (t1, p1) in zip(history, list(history)[1:], strict=False):
            if t0 <= time_s <= t1:
                f = (time_s - t0) / (t1 - t0) if t1 > t0 else 0.0
                return {body: _lerp_pose(p0[body], p1[body], f) for body in p0}
        return history[-1][1]

    @staticmethod
    def _noisy(pose: BodyPose, noise: np.ndarray) -> BodyPose:
        if not noise.any():
            return pose
        position = tuple(p + float(n) for p, n in zip(pose.position, noise[:3], strict=True))
        # Small rotation noise: a rotation vector of position noise over the marker lever arm.
        rx, ry, rz = (float(n) / MARKER_RADIUS_M for n in noise[3:])
        x, y, z, w = pose.quaternion_xyzw
        dx, dy, dz, dw = 0.5 * rx, 0.5 * ry, 0.5 * rz, 1.0
        q = (
            dw * x + dx * w + dy * z - dz * y,
            dw * y - dx * z + dy * w + dz * x,
            dw * z + dx * y - dy * x + dz * w,
            dw * w - dx * x - dy * y - dz * z,
        )
        norm = math.sqrt(sum(c * c for c in q))
        return BodyPose(position, tuple(c / norm for c in q))  # type: ignore[arg-type]
