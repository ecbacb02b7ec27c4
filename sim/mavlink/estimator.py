"""What the simulated PX4's EKF2 makes of the external vision it is sent.

The sim knows the vehicle's exact state; what is modelled is what a ground station can get
wrong: which frame the autopilot's estimate is in, and whether it has one at all.

* **Frame.** With external vision as its only position and heading source, EKF2's local frame is
  the vision frame: z down (vision frames are gravity aligned), heading and origin wherever the
  vision data puts them. The model learns that frame from the first ``LEARN_SAMPLES`` samples
  after boot or a reset (the vehicle on the ground): the rotation about z, δ, from the heading
  each sample gives against the vehicle's true heading, and the origin from its position; then
  it keeps it, and the estimate in it is exact (as the CRTP model's) — so the latency of a
  loaded test machine does not become an estimator error. With δ = π/2 and a zero origin it is
  the ENU → NED map; with δ = 0 the FLU → FRD one. A client that sends mocap and setpoints in
  one consistent z-down frame flies where it asks; one that mixes frames does not — as on a real
  PX4. Without a heading in the vision (position only, or ``EKF2_EV_CTRL`` without the yaw bit)
  the heading is magnetic: δ stays π/2 (the lab's y taken as north).
* **Validity.** The local position is valid once ``MIN_SAMPLES`` vision samples were fused since
  boot or the last reset, and stays so while they keep coming at most ``EV_TIMEOUT_S`` apart;
  vision is fused only when ``EKF2_EV_CTRL`` has the horizontal and vertical position bits.
  A change of the sample's ``reset_counter`` restarts the frame (the vision source reset).

Frames: the world is the sim's (z up); "local" is EKF2's (z down). Pure: times are passed in.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["EV_TIMEOUT_S", "MIN_SAMPLES", "LocalFrame", "VisionEstimator"]

EV_TIMEOUT_S = 1.0
"""Longest gap between fused vision samples before the local position is invalid (s)."""
MIN_SAMPLES = 5
"""Fused samples after boot or a reset before the local position counts as valid."""
SMOOTHING = 0.2
"""Weight of each new sample in the frame estimate (the rest is the previous estimate)."""
LEARN_SAMPLES = 20
"""Samples after boot or a reset from which the frame is learned; later ones keep it."""

EV_HORIZONTAL, EV_VERTICAL, EV_YAW = 1, 2, 8  # EKF2_EV_CTRL bits


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True, slots=True)
class LocalFrame:
    """EKF2's local frame against the world: local = Rz(δ) · flip · world + origin.

    ``flip`` turns z up into z down (x, y, z → x, −y, −z); Rz(δ) rotates about the local
    (down) z axis. Headings: local = δ − world.
    """

    delta_rad: float = math.pi / 2.0
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def rotate_to_local(self, v: Sequence[float]) -> tuple[float, float, float]:
        """A world vector (velocity, acceleration) in the local frame."""
        x, y, z = float(v[0]), -float(v[1]), -float(v[2])
        c, s = math.cos(self.delta_rad), math.sin(self.delta_rad)
        return (c * x - s * y, s * x + c * y, z)

    def rotate_to_world(self, v: Sequence[float]) -> tuple[float, float, float]:
        """A local vector in the world frame."""
        c, s = math.cos(self.delta_rad), math.sin(self.delta_rad)
        x, y, z = float(v[0]), float(v[1]), float(v[2])
        fx, fy = c * x + s * y, -s * x + c * y
        return (fx, -fy, -z)

    def to_local(self, p: Sequence[float]) -> tuple[float, float, float]:
        """A world position in the local frame."""
        r = self.rotate_to_local(p)
        return (r[0] + self.origin[0], r[1] + self.origin[1], r[2] + self.origin[2])

    def to_world(self, p: Sequence[float]) -> tuple[float, float, float]:
        """A local position in the world."""
        o = self.origin
        return self.rotate_to_world((p[0] - o[0], p[1] - o[1], p[2] - o[2]))

    def heading_to_local(self, yaw_world_rad: float) -> float:
        return _wrap(self.delta_rad - yaw_world_rad)

    def heading_to_world(self, yaw_local_rad: float) -> float:
        return _wrap(self.delta_rad - yaw_local_rad)


class VisionEstimator:
    """EKF2's local frame and position validity, fed by vision samples."""

    def __init__(self) -> None:
        self.frame = LocalFrame()
        self.fused = 0
        """Vision samples fused since boot or the last reset."""
        self.rejected = 0
        """Vision samples not fused (EKF2_EV_CTRL without position, non-finite numbers)."""
        self._last_s: float | None = None
        self._reset_counter: int | None = None

    def fuse(
        self,
        now_s: float,
        position_local: Sequence[float],
        yaw_local_rad: float | None,
        true_position: Sequence[float],
        true_yaw_rad: float,
        reset_counter: int,
        ev_ctrl: int,
    ) -> bool:
        """Fuse one vision sample; False if it was not used.

        Args:
            position_local: the sample's position, in the frame the client chose (m).
            yaw_local_rad: its heading (rad), or None when it carries none.
            true_position, true_yaw_rad: the vehicle's exact world position and heading now.
            reset_counter: the sample's reset counter.
            ev_ctrl: EKF2_EV_CTRL.
        """
        values = [
            *position_local,
            true_yaw_rad,
            *(() if yaw_local_rad is None else (yaw_local_rad,)),
        ]
        needed = EV_HORIZONTAL | EV_VERTICAL
        if ev_ctrl & needed != needed or not all(math.isfinite(v) for v in values):
            self.rejected += 1
            return False
        restart = self._reset_counter != reset_counter or self.fused == 0
        self._reset_counter = reset_counter
        if not restart and self.fused >= LEARN_SAMPLES:
            self.fused += 1
            self._last_s = now_s
            return True
        delta = self.frame.delta_rad
        if yaw_local_rad is not None and ev_ctrl & EV_YAW:
            measured = _wrap(yaw_local_rad + true_yaw_rad)
            delta = measured if restart else _wrap(delta + SMOOTHING * _wrap(measured - delta))
        rotated = LocalFrame(delta).rotate_to_local(true_position)
        measured_origin = tuple(p - r for p, r in zip(position_local, rotated, strict=True))
        if restart:
            origin = measured_origin
            self.fused = 0
        else:
            origin = tuple(
                o + SMOOTHING * (m - o)
                for o, m in zip(self.frame.origin, measured_origin, strict=True)
            )
        self.frame = LocalFrame(delta, origin)  # type: ignore[arg-type]
        self.fused += 1
        self._last_s = now_s
        return True

    def valid(self, now_s: float) -> bool:
        """Whether the local position is valid now."""
        last = self._last_s
        return self.fused >= MIN_SAMPLES and last is not None and now_s - last <= EV_TIMEOUT_S

    def last_sample_age_s(self, now_s: float) -> float | None:
        """Seconds since the last fused sample, or None if none was."""
        return None if self._last_s is None else now_s - self._last_s
