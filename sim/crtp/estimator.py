"""The onboard Kalman filter's position uncertainty, as a client reads it (``kalman.varP*``).

The sim's onboard estimate itself is exact; what a ground station can observe of the real
estimator — its position variance settling once external poses arrive, growing when they stop,
jumping back up after ``kalman.resetEstimation`` — is modelled here so that pre-flight checks
(reset, then wait for the variance to settle, as cflib's examples do) behave as on a
Crazyflie. Per axis a position/velocity filter with the firmware's defaults (``kalman_core.c``):
initial std devs 100 m (x, y), 1 m (z), 0.01 m/s; acceleration process noise 0.5 (x, y) and
1.0 (z), added per prediction step as ``(a dt²)²`` on position and ``(a dt)²`` on velocity;
prediction at 100 Hz; variances kept within [1e-6, 100].
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["PositionVariance"]

INITIAL_POSITION_STD_M = (100.0, 100.0, 1.0)
INITIAL_VELOCITY_STD_M_S = 0.01
PROCESS_NOISE_ACC = (0.5, 0.5, 1.0)
PREDICTION_STEP_S = 0.01
MIN_COVARIANCE = 1e-6
MAX_COVARIANCE = 100.0


@dataclass(slots=True)
class _Axis:
    """One axis's covariance [[pp, pv], [pv, vv]] (m², m²/s, m²/s²)."""

    pp: float
    pv: float
    vv: float

    def predict(self, dt: float, acc_noise: float) -> None:
        # P <- F P F^T + Q with F = [[1, dt], [0, 1]].
        self.pp += 2.0 * dt * self.pv + dt * dt * self.vv + (acc_noise * dt * dt) ** 2
        self.pv += dt * self.vv
        self.vv += (acc_noise * dt) ** 2
        self.bound()

    def measure(self, variance_m2: float) -> None:
        # Scalar position measurement: K = P H^T / (H P H^T + R), P <- (I - K H) P.
        innovation = self.pp + variance_m2
        k_p, k_v = self.pp / innovation, self.pv / innovation
        pp, pv = self.pp, self.pv
        self.pp = pp - k_p * pp
        self.pv = pv - k_p * pv
        self.vv = self.vv - k_v * pv
        self.bound()

    def bound(self) -> None:
        self.pp = min(max(self.pp, MIN_COVARIANCE), MAX_COVARIANCE)
        self.vv = min(max(self.vv, MIN_COVARIANCE), MAX_COVARIANCE)


class PositionVariance:
    """The x, y, z position variance of a Crazyflie's Kalman filter over time."""

    def __init__(self, now_s: float) -> None:
        self._axes: tuple[_Axis, ...] = ()
        self._time_s = now_s
        self.reset(now_s)

    def reset(self, now_s: float) -> None:
        """Back to the initial uncertainty (boot, ``kalman.resetEstimation``)."""
        self._axes = tuple(
            _Axis(std * std, 0.0, INITIAL_VELOCITY_STD_M_S**2) for std in INITIAL_POSITION_STD_M
        )
        for axis in self._axes:
            axis.bound()
        self._time_s = now_s

    def measure_position(self, now_s: float, std_dev_m: float) -> None:
        """Fuse an external position (extpos/extpose) with the given std dev (m)."""
        self._advance(now_s)
        for axis in self._axes:
            axis.measure(std_dev_m * std_dev_m)

    def variances(self, now_s: float) -> tuple[float, float, float]:
        """``kalman.varPX``, ``varPY``, ``varPZ`` at ``now_s`` (m²)."""
        self._advance(now_s)
        x, y, z = (axis.pp for axis in self._axes)
        return x, y, z

    def _advance(self, now_s: float) -> None:
        while now_s - self._time_s >= PREDICTION_STEP_S:
            for axis, noise in zip(self._axes, PROCESS_NOISE_ACC, strict=True):
                axis.predict(PREDICTION_STEP_S, noise)
            self._time_s += PREDICTION_STEP_S
