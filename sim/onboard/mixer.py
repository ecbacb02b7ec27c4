"""Power distribution: collective thrust and body torques → four saturated motor thrusts.

This layer is the firmware's ``power_distribution_quadrotor.c`` in SI units: it splits what the
controller asks for over the four motors of an X-configuration quad, saturates each motor, and
reports the thrust and torques the motors really produce, which is what the physics applies.

Motor order and signs (body frame x forward, y left, z up; arm at 45° to x, d = L/√2; κ the
profile's ``thrust_to_torque_m``)::

    motor  position      roll τx   pitch τy   yaw τz
    m1     (+d, −d)      −d f1     −d f1      −κ f1     front right
    m2     (−d, −d)      −d f2     +d f2      +κ f2     rear right
    m3     (−d, +d)      +d f3     +d f3      −κ f3     rear left
    m4     (+d, +d)      +d f4     −d f4      +κ f4     front left

so m1 and m3 spin one way and m2 and m4 the other (τx = Σ y_i f_i, τy = −Σ x_i f_i).

Saturation follows the firmware's attitude-first cap: if a motor would exceed its maximum,
every motor is lowered by that excess (keeping the torques, giving up collective thrust), then
each motor is clipped to [0, max_thrust_n / 4].
"""

from __future__ import annotations

import math

from groundstation.vehicles import VehicleProfile
from sim.onboard.controller import Vec3

__all__ = ["Mixer", "MotorThrusts"]

MotorThrusts = tuple[float, float, float, float]
"""Thrusts of motors m1..m4 (N)."""


class Mixer:
    """The motor layout and limits of one profile.

    Args:
        profile: arm length, thrust-to-torque ratio and total maximum thrust.
    """

    __slots__ = ("_d", "_inv_4d", "_inv_4k", "_kappa", "max_motor_thrust_n")

    def __init__(self, profile: VehicleProfile) -> None:
        self._d = profile.arm_length_m / math.sqrt(2.0)
        self._kappa = profile.thrust_to_torque_m
        self._inv_4d = 1.0 / (4.0 * self._d)
        self._inv_4k = 1.0 / (4.0 * self._kappa)
        self.max_motor_thrust_n = profile.max_thrust_n / 4.0

    def motor_thrusts(self, thrust_n: float, torque_nm: Vec3) -> MotorThrusts:
        """Saturated motor thrusts for a wanted collective thrust and body torques.

        Args:
            thrust_n: collective thrust along body z (N).
            torque_nm: body torques (N·m).

        Returns:
            Thrusts of m1..m4 (N), each in [0, max_thrust_n / 4].
        """
        return self._cap(self._split(thrust_n, torque_nm))

    def wrench(self, motors: MotorThrusts) -> tuple[float, Vec3]:
        """Collective thrust (N) and body torques (N·m) the four motors produce."""
        f1, f2, f3, f4 = motors
        d, kappa = self._d, self._kappa
        return f1 + f2 + f3 + f4, (
            d * (f3 + f4 - f1 - f2),
            d * (f2 + f3 - f1 - f4),
            kappa * (f2 + f4 - f1 - f3),
        )

    def saturate(self, thrust_n: float, torque_nm: Vec3) -> tuple[float, Vec3]:
        """The thrust (N) and torques (N·m) the motors realise for a wanted pair.

        Returns the wanted pair itself when no motor saturates (the usual case in flight).
        """
        motors = self._split(thrust_n, torque_nm)
        f1, f2, f3, f4 = motors
        top = self.max_motor_thrust_n
        if 0.0 <= f1 <= top and 0.0 <= f2 <= top and 0.0 <= f3 <= top and 0.0 <= f4 <= top:
            return thrust_n, torque_nm
        return self.wrench(self._cap(motors))

    def _split(self, thrust_n: float, torque_nm: Vec3) -> MotorThrusts:
        """Unsaturated motor thrusts (N): the inverse of :meth:`wrench`."""
        t = 0.25 * thrust_n
        tx, ty, tz = torque_nm
        r, p, y = tx * self._inv_4d, ty * self._inv_4d, tz * self._inv_4k
        return t - r - p - y, t - r + p + y, t + r + p - y, t + r - p + y

    def _cap(self, motors: MotorThrusts) -> MotorThrusts:
        """Lower every motor by the largest excess over the maximum, then clip at 0."""
        excess = max(motors) - self.max_motor_thrust_n
        if excess < 0.0:
            excess = 0.0
        f1, f2, f3, f4 = motors
        f1, f2, f3, f4 = f1 - excess, f2 - excess, f3 - excess, f4 - excess
        return (
            f1 if f1 > 0.0 else 0.0,
            f2 if f2 > 0.0 else 0.0,
            f3 if f3 > 0.0 else 0.0,
            f4 if f4 > 0.0 else 0.0,
        )
