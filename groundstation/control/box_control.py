"""The box controller (paper §IV, eq. 6–11) and the quads' places around the box.

The box-level PID on position (eq. 6) and PD on yaw (eq. 7) do not command forces directly:
the quads hold the cable's legs, so the controller moves the *formation*. It shifts the box
reference the quads are placed around by the PID's force over the formation's pull stiffness
(how hard the two quads' position loops pull per metre they are held back), and turns it by
the yaw PD. The quads are then placed per eq. 8–11 around that corrected reference: each
contact point moves with the box (including its tip while rolling), each leg keeps its
elevation γ and top-view angle α in the box's heading frame, so quads never follow a tipping
box into the floor. The estimated cable force is fed forward to each quad (a −= F / m) so its
position loop does not have to be pulled off its place to carry the load.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from groundstation.box import (
    BoxGeometry,
    BoxReference,
    ContactGeometry,
    contact_points,
    leg_directions,
    quad_targets,
)
from groundstation.mission.schema import ControllerSpec
from groundstation.types import BoxState, Setpoint, vector

MAX_YAW_CORRECTION_RAD = 0.5
MAX_SHIFT_M = 0.25


@dataclass(frozen=True, slots=True)
class Placement:
    """Where one quad must be: position (m), velocity (m/s), acceleration (m/s²), world."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


_HAT_E3 = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])


class Placer:
    """cf1's and cf2's places around a box (eq. 9–11 with world-fixed leg angles).

    r_i = r_b + Rz(ψ) Ry(φ) p_i + ℓ Rz(ψ) d_i: the contact point p_i turns with the box, the
    leg direction d_i (elevation γ, opening α) only with its heading. The contact points and
    legs are fixed for a step, so they are computed once here; :meth:`places` runs per tick.
    """

    def __init__(self, box: BoxGeometry, contact: ContactGeometry) -> None:
        self._points = np.array(contact_points(box, contact.height_m))
        self._legs = contact.leg_length_m * np.array(leg_directions(contact))

    def places(self, reference: BoxReference) -> tuple[Placement, Placement]:
        """The two places for a box reference."""
        p, v, a = quad_targets(reference, self._points)
        c, s = math.cos(reference.yaw_rad), math.sin(reference.yaw_rad)
        rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        rate, acceleration = reference.yaw_rate_rad_s, reference.yaw_acceleration_rad_s2
        turn = rz @ _HAT_E3  # dRz/dψ
        legs = self._legs
        lp = legs @ rz.T
        lv = rate * legs @ turn.T
        la = legs @ (acceleration * turn + rate * rate * turn @ _HAT_E3).T
        return (
            Placement(p[0] + lp[0], v[0] + lv[0], a[0] + la[0]),
            Placement(p[1] + lp[1], v[1] + lv[1], a[1] + la[1]),
        )


class BoxController:
    """PID on the box's position and PD on its yaw, as a correction of its reference.

    Args:
        gains: the mission's controller section.
        pull_stiffness_n_m: force the formation's pull grows by per metre of shift.
        box_mass_kg: for the acceleration feed-forward m_b r̈_d of eq. 6.
    """

    def __init__(
        self, gains: ControllerSpec, pull_stiffness_n_m: float, box_mass_kg: float
    ) -> None:
        self._gains = gains
        self._stiffness = pull_stiffness_n_m
        self._mass = box_mass_kg
        self._integral = np.zeros(3)

    def reset(self) -> None:
        """Forget the integral (a new action)."""
        self._integral = np.zeros(3)

    def correct(self, dt_s: float, desired: BoxReference, box: BoxState) -> BoxReference:
        """The corrected reference to place the quads around."""
        g = self._gains.box_position
        error = desired.position - box.position
        error[2] = 0.0
        rate_error = desired.velocity - box.velocity
        rate_error[2] = 0.0
        ki = np.array(g.ki)
        self._integral += error * dt_s
        # Anti-windup: the integral's force never exceeds its limit on any axis.
        limit = np.divide(g.integral_limit_n, ki, out=np.zeros(3), where=ki > 0)
        self._integral = np.clip(self._integral, -limit, limit)
        force = np.array(g.kp) * error + np.array(g.kv) * rate_error + ki * self._integral
        force[:2] += self._mass * desired.acceleration[:2]
        shift = force / self._stiffness
        norm = float(np.linalg.norm(shift))
        if norm > MAX_SHIFT_M:
            shift *= MAX_SHIFT_M / norm
        y = self._gains.box_yaw
        yaw_error = math.remainder(desired.yaw_rad - box.yaw_rad, 2 * math.pi)
        turn = y.kp * yaw_error + y.kv * (desired.yaw_rate_rad_s - box.yaw_rate_rad_s)
        turn = max(-MAX_YAW_CORRECTION_RAD, min(MAX_YAW_CORRECTION_RAD, turn))
        return BoxReference(
            position=desired.position + shift,
            velocity=desired.velocity,
            acceleration=desired.acceleration,
            yaw_rad=desired.yaw_rad + turn,
            yaw_rate_rad_s=desired.yaw_rate_rad_s,
            yaw_acceleration_rad_s2=desired.yaw_acceleration_rad_s2,
            tip_rad=desired.tip_rad,
            tip_rate_rad_s=desired.tip_rate_rad_s,
            tip_acceleration_rad_s2=desired.tip_acceleration_rad_s2,
        )


def placement_setpoints(
    places: tuple[Placement, Placement],
    cable_forces: tuple[np.ndarray | None, np.ndarray | None],
    masses_kg: tuple[float, float],
    feedforward_share: float = 1.0,
    yaw_rad: float = 0.0,
) -> dict[str, Setpoint]:
    """Setpoints at the quads' places, with the estimated cable force fed forward."""
    result = {}
    for name, place, force, mass in zip(
        ("cf1", "cf2"), places, cable_forces, masses_kg, strict=True
    ):
        acceleration = place.acceleration
        if force is not None:
            acceleration = acceleration - feedforward_share * force / mass
        result[name] = Setpoint(place.position, place.velocity, vector(acceleration), yaw_rad)
    return result
