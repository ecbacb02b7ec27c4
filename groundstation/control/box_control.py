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
    turning_point,
)
from groundstation.mission.schema import ControllerSpec
from groundstation.types import BoxState, Setpoint, Vector3, vector

MAX_YAW_CORRECTION_RAD = 0.5
MAX_SHIFT_M = 0.25


@dataclass(frozen=True, slots=True)
class Placement:
    """Where one quad must be: position (m), velocity (m/s), acceleration (m/s²), world."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


class Placer:
    """cf1's and cf2's places around a box (eq. 9–11 with world-fixed leg angles).

    r_i = r_b + Rz(ψ) Ry(φ) p_i + ℓ Rz(ψ) d_i: the contact point p_i turns with the box, the
    leg direction d_i (elevation γ, opening α) only with its heading. The contact points and
    legs are fixed for a step, so they are computed once here; :meth:`places` runs per tick.
    """

    def __init__(self, box: BoxGeometry, contact: ContactGeometry) -> None:
        points = np.array(contact_points(box, contact.height_m))
        legs = contact.leg_length_m * np.array(leg_directions(contact))
        self._points: list[Vector3] = [(x, y, z) for x, y, z in points.tolist()]
        self._legs: list[Vector3] = [(x, y, z) for x, y, z in legs.tolist()]

    def places(self, reference: BoxReference) -> tuple[Placement, Placement]:
        """The two places for a box reference."""
        angles = reference.angles()
        heading = (*angles[:3], 0.0, 0.0, 0.0)  # the legs turn with the heading only
        origin = (
            reference.position.tolist(),
            reference.velocity.tolist(),
            reference.acceleration.tolist(),
        )
        places = []
        for point, leg in zip(self._points, self._legs, strict=True):
            contact = turning_point(angles, point)
            rising = turning_point(heading, leg)
            places.append(
                Placement(
                    *(
                        vector((o[0] + c[0] + r[0], o[1] + c[1] + r[1], o[2] + c[2] + r[2]))
                        for o, c, r in zip(origin, contact, rising, strict=True)
                    )
                )
            )
        return places[0], places[1]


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
        position = gains.box_position
        self._kp, self._kv, self._ki = (
            (float(g[0]), float(g[1])) for g in (position.kp, position.kv, position.ki)
        )
        # Anti-windup: the integral's force never exceeds its limit on any axis.
        self._integral_limit = tuple(
            position.integral_limit_n / ki if ki > 0 else 0.0 for ki in self._ki
        )
        self._yaw_gains = gains.box_yaw
        self._stiffness = pull_stiffness_n_m
        self._mass = box_mass_kg
        self._integral = (0.0, 0.0)

    def reset(self) -> None:
        """Forget the integral (a new action)."""
        self._integral = (0.0, 0.0)

    def correct(self, dt_s: float, desired: BoxReference, box: BoxState) -> BoxReference:
        """The corrected reference to place the quads around (horizontal: the floor holds the
        box's height)."""
        wanted, rate = desired.position.tolist(), desired.velocity.tolist()
        measured, measured_rate = box.position.tolist(), box.velocity.tolist()
        feedforward = desired.acceleration.tolist()
        integral, shift = [], []
        for axis in (0, 1):
            error = wanted[axis] - measured[axis]
            limit = self._integral_limit[axis]
            summed = min(max(self._integral[axis] + error * dt_s, -limit), limit)
            integral.append(summed)
            force = (
                self._kp[axis] * error
                + self._kv[axis] * (rate[axis] - measured_rate[axis])
                + self._ki[axis] * summed
                + self._mass * feedforward[axis]
            )
            shift.append(force / self._stiffness)
        self._integral = (integral[0], integral[1])
        norm = math.hypot(shift[0], shift[1])
        scale = MAX_SHIFT_M / norm if norm > MAX_SHIFT_M else 1.0
        y = self._yaw_gains
        yaw_error = math.remainder(desired.yaw_rad - box.yaw_rad, 2 * math.pi)
        turn = y.kp * yaw_error + y.kv * (desired.yaw_rate_rad_s - box.yaw_rate_rad_s)
        turn = max(-MAX_YAW_CORRECTION_RAD, min(MAX_YAW_CORRECTION_RAD, turn))
        angles = desired.angles()
        return BoxReference.of_floats(
            (wanted[0] + shift[0] * scale, wanted[1] + shift[1] * scale, wanted[2]),
            rate,
            feedforward,
            (angles[0] + turn, *angles[1:]),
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
            a, f = acceleration.tolist(), force.tolist()
            acceleration = vector(
                [a[k] - feedforward_share * f[k] / mass for k in range(3)]  # a −= share F / m
            )
        result[name] = Setpoint(place.position, place.velocity, acceleration, yaw_rad)
    return result
