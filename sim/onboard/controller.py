"""Mellinger SE(3) tracking controller, as the Crazyflie firmware's ``controller_mellinger.c``.

This layer turns where the quad is and where it should be into a collective thrust and body
torques. It follows the firmware's structure in SI units and in a standard right-handed body
frame (x forward, y left, z up; no Crazyflie-frame sign flips):

    e_p = p_sp − p,  e_v = v_sp − v,  ∫e_p clamped per axis
    F_des = m a_sp + Kp∘e_p + Kd∘e_v + Ki∘∫e_p + m g ẑ
    thrust = max(F_des · z_B, 0)
    z_B,des = F_des / |F_des|,  y_B,des = z_B,des × x_C / |…|,  x_B,des = y_B,des × z_B,des
    e_R = ½ vee(R_desᵀ R − Rᵀ R_des),  e_ω = [0, 0, ψ̇_sp] − ω
    M = −kR∘e_R + kω∘e_ω − ki_m_z ∫e_R,z ẑ

As in the firmware, a zero thrust gives zero torque and clears the integrals. The hot path uses
plain floats and ``math`` only: it runs at 500 Hz for every simulated quad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from math import cos, sin, sqrt
from typing import NamedTuple

from groundstation.constants import GRAVITY_M_S2
from groundstation.vehicles import VehicleProfile

__all__ = ["BodyState", "FullState", "MellingerController", "MellingerGains", "Vec3", "yaw_of"]

Vec3 = tuple[float, float, float]
"""A 3-vector of floats."""

REFERENCE_MASS_KG = 0.130
"""Mass the default position gains were tuned for: the paper's CrazyBolt (kg)."""

_ZERO: Vec3 = (0.0, 0.0, 0.0)


class BodyState(NamedTuple):
    """The quad's estimated state, as the onboard estimator would report it.

    A named tuple rather than a frozen dataclass, like :class:`FullState`: one is built
    every control step, and a tuple builds in half the time.

    Attributes:
        position: centre of mass in the world frame (m).
        velocity: world-frame velocity (m/s).
        quaternion_xyzw: body-to-world rotation, unit quaternion (x, y, z, w).
        angular_velocity_body: angular velocity in the body frame (rad/s).
    """

    position: Vec3
    velocity: Vec3
    quaternion_xyzw: tuple[float, float, float, float]
    angular_velocity_body: Vec3


class FullState(NamedTuple):
    """A tracking setpoint: position with velocity and acceleration feed-forward.

    Attributes:
        position: desired position, world frame (m).
        velocity: desired velocity, world frame (m/s).
        acceleration: desired acceleration, world frame, gravity excluded (m/s²).
        yaw_rad: desired heading about world z, from world x (rad).
        yaw_rate_rad_s: desired yaw rate (rad/s).
    """

    position: Vec3
    velocity: Vec3 = _ZERO
    acceleration: Vec3 = _ZERO
    yaw_rad: float = 0.0
    yaw_rate_rad_s: float = 0.0


@dataclass(frozen=True, slots=True, kw_only=True)
class MellingerGains:
    """Controller gains in SI units (body frame x forward, z up).

    The position defaults are the prior work's onboard values for its 0.130 kg quad, except
    kd_z: 1.0 instead of 0.5, which damps z at ζ ≈ 0.9 rather than 0.44 (its hardware's
    estimator and motor lag were not modelled here); :meth:`for_profile` scales them by mass
    and derives the attitude gains from inertia.

    Attributes:
        kp_xy, kp_z: position gains (N/m).
        kd_xy, kd_z: velocity gains (N·s/m).
        ki_xy, ki_z: position-integral gains (N/(m·s)).
        i_range_xy, i_range_z: clamp on each axis of ∫e_p (m·s).
        kr: attitude gains about body x, y, z (N·m/rad).
        kw: angular-rate gains about body x, y, z (N·m·s/rad).
        ki_m_z: yaw attitude-integral gain (N·m/(rad·s)).
        i_range_m_z: clamp on ∫e_R,z (rad·s).
    """

    kp_xy: float = 1.5
    kd_xy: float = 0.8
    ki_xy: float = 0.1
    kp_z: float = 2.5
    kd_z: float = 1.0
    ki_z: float = 0.15
    i_range_xy: float = 2.0
    i_range_z: float = 0.4
    kr: Vec3
    kw: Vec3
    ki_m_z: float = 0.0
    i_range_m_z: float = 0.2

    @classmethod
    def for_profile(
        cls,
        profile: VehicleProfile,
        *,
        attitude_bandwidth_rad_s: float = 25.0,
        yaw_bandwidth_rad_s: float = 10.0,
        damping: float = 0.9,
    ) -> MellingerGains:
        """Gains giving every profile the same closed-loop dynamics.

        Position gains are the defaults times ``mass_kg / 0.130``, so the translational loop
        keeps the natural frequency and damping it has on the 0.130 kg reference quad (a 32 g
        Crazyflie gets a quarter of the gains, not four times the bandwidth). Attitude gains
        place each axis at ``ω`` and ``damping``: kR_i = J_i ω², kω_i = 2 ζ ω J_i, with
        ``attitude_bandwidth_rad_s`` for roll and pitch and ``yaw_bandwidth_rad_s`` for yaw.
        The yaw integral is slow, ki_m_z = 0.1 J_z ω_yaw³ (a pole near 0.1 ω_yaw).

        Args:
            profile: the vehicle.
            attitude_bandwidth_rad_s: roll/pitch natural frequency (rad/s).
            yaw_bandwidth_rad_s: yaw natural frequency (rad/s).
            damping: damping ratio ζ of each attitude axis.
        """
        jx, jy, jz = profile.inertia_kg_m2
        w, wz, zeta = attitude_bandwidth_rad_s, yaw_bandwidth_rad_s, damping
        base = cls(
            kr=(jx * w * w, jy * w * w, jz * wz * wz),
            kw=(2 * zeta * w * jx, 2 * zeta * w * jy, 2 * zeta * wz * jz),
            ki_m_z=0.1 * jz * wz**3,
        )
        scale = profile.mass_kg / REFERENCE_MASS_KG
        return replace(
            base,
            kp_xy=base.kp_xy * scale,
            kd_xy=base.kd_xy * scale,
            ki_xy=base.ki_xy * scale,
            kp_z=base.kp_z * scale,
            kd_z=base.kd_z * scale,
            ki_z=base.ki_z * scale,
        )


def yaw_of(quaternion_xyzw: tuple[float, float, float, float]) -> float:
    """Heading of the body x axis about world z, from world x (rad, in [−π, π])."""
    qx, qy, qz, qw = quaternion_xyzw
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


class MellingerController:
    """Stateful Mellinger controller for one quad, stepped at a fixed rate.

    Args:
        profile: the vehicle (mass for gravity compensation and feed-forward).
        gains: the gains; ``MellingerGains.for_profile(profile)`` when omitted.
        dt_s: the control period the integrals use (s); the caller steps at this rate.
    """

    __slots__ = ("_dt", "_gains", "_iemz", "_iex", "_iey", "_iez", "_k", "_mass", "_weight")

    def __init__(
        self, profile: VehicleProfile, gains: MellingerGains | None = None, dt_s: float = 1 / 500
    ) -> None:
        k = gains if gains is not None else MellingerGains.for_profile(profile)
        self._gains = k
        # The hot path unpacks one tuple instead of reading sixteen attributes.
        self._k = (
            *(k.kp_xy, k.kd_xy, k.ki_xy, k.i_range_xy, k.kp_z, k.kd_z, k.ki_z, k.i_range_z),
            *k.kr,
            *k.kw,
            *(k.ki_m_z, k.i_range_m_z),
        )
        self._mass = profile.mass_kg
        self._weight = profile.mass_kg * GRAVITY_M_S2
        self._dt = dt_s
        self.reset()

    @property
    def gains(self) -> MellingerGains:
        """The gains in use."""
        return self._gains

    def reset(self) -> None:
        """Clear the position and yaw integrals."""
        self._iex = self._iey = self._iez = self._iemz = 0.0

    def update(
        self, state: BodyState, setpoint: FullState, level: bool = False
    ) -> tuple[float, Vec3]:
        """One control step.

        Args:
            state: the current estimate.
            setpoint: what to track.
            level: the firmware's level-out mode: x and y are not controlled (desired
                attitude level, xy integrals frozen), z tracks ``setpoint.position[2]`` with
                zero velocity and acceleration feed-forward, and the current yaw is held.

        Returns:
            Collective thrust along body z (N, ≥ 0) and body torques (N·m, body frame).
        """
        kpxy, kdxy, kixy, rxy, kpz, kdz, kiz, rz, krx, kry, krz, kwx, kwy, kwz, kimz, rmz = self._k
        dt = self._dt
        position, velocity, quaternion, omega = state
        px, py, pz = position
        vx, vy, vz = velocity
        qx, qy, qz, qw = quaternion
        sp_position, sp_velocity, sp_acceleration, yaw, yaw_rate = setpoint
        # Body axes in the world frame (the columns of R): x_B = (xx, xy, xz), and so on.
        x2, y2, z2 = qx + qx, qy + qy, qz + qz
        qxx, qyy, qzz = qx * x2, qy * y2, qz * z2
        qxy, qxz, qyz = qx * y2, qx * z2, qy * z2
        qwx, qwy, qwz = qw * x2, qw * y2, qw * z2
        xx, xy, xz = 1.0 - qyy - qzz, qxy + qwz, qxz - qwy
        yx, yy, yz = qxy - qwz, 1.0 - qxx - qzz, qyz + qwx
        zx, zy, zz = qxz + qwy, qyz - qwx, 1.0 - qxx - qyy

        ez = sp_position[2] - pz
        iez = self._iez + ez * dt
        iez = self._iez = -rz if iez < -rz else (rz if iez > rz else iez)
        if level:
            fx = fy = 0.0
            fz = kpz * ez - kdz * vz + kiz * iez + self._weight
            yaw = yaw_of(quaternion)
            yaw_rate = 0.0
        else:
            sx, sy, _ = sp_position
            svx, svy, svz = sp_velocity
            ax, ay, az = sp_acceleration
            m = self._mass
            ex, ey = sx - px, sy - py
            iex, iey = self._iex + ex * dt, self._iey + ey * dt
            iex = self._iex = -rxy if iex < -rxy else (rxy if iex > rxy else iex)
            iey = self._iey = -rxy if iey < -rxy else (rxy if iey > rxy else iey)
            fx = m * ax + kpxy * ex + kdxy * (svx - vx) + kixy * iex
            fy = m * ay + kpxy * ey + kdxy * (svy - vy) + kixy * iey
            fz = m * az + kpz * ez + kdz * (svz - vz) + kiz * iez + self._weight

        # Work in body coordinates: R_desᵀR has entries d_i · b_j, so its rows are the desired
        # axes expressed in the body frame, and F_des in the body frame has the thrust as z.
        fbx = fx * xx + fy * xy + fz * xz
        fby = fx * yx + fy * yy + fz * yz
        thrust = fx * zx + fy * zy + fz * zz
        if thrust <= 0.0:
            self.reset()
            return 0.0, _ZERO
        inv_norm = 1.0 / sqrt(fbx * fbx + fby * fby + thrust * thrust)  # |F_des| ≥ thrust > 0
        zdx, zdy, zdz = fbx * inv_norm, fby * inv_norm, thrust * inv_norm  # z_B,des
        cx, cy = cos(yaw), sin(yaw)
        hx, hy, hz = cx * xx + cy * xy, cx * yx + cy * yy, cx * zx + cy * zy  # x_C
        ydx, ydy, ydz = zdy * hz - zdz * hy, zdz * hx - zdx * hz, zdx * hy - zdy * hx
        ny = sqrt(ydx * ydx + ydy * ydy + ydz * ydz)
        if ny < 1e-6:  # z_des along the heading: y_C = (−sin ψ, cos ψ, 0) is orthogonal to it
            ydx, ydy, ydz = cx * xy - cy * xx, cx * yy - cy * yx, cx * zy - cy * zx
        else:
            ydx, ydy, ydz = ydx / ny, ydy / ny, ydz / ny  # y_B,des
        xdy, xdz = ydz * zdx - ydx * zdz, ydx * zdy - ydy * zdx  # x_B,des = y × z (y, z parts)

        # e_R = ½ vee(R_desᵀR − RᵀR_des)
        #     = ½ (z_d·y_B − y_d·z_B, x_d·z_B − z_d·x_B, y_d·x_B − x_d·y_B)
        erx = 0.5 * (zdy - ydz)
        ery = 0.5 * (xdz - zdx)
        erz = 0.5 * (ydx - xdy)
        iemz = self._iemz + erz * dt
        iemz = self._iemz = -rmz if iemz < -rmz else (rmz if iemz > rmz else iemz)
        wx, wy, wz = omega
        return thrust, (
            -krx * erx - kwx * wx,
            -kry * ery - kwy * wy,
            -krz * erz + kwz * (yaw_rate - wz) - kimz * iemz,
        )
