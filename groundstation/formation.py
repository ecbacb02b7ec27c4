"""Free-catenary formation: lowest point, yaw and span of the cable → both quadrotors.

The prior work's 5-DoF parametrisation of a catenary robot flying free: the cable's lowest
point c (world, m), the yaw ψ of the vertical plane holding the cable (rad; ê = [cos ψ, sin ψ, 0]
points from cf1 to cf2) and the horizontal span s between the quads (m). With both quads at the
same height the sag Δz (height of the quads above c) depends on s only, and

    x_1,2 = c ∓ (s/2) ê + Δz e3
    ẋ_1,2 = ċ ∓ (ṡ/2) ê ∓ (s/2) ψ̇ n̂ + Δż e3
    ẍ_1,2 = c̈ ∓ (s̈/2) ê ∓ ṡ ψ̇ n̂ ∓ (s/2)(ψ̈ n̂ - ψ̇² ê) + Δz̈ e3,      n̂ = [-sin ψ, cos ψ, 0].

For equal heights the catenary gives closed forms in u = s / (2a), the root of sinh(u)/u = L/s:
Δz = (L/2) tanh(u/2), a = s / (2u); the span derivatives of Δz follow from implicit
differentiation of that root, so no nested root finding is needed at 120 Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from groundstation.catenary import solve_sinhc
from groundstation.constants import GRAVITY_M_S2
from groundstation.types import vector

DEFAULT_MAX_SPAN_RATIO = 0.95
"""Largest span commanded, as a fraction of the cable length: near-taut cables are stiff."""


@dataclass(frozen=True, slots=True)
class SagProfile:
    """Sag of an equal-height catenary and its span derivatives at one span.

    Attributes:
        span_m: horizontal span s (m).
        parameter_m: catenary parameter a (m).
        sag_m: Δz, height of the ends above the lowest point (m).
        dsag_dspan: dΔz/ds (dimensionless, negative).
        d2sag_dspan2: d²Δz/ds² (1/m).
    """

    span_m: float
    parameter_m: float
    sag_m: float
    dsag_dspan: float
    d2sag_dspan2: float


def _g_prime(u: float) -> float:
    """d/du (sinh u / u) = (u cosh u - sinh u) / u², with a series near 0."""
    if u < 1e-2:
        return u / 3.0 + u**3 / 30.0 + u**5 / 840.0
    return (u * math.cosh(u) - math.sinh(u)) / (u * u)


def _g_second(u: float) -> float:
    """d²/du² (sinh u / u) = (u² sinh u - 2(u cosh u - sinh u)) / u³, with a series near 0."""
    if u < 1e-2:
        return 1.0 / 3.0 + u**2 / 10.0 + u**4 / 168.0
    return (u * u * math.sinh(u) - 2.0 * (u * math.cosh(u) - math.sinh(u))) / u**3


def sag_profile(span_m: float, length_m: float) -> SagProfile:
    """Sag and its first two span derivatives for ends at equal heights.

    Raises:
        ValueError: unless 0 < span < length.
    """
    if not 0.0 < span_m < length_m:
        raise ValueError(f"span must be in (0, {length_m:g}) m, got {span_m:g} m")
    u = solve_sinhc(length_m / span_m)
    half_sech2 = 1.0 / math.cosh(u / 2.0) ** 2
    # sinh(u)/u = L/s  ⇒  g'(u) du/ds = -L/s².
    du = -length_m / (span_m**2 * _g_prime(u))
    d2u = 2.0 * length_m / (span_m**3 * _g_prime(u)) + length_m * _g_second(u) * du / (
        span_m**2 * _g_prime(u) ** 2
    )
    quarter = length_m / 4.0
    return SagProfile(
        span_m=span_m,
        parameter_m=span_m / (2.0 * u),
        sag_m=length_m / 2.0 * math.tanh(u / 2.0),
        dsag_dspan=quarter * half_sech2 * du,
        d2sag_dspan2=quarter * half_sech2 * (d2u - math.tanh(u / 2.0) * du * du),
    )


def span_for_sag(sag_m: float, length_m: float) -> float:
    """Span that makes an equal-height cable sag by ``sag_m`` (closed form).

    Raises:
        ValueError: unless 0 < sag < length / 2.
    """
    if not 0.0 < sag_m < length_m / 2.0:
        raise ValueError(f"sag must be in (0, {length_m / 2.0:g}) m, got {sag_m:g} m")
    u = 2.0 * math.atanh(2.0 * sag_m / length_m)
    return length_m * u / math.sinh(u)


def clamp_span(span_m: float, length_m: float, max_ratio: float = DEFAULT_MAX_SPAN_RATIO) -> float:
    """The span limited to (0, max_ratio · length]: never command a taut cable."""
    if not 0.0 < max_ratio < 1.0:
        raise ValueError(f"max span ratio must be in (0, 1), got {max_ratio:g}")
    return float(min(max(span_m, 1e-6 * length_m), max_ratio * length_m))


@dataclass(frozen=True, slots=True)
class FormationReference:
    """Desired free-catenary state and its first two time derivatives.

    Attributes:
        lowest_point: c, world (m); with lowest_point_velocity/acceleration (m/s, m/s²).
        yaw_rad: ψ of the cable plane, with its rate and acceleration.
        span_m: s, with its rate and acceleration.
    """

    lowest_point: np.ndarray
    yaw_rad: float
    span_m: float
    lowest_point_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    lowest_point_acceleration: np.ndarray = field(default_factory=lambda: np.zeros(3))
    yaw_rate_rad_s: float = 0.0
    yaw_acceleration_rad_s2: float = 0.0
    span_rate_m_s: float = 0.0
    span_acceleration_m_s2: float = 0.0


@dataclass(frozen=True, slots=True)
class QuadReference:
    """One quadrotor's desired kinematics and the cable's pull on it (world frame, SI).

    Attributes:
        position: m. velocity: m/s. acceleration: m/s².
        cable_force: force of the cable on the quad (N) — feed-forward for its controller.
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    cable_force: np.ndarray


def formation_targets(
    reference: FormationReference, length_m: float, linear_density_kg_m: float
) -> tuple[QuadReference, QuadReference]:
    """Both quads' kinematics for a free-catenary reference: (cf1 at -s/2 ê, cf2 at +s/2 ê).

    Raises:
        ValueError: unless 0 < span < length.
    """
    quads = formation_target_floats(reference, length_m, linear_density_kg_m)
    cf1, cf2 = (QuadReference(*(vector(v) for v in quad)) for quad in quads)
    return cf1, cf2


Vec3 = tuple[float, float, float]
QuadFloats = tuple[Vec3, Vec3, Vec3, Vec3]
"""A quad's position, velocity, acceleration and cable force, as in :class:`QuadReference`."""


def formation_target_floats(
    reference: FormationReference, length_m: float, linear_density_kg_m: float
) -> tuple[QuadFloats, QuadFloats]:
    """:func:`formation_targets` on plain floats (the tick's path, no small arrays)."""
    sag = sag_profile(reference.span_m, length_m)
    psi, dpsi, ddpsi = (
        reference.yaw_rad,
        reference.yaw_rate_rad_s,
        reference.yaw_acceleration_rad_s2,
    )
    s, ds, dds = reference.span_m, reference.span_rate_m_s, reference.span_acceleration_m_s2
    # ê = (cos ψ, sin ψ, 0) along the cable plane, n̂ = (−sin ψ, cos ψ, 0) across it.
    ex, ey = math.cos(psi), math.sin(psi)
    nx, ny = -ey, ex

    dz = sag.sag_m
    dz_rate = sag.dsag_dspan * ds
    dz_acc = sag.d2sag_dspan2 * ds * ds + sag.dsag_dspan * dds

    # The offset of cf2 from the lowest point's vertical, s/2 ê, and its derivatives.
    half = s / 2.0
    offset = (half * ex, half * ey)
    a, b = ds / 2.0, half * dpsi
    offset_vel = (a * ex + b * nx, a * ey + b * ny)
    a, b, spin = dds / 2.0, ds * dpsi, dpsi * dpsi
    offset_acc = (
        a * ex + b * nx + half * (ddpsi * nx - spin * ex),
        a * ey + b * ny + half * (ddpsi * ny - spin * ey),
    )

    # Equal heights: each end carries half the cable's weight and an inward pull λ g a (§2.6).
    weight = linear_density_kg_m * GRAVITY_M_S2
    inward = weight * sag.parameter_m
    down = -weight * length_m / 2.0

    (cx, cy, cz) = reference.lowest_point.tolist()
    (vx, vy, vz) = reference.lowest_point_velocity.tolist()
    (ax, ay, az) = reference.lowest_point_acceleration.tolist()
    quads = []
    for sign in (-1.0, 1.0):
        quads.append(
            (
                (cx + sign * offset[0], cy + sign * offset[1], cz + dz),
                (vx + sign * offset_vel[0], vy + sign * offset_vel[1], vz + dz_rate),
                (ax + sign * offset_acc[0], ay + sign * offset_acc[1], az + dz_acc),
                (-sign * inward * ex, -sign * inward * ey, down),
            )
        )
    return quads[0], quads[1]
