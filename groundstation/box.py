"""Box layer: geometry, cable contact and rigid-body kinematics of the manipulated cuboid.

This layer answers three questions for the mission planner, following "Non-Prehensile
Manipulation of Cuboid Objects Using a Catenary Robot" (§III–IV):

* where the cable touches the box and where each quadrotor must sit relative to it
  (formation offsets, paper eq. 8);
* where each quadrotor must be, how fast it must move and how it must accelerate so that the
  box follows a desired motion (paper eq. 9–11), including the motion of a box tipping over its
  front-bottom edge;
* whether, quasi-statically, a pull through the cable will tip (roll) the box or slide (drag) it.

Everything here is a pure function of its arguments: no I/O, no state.

Conventions:
    * World frame: right-handed, z up. SI units throughout (m, s, kg, N), angles in radians.
    * Box frame {b}: origin at the box's centre of mass, x toward the front face (the direction
      of motion), y to the left, z up. The box measures width ``w`` along y, length ``l`` along
      x and height ``h`` along z.
    * Box attitude: ``R = Rz(yaw) · Ry(tip)``. The tip angle φ ≥ 0 rotates the box about its y
      axis so that it tips forward over the front-bottom edge (x = +l/2, z = −h/2 in {b}); hence
      ``Ry(φ) e3 = [sin φ, 0, cos φ]``.
    * Quadrotor ``cf1`` holds the cable leg on the box's −y side, ``cf2`` the one on the +y side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from groundstation.constants import GRAVITY_M_S2
from groundstation.types import Vector3, is_frozen_vector

FloatArray = NDArray[np.float64]


class PathSample(Protocol):
    """What a box reference needs of a path sample (see groundstation.trajectories)."""

    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    yaw_rad: float
    yaw_rate_rad_s: float
    yaw_acceleration_rad_s2: float


_HALF_PI = 0.5 * math.pi


def _checked(name: str, value: float, low: float, high: float, *, low_open: bool = False) -> float:
    """Return ``value`` as a float after checking it is finite and inside [low, high].

    Raises:
        ValueError: if ``value`` is not finite or lies outside the interval (``low`` excluded
            when ``low_open``).
    """
    number = float(value)
    below = number <= low if low_open else number < low
    if not math.isfinite(number) or below or number > high:
        bracket = "(" if low_open else "["
        raise ValueError(f"{name} must be finite and in {bracket}{low}, {high}], got {value!r}")
    return number


def _vector3(name: str, value: ArrayLike) -> FloatArray:
    """Return a read-only float copy of a finite 3-vector.

    Raises:
        ValueError: if ``value`` is not of shape (3,) or has a non-finite entry.
    """
    if is_frozen_vector(value, 3):  # already read-only: only its finiteness to check
        x, y, z = value.tolist()  # type: ignore[union-attr]
        if math.isfinite(x) and math.isfinite(y) and math.isfinite(z):
            return value  # type: ignore[return-value]
    vector = np.array(value, dtype=float)
    if vector.shape != (3,) or not np.all(np.isfinite(vector)):
        raise ValueError(f"{name} must be a finite 3-vector, got {value!r}")
    vector.setflags(write=False)
    return vector


def _rot_z(angle_rad: float) -> FloatArray:
    """Rotation matrix about z by ``angle_rad``."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot_y(angle_rad: float) -> FloatArray:
    """Rotation matrix about y by ``angle_rad``."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


@dataclass(frozen=True, slots=True)
class BoxGeometry:
    """A homogeneous cuboid.

    Attributes:
        width_m: Extent along the box's y axis [m].
        length_m: Extent along the box's x axis, the direction of motion [m].
        height_m: Extent along the box's z axis [m].
        mass_kg: Mass [kg].

    Raises:
        ValueError: if any field is not finite and strictly positive.
    """

    width_m: float
    length_m: float
    height_m: float
    mass_kg: float

    def __post_init__(self) -> None:
        for name in ("width_m", "length_m", "height_m", "mass_kg"):
            checked = _checked(name, getattr(self, name), 0.0, math.inf, low_open=True)
            object.__setattr__(self, name, checked)

    @property
    def inertia_kg_m2(self) -> FloatArray:
        """Inertia tensor about the centre of mass, expressed in {b} [kg·m²]."""
        w2, l2, h2 = self.width_m**2, self.length_m**2, self.height_m**2
        return (self.mass_kg / 12.0) * np.diag([w2 + h2, l2 + h2, l2 + w2])


@dataclass(frozen=True, slots=True)
class ContactGeometry:
    """Where the cable touches the box and how its two legs leave it.

    Attributes:
        gamma_rad: Elevation of each cable leg above the box's x–y plane at the contact,
            in [0, π/2] [rad].
        alpha_rad: Top-view angle between the box's +x axis and each leg, opening outward
            (cf1 toward −y, cf2 toward +y), in [0, π/2] [rad].
        height_m: Contact height above the box's bottom face [m]; the paper drags low and rolls
            at z_roll = 0.12 m on a 0.155 m box. Checked against the box in
            :func:`contact_points`.
        leg_length_m: Cable length ℓ_i from the contact to the quadrotor [m].

    Raises:
        ValueError: on non-finite or out-of-range fields.
    """

    gamma_rad: float
    alpha_rad: float
    height_m: float
    leg_length_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "gamma_rad", _checked("gamma_rad", self.gamma_rad, 0.0, _HALF_PI))
        object.__setattr__(self, "alpha_rad", _checked("alpha_rad", self.alpha_rad, 0.0, _HALF_PI))
        object.__setattr__(self, "height_m", _checked("height_m", self.height_m, 0.0, math.inf))
        leg = _checked("leg_length_m", self.leg_length_m, 0.0, math.inf, low_open=True)
        object.__setattr__(self, "leg_length_m", leg)


def contact_points(box: BoxGeometry, height_m: float) -> tuple[FloatArray, FloatArray]:
    """Cable contact points on the rear vertical edges of the box (paper, ᵇp_i).

    Args:
        box: The box.
        height_m: Contact height above the box's bottom face, in [0, h] [m].

    Returns:
        ``(p1, p2)`` in {b} [m]: ``p1`` on the −y rear edge (cf1), ``p2`` on the +y rear edge
        (cf2).

    Raises:
        ValueError: if ``height_m`` is not finite or outside [0, h].
    """
    z = _checked("height_m", height_m, 0.0, box.height_m) - 0.5 * box.height_m
    x, y = -0.5 * box.length_m, 0.5 * box.width_m
    return np.array([x, -y, z]), np.array([x, y, z])


def leg_directions(contact: ContactGeometry) -> tuple[FloatArray, FloatArray]:
    """Unit vectors in {b} from each contact point toward its quadrotor.

    Each leg rises at elevation γ and opens outward by α in top view:
    ``d_i = Rot(z, ∓α) [cos γ, 0, sin γ]``, with −α for cf1 and +α for cf2.

    Args:
        contact: The contact geometry.

    Returns:
        ``(d1, d2)``: unit 3-vectors in {b} for cf1 and cf2.
    """
    rise = np.array([math.cos(contact.gamma_rad), 0.0, math.sin(contact.gamma_rad)])
    return _rot_z(-contact.alpha_rad) @ rise, _rot_z(contact.alpha_rad) @ rise


def quad_offsets(box: BoxGeometry, contact: ContactGeometry) -> tuple[FloatArray, FloatArray]:
    """Formation offsets of the two quadrotors from the box's centre of mass (paper eq. 8).

    ``r_i = p_i + ℓ_i Rot(z, ∓α) d(γ)`` with ``d(γ) = [cos γ, 0, sin γ]``.

    Note:
        The paper writes the leg direction as ``Rot(x, γ) e1``, which equals ``e1`` for every γ
        and would make γ inert (the legs would always be horizontal). We read γ as the leg's
        elevation above the horizontal, ``Rot(y, −γ) e1 = [cos γ, 0, sin γ]``, which is what
        the paper's text describes.

    Args:
        box: The box.
        contact: The contact geometry; its height must lie in [0, h].

    Returns:
        ``(r1, r2)`` in {b} [m] for cf1 (−y side) and cf2 (+y side).

    Raises:
        ValueError: if the contact height is outside [0, h].
    """
    p1, p2 = contact_points(box, contact.height_m)
    d1, d2 = leg_directions(contact)
    return p1 + contact.leg_length_m * d1, p2 + contact.leg_length_m * d2


@dataclass(frozen=True, slots=True, eq=False)
class BoxReference:
    """Desired motion of the box at one instant.

    Vectors are stored as read-only float arrays of shape (3,).

    Attributes:
        position: Centre of mass in the world frame [m].
        velocity: Centre-of-mass velocity in the world frame [m/s].
        acceleration: Centre-of-mass acceleration in the world frame [m/s²].
        yaw_rad: Heading ψ of the box's x axis about world z [rad].
        yaw_rate_rad_s: ψ̇ [rad/s].
        yaw_acceleration_rad_s2: ψ̈ [rad/s²].
        tip_rad: Forward tip φ about the box's y axis [rad].
        tip_rate_rad_s: φ̇ [rad/s].
        tip_acceleration_rad_s2: φ̈ [rad/s²].

    Raises:
        ValueError: on a vector that is not a finite 3-vector or a non-finite angle or rate.
    """

    position: FloatArray
    velocity: FloatArray = field(default_factory=lambda: np.zeros(3))
    acceleration: FloatArray = field(default_factory=lambda: np.zeros(3))
    yaw_rad: float = 0.0
    yaw_rate_rad_s: float = 0.0
    yaw_acceleration_rad_s2: float = 0.0
    tip_rad: float = 0.0
    tip_rate_rad_s: float = 0.0
    tip_acceleration_rad_s2: float = 0.0

    def __post_init__(self) -> None:
        for name in _VECTOR_FIELDS:
            object.__setattr__(self, name, _vector3(name, getattr(self, name)))
        for name in _ANGLE_FIELDS:
            object.__setattr__(self, name, _checked(name, getattr(self, name), -math.inf, math.inf))

    @classmethod
    def of_floats(
        cls, position: Vector3, velocity: Vector3, acceleration: Vector3, angles: BoxAngles
    ) -> BoxReference:
        """A reference from plain floats, as the tick's math makes them: one finiteness check
        for all fifteen instead of the constructor's per-field validation.

        Raises:
            ValueError: if any of them is not finite.
        """
        values = (*position, *velocity, *acceleration, *angles)
        if not math.isfinite(sum(values)):
            raise ValueError(f"a box reference must be finite, got {values!r}")
        reference = object.__new__(cls)
        for name, vector in zip(_VECTOR_FIELDS, (position, velocity, acceleration), strict=True):
            array = np.array(vector)
            array.setflags(write=False)
            object.__setattr__(reference, name, array)
        for name, angle in zip(_ANGLE_FIELDS, angles, strict=True):
            object.__setattr__(reference, name, float(angle))
        return reference

    def angles(self) -> BoxAngles:
        """ψ, ψ̇, ψ̈, φ, φ̇, φ̈."""
        return (
            self.yaw_rad,
            self.yaw_rate_rad_s,
            self.yaw_acceleration_rad_s2,
            self.tip_rad,
            self.tip_rate_rad_s,
            self.tip_acceleration_rad_s2,
        )


_VECTOR_FIELDS = ("position", "velocity", "acceleration")
_ANGLE_FIELDS = (
    "yaw_rad",
    "yaw_rate_rad_s",
    "yaw_acceleration_rad_s2",
    "tip_rad",
    "tip_rate_rad_s",
    "tip_acceleration_rad_s2",
)


def reference_along(sample: PathSample) -> BoxReference:
    """The reference of a box sliding along a path (no tip), from one sample of that path."""
    return BoxReference(
        sample.position,
        sample.velocity,
        sample.acceleration,
        sample.yaw_rad,
        sample.yaw_rate_rad_s,
        sample.yaw_acceleration_rad_s2,
    )


def box_rotation(yaw_rad: float, tip_rad: float) -> FloatArray:
    """Box attitude ``R = Rz(yaw) · Ry(tip)``, mapping {b} vectors to the world frame."""
    return _rot_z(yaw_rad) @ _rot_y(tip_rad)


def quad_target(
    reference: BoxReference, offset_b: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """World trajectory of a point rigidly attached to the box (paper eq. 9–11).

    ``r = r_b + R b_r``, ``ṙ = ṙ_b + Ṙ b_r``, ``r̈ = r̈_b + R̈ b_r`` with the exact derivatives of
    ``R = Rz(ψ) Ry(φ)``.

    Args:
        reference: Motion of the box frame's origin and attitude.
        offset_b: The point in {b}, e.g. a quadrotor offset from :func:`quad_offsets` [m].

    Returns:
        ``(position, velocity, acceleration)`` of the point in the world frame
        [m, m/s, m/s²].

    Raises:
        ValueError: if ``offset_b`` is not a finite 3-vector.
    """
    offset = _vector3("offset_b", offset_b)
    positions, velocities, accelerations = quad_targets(reference, offset[None, :])
    return positions[0], velocities[0], accelerations[0]


def quad_targets(
    reference: BoxReference, offsets_b: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`quad_target` for several points at once: offsets (k, 3) → three (k, 3) arrays."""
    angles = reference.angles()
    origin = (reference.position, reference.velocity, reference.acceleration)
    motions = [turning_point(angles, offset) for offset in np.asarray(offsets_b).tolist()]
    return tuple(  # type: ignore[return-value]
        base + np.array([motion[k] for motion in motions]) for k, base in enumerate(origin)
    )


BoxAngles = tuple[float, float, float, float, float, float]
"""ψ, ψ̇, ψ̈, φ, φ̇, φ̈ of a box reference (rad, rad/s, rad/s²)."""


def turning_point(angles: BoxAngles, offset_b: Vector3) -> tuple[Vector3, Vector3, Vector3]:
    """The rotation's part of eq. 9–11: ``R b``, ``Ṙ b`` and ``R̈ b`` for a point ``b`` of {b}
    and ``R = Rz(ψ) Ry(φ)``, in plain floats (the tick's hot path: numpy's 3×3 products cost
    more in overhead than this whole function).

    With ``q = Ry(φ) b``: ``∂q/∂φ = (q_z, 0, −q_x)``, ``∂²q/∂φ² = −(q_x, 0, q_z)``; and for any
    ``w = Rz(ψ) u``: ``∂w/∂ψ = (−w_y, w_x, 0)``, ``∂²w/∂ψ² = −(w_x, w_y, 0)``. Then
    ``Ṙ b = ψ̇ ∂ψ(Rz q) + φ̇ Rz q_φ`` and
    ``R̈ b = ψ̇² ∂ψψ(Rz q) + ψ̈ ∂ψ(Rz q) + 2 ψ̇ φ̇ ∂ψ(Rz q_φ) + φ̇² Rz q_φφ + φ̈ Rz q_φ``.
    """
    yaw, yaw_rate, yaw_acc, tip, tip_rate, tip_acc = angles
    bx, by, bz = offset_b
    cos_tip, sin_tip = math.cos(tip), math.sin(tip)
    qx, qz = cos_tip * bx + sin_tip * bz, -sin_tip * bx + cos_tip * bz
    cos_yaw, sin_yaw = math.cos(yaw), math.sin(yaw)
    wx, wy = cos_yaw * qx - sin_yaw * by, sin_yaw * qx + cos_yaw * by  # Rz q (z: q_z)
    dx, dy, dz = cos_yaw * qz, sin_yaw * qz, -qx  # Rz ∂q/∂φ
    yaw_rate_sq, tip_rate_sq, cross = (
        yaw_rate * yaw_rate,
        tip_rate * tip_rate,
        2.0 * yaw_rate * tip_rate,
    )
    position = (wx, wy, qz)
    velocity = (tip_rate * dx - yaw_rate * wy, yaw_rate * wx + tip_rate * dy, tip_rate * dz)
    acceleration = (
        -yaw_rate_sq * wx - yaw_acc * wy - cross * dy - tip_rate_sq * cos_yaw * qx + tip_acc * dx,
        -yaw_rate_sq * wy + yaw_acc * wx + cross * dx - tip_rate_sq * sin_yaw * qx + tip_acc * dy,
        -tip_rate_sq * qz + tip_acc * dz,
    )
    return position, velocity, acceleration


def quad_positions(reference: BoxReference, offsets_b: FloatArray) -> FloatArray:
    """The positions of :func:`quad_targets` alone, the same numbers: offsets (k, 3) → (k, 3).

    For checks that sample a whole plan (the mission's geofence).
    """
    turned = [turning_point(reference.angles(), offset)[0] for offset in offsets_b.tolist()]
    return reference.position + np.array(turned)


def pivot_point(box: BoxGeometry, position_com: ArrayLike, yaw_rad: float) -> FloatArray:
    """World position of the midpoint of the front-bottom edge of a box resting flat.

    Args:
        box: The box.
        position_com: Centre of mass in the world frame [m].
        yaw_rad: Box heading [rad].

    Returns:
        The pivot point in the world frame [m].
    """
    edge_b = np.array([0.5 * box.length_m, 0.0, -0.5 * box.height_m])
    return _vector3("position_com", position_com) + _rot_z(yaw_rad) @ edge_b


def centre_travel_when_tipped_m(box: BoxGeometry, tip_rad: float) -> float:
    """How far forward the centre of mass moves when the box tips by ``tip_rad`` about its
    front-bottom edge without slipping (m, horizontal, along the heading).

    The centre sits at ``[−l/2, h/2]`` from the pivot in the vertical plane of the heading;
    rotated by φ it is at ``[−l/2 cos φ + h/2 sin φ, …]``, hence l/2 (1 − cos φ) + h/2 sin φ.
    A box that moves further than this has slid on the floor.
    """
    half_l, half_h = 0.5 * box.length_m, 0.5 * box.height_m
    return half_l * (1.0 - math.cos(tip_rad)) + half_h * math.sin(tip_rad)


def tipping_reference(
    box: BoxGeometry,
    pivot_world: ArrayLike,
    yaw_rad: float,
    tip_rad: float,
    tip_rate_rad_s: float,
    tip_acceleration_rad_s2: float,
) -> BoxReference:
    """Reference for a box rotating about its fixed front-bottom pivot edge at constant yaw.

    The centre of mass is the point ``[−l/2, 0, h/2]`` of a frame anchored at the pivot with
    attitude ``Rz(ψ)Ry(φ)``, so its velocity and acceleration follow from eq. 9–11 with a
    motionless origin.

    Args:
        box: The box.
        pivot_world: Midpoint of the front-bottom edge in the world frame [m].
        yaw_rad: Constant heading ψ [rad].
        tip_rad: Tip φ in [0, π/2] [rad].
        tip_rate_rad_s: φ̇ [rad/s].
        tip_acceleration_rad_s2: φ̈ [rad/s²].

    Returns:
        The box reference at its centre of mass, with zero yaw rate and yaw acceleration.

    Raises:
        ValueError: on a non-finite input or a tip outside [0, π/2].
    """
    pivot_frame = BoxReference(
        position=pivot_world,
        yaw_rad=yaw_rad,
        tip_rad=_checked("tip_rad", tip_rad, 0.0, _HALF_PI),
        tip_rate_rad_s=tip_rate_rad_s,
        tip_acceleration_rad_s2=tip_acceleration_rad_s2,
    )
    com_from_pivot_b = np.array([-0.5 * box.length_m, 0.0, 0.5 * box.height_m])
    position, velocity, acceleration = quad_target(pivot_frame, com_from_pivot_b)
    return BoxReference(
        position=position,
        velocity=velocity,
        acceleration=acceleration,
        yaw_rad=pivot_frame.yaw_rad,
        tip_rad=pivot_frame.tip_rad,
        tip_rate_rad_s=pivot_frame.tip_rate_rad_s,
        tip_acceleration_rad_s2=pivot_frame.tip_acceleration_rad_s2,
    )


def force_to_tip_n(box: BoxGeometry, contact_height_m: float, gamma_rad: float) -> float:
    """Cable force on the rear face that starts tipping the box over its front-bottom edge.

    Moment balance about the pivot: the pull F at height z, tilted up by γ, acts at lever arms
    (z, l) for its horizontal and vertical parts; the weight acts at l/2. Hence
    ``F (z cos γ + l sin γ) = m g l / 2``.

    Args:
        box: The box, resting flat.
        contact_height_m: Contact height z above the floor, in [0, h] [m].
        gamma_rad: Elevation γ of the pull above the horizontal, in [0, π/2] [rad].

    Returns:
        The tipping force [N]; ``math.inf`` for a horizontal pull at floor level.

    Raises:
        ValueError: on out-of-range inputs.
    """
    z = _checked("contact_height_m", contact_height_m, 0.0, box.height_m)
    gamma = _checked("gamma_rad", gamma_rad, 0.0, _HALF_PI)
    arm_m = z * math.cos(gamma) + box.length_m * math.sin(gamma)
    if arm_m == 0.0:
        return math.inf
    return box.mass_kg * GRAVITY_M_S2 * box.length_m / (2.0 * arm_m)


def force_to_slide_n(box: BoxGeometry, friction: float, gamma_rad: float) -> float:
    """Cable force that starts the box sliding under Coulomb friction.

    ``F cos γ = μ (m g − F sin γ)``, i.e. ``F = μ m g / (cos γ + μ sin γ)``.

    Args:
        box: The box.
        friction: Box–floor friction coefficient μ ≥ 0.
        gamma_rad: Elevation γ of the pull above the horizontal, in [0, π/2] [rad].

    Returns:
        The sliding force [N].

    Raises:
        ValueError: on out-of-range inputs.
    """
    mu = _checked("friction", friction, 0.0, math.inf)
    gamma = _checked("gamma_rad", gamma_rad, 0.0, _HALF_PI)
    return mu * box.mass_kg * GRAVITY_M_S2 / (math.cos(gamma) + mu * math.sin(gamma))


def net_pull_elevation_rad(gamma_rad: float, alpha_rad: float) -> float:
    """Elevation of the sum of the two leg pulls ``[cos γ cos α, ±cos γ sin α, sin γ]`` [rad].

    The lateral parts cancel, leaving ``atan2(sin γ, cos γ cos α)``.
    """
    gamma = _checked("gamma_rad", gamma_rad, 0.0, _HALF_PI)
    alpha = _checked("alpha_rad", alpha_rad, 0.0, _HALF_PI)
    return math.atan2(math.sin(gamma), math.cos(gamma) * math.cos(alpha))


def net_pull_n(leg_tension_n: float, gamma_rad: float, alpha_rad: float) -> float:
    """Magnitude of the summed pull of both legs, each at tension T [N].

    ``|F| = 2 T sqrt(cos²γ cos²α + sin²γ)``.
    """
    tension = _checked("leg_tension_n", leg_tension_n, 0.0, math.inf)
    gamma = _checked("gamma_rad", gamma_rad, 0.0, _HALF_PI)
    alpha = _checked("alpha_rad", alpha_rad, 0.0, _HALF_PI)
    return 2.0 * tension * math.hypot(math.cos(gamma) * math.cos(alpha), math.sin(gamma))


def max_leg_tension_n(mass_kg: float, max_thrust_n: float, leg_direction: ArrayLike) -> float:
    """Largest cable tension a quadrotor can hold while hovering in place.

    The quad must cancel its weight and the cable's pull ``−T d``, so its thrust is
    ``m g e3 + T d``. Solving ``|m g e3 + T d| = f_max`` for the non-negative root gives
    ``T = −m g d_z + sqrt((m g d_z)² − (m g)² + f_max²)``.

    Args:
        mass_kg: Quadrotor mass [kg].
        max_thrust_n: Maximum collective thrust [N].
        leg_direction: Direction from the contact toward the quad, world frame; normalised here.

    Returns:
        The tension T ≥ 0 [N]; 0 if the quad cannot even hover (f_max < m g).

    Raises:
        ValueError: on a non-positive mass, negative thrust or a zero/non-finite direction.
    """
    weight = GRAVITY_M_S2 * _checked("mass_kg", mass_kg, 0.0, math.inf, low_open=True)
    f_max = _checked("max_thrust_n", max_thrust_n, 0.0, math.inf)
    direction = _vector3("leg_direction", leg_direction)
    norm = float(np.linalg.norm(direction))
    if norm == 0.0:
        raise ValueError("leg_direction must be non-zero")
    if f_max < weight:
        return 0.0
    d_z = float(direction[2]) / norm
    # max() absorbs rounding when f_max == m g, where the exact root is 0.
    return max(0.0, -weight * d_z + math.sqrt((weight * d_z) ** 2 - weight**2 + f_max**2))


@dataclass(frozen=True, slots=True)
class TipSlide:
    """Outcome of the quasi-static tip-versus-slide test.

    Attributes:
        force_to_tip_n: Pull that starts tipping the box [N].
        force_to_slide_n: Pull that starts sliding the box [N].
        action: ``"roll"`` if the box tips before it slides, else ``"drag"``.
    """

    force_to_tip_n: float
    force_to_slide_n: float
    action: Literal["roll", "drag"]


def tip_or_slide(
    box: BoxGeometry, friction: float, contact_height_m: float, gamma_rad: float
) -> TipSlide:
    """Decide whether a pull at height z and elevation γ rolls or drags the box.

    Args:
        box: The box, resting flat.
        friction: Box–floor friction coefficient μ ≥ 0.
        contact_height_m: Contact height above the floor, in [0, h] [m].
        gamma_rad: Elevation of the pull, in [0, π/2] [rad].

    Returns:
        Both threshold forces and the resulting action.

    Raises:
        ValueError: on out-of-range inputs.
    """
    tip = force_to_tip_n(box, contact_height_m, gamma_rad)
    slide = force_to_slide_n(box, friction, gamma_rad)
    return TipSlide(tip, slide, "roll" if tip < slide else "drag")


def friction_threshold(box: BoxGeometry, contact_height_m: float, gamma_rad: float) -> float:
    """Friction coefficient at which tipping and sliding need the same pull.

    Equating the two forces gives ``μ* = l cos γ / (2 z cos γ + l sin γ)``; the box rolls for
    μ > μ* and drags for μ < μ*.

    Args:
        box: The box, resting flat.
        contact_height_m: Contact height z above the floor, in [0, h] [m].
        gamma_rad: Elevation γ of the pull, in [0, π/2] [rad].

    Returns:
        μ* ≥ 0; ``math.inf`` for a horizontal pull at floor level.

    Raises:
        ValueError: on out-of-range inputs.
    """
    z = _checked("contact_height_m", contact_height_m, 0.0, box.height_m)
    gamma = _checked("gamma_rad", gamma_rad, 0.0, _HALF_PI)
    cos_g, sin_g = math.cos(gamma), math.sin(gamma)
    denominator = 2.0 * z * cos_g + box.length_m * sin_g
    if denominator == 0.0:
        return math.inf
    return box.length_m * cos_g / denominator


def tilt_of(quaternion_xyzw: tuple[float, float, float, float]) -> float:
    """Rotation of a box away from resting flat on any of its faces (rad, 0 at rest).

    The smallest angle between world z and any of the box's body axes (either sign).
    """
    x, y, z, w = quaternion_xyzw
    # World-z components of the body axes: the third row of the rotation matrix.
    row = (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y))
    return math.acos(min(1.0, max(abs(c) for c in row)))
