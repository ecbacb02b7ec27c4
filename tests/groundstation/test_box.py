"""Tests for groundstation.box: geometry, kinematics and the tip-versus-slide test."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from groundstation.box import (
    GRAVITY_M_S2,
    BoxGeometry,
    BoxReference,
    ContactGeometry,
    box_rotation,
    centre_travel_when_tipped_m,
    contact_points,
    force_to_slide_n,
    force_to_tip_n,
    friction_threshold,
    leg_directions,
    max_leg_tension_n,
    net_pull_elevation_rad,
    net_pull_n,
    pivot_point,
    quad_offsets,
    quad_positions,
    quad_target,
    quad_targets,
    tip_or_slide,
    tipping_reference,
)

CUBE = BoxGeometry(width_m=0.155, length_m=0.155, height_m=0.155, mass_kg=0.08)
Z_ROLL_M = 0.12
GAMMA = math.pi / 12

sizes = st.floats(0.05, 1.0)
angles = st.floats(0.0, math.pi / 2)
boxes = st.builds(BoxGeometry, sizes, sizes, sizes, st.floats(0.01, 5.0))


# --- worked numbers -------------------------------------------------------------------------


def test_force_to_tip_worked_numbers() -> None:
    assert force_to_tip_n(CUBE, Z_ROLL_M, GAMMA) == pytest.approx(0.390, abs=1e-3)
    assert force_to_tip_n(CUBE, Z_ROLL_M, 0.0) == pytest.approx(0.507, abs=1e-3)


@pytest.mark.parametrize(
    ("mu", "expected_n"),
    [(0.2, 0.154), (0.3, 0.226), (0.5, 0.358), (0.7, 0.479), (1.0, 0.641)],
)
def test_force_to_slide_worked_numbers(mu: float, expected_n: float) -> None:
    assert force_to_slide_n(CUBE, mu, GAMMA) == pytest.approx(expected_n, abs=1e-3)


def test_friction_threshold_horizontal_pull_is_l_over_2z() -> None:
    expected = CUBE.length_m / (2 * Z_ROLL_M)
    assert expected == pytest.approx(0.646, abs=1e-3)
    assert friction_threshold(CUBE, Z_ROLL_M, 0.0) == pytest.approx(expected, rel=1e-12)


def test_friction_threshold_matches_root_of_force_difference() -> None:
    def gap(mu: float) -> float:
        return force_to_tip_n(CUBE, Z_ROLL_M, GAMMA) - force_to_slide_n(CUBE, mu, GAMMA)

    root = brentq(gap, 0.01, 5.0, xtol=1e-14)
    threshold = friction_threshold(CUBE, Z_ROLL_M, GAMMA)
    assert threshold == pytest.approx(0.55, abs=0.005)
    assert threshold == pytest.approx(root, rel=1e-9)


@pytest.mark.parametrize(
    ("mu", "action"), [(0.2, "drag"), (0.5, "drag"), (0.7, "roll"), (1.0, "roll")]
)
def test_tip_or_slide_actions(mu: float, action: str) -> None:
    result = tip_or_slide(CUBE, mu, Z_ROLL_M, GAMMA)
    assert result.action == action
    assert result.force_to_tip_n == force_to_tip_n(CUBE, Z_ROLL_M, GAMMA)
    assert result.force_to_slide_n == force_to_slide_n(CUBE, mu, GAMMA)


def test_horizontal_pull_at_floor_cannot_tip() -> None:
    assert force_to_tip_n(CUBE, 0.0, 0.0) == math.inf
    assert friction_threshold(CUBE, 0.0, 0.0) == math.inf
    assert tip_or_slide(CUBE, 10.0, 0.0, 0.0).action == "drag"


# --- independent statics checks -------------------------------------------------------------


def _moment_about_pivot(box: BoxGeometry, height_m: float, gamma: float, force_n: float):
    """Total moment about the front-bottom edge of a box resting at the origin, pulled forward."""
    pivot = np.array([box.length_m / 2, 0.0, 0.0])
    com = np.array([0.0, 0.0, box.height_m / 2])
    contact = np.array([-box.length_m / 2, 0.0, height_m])
    pull = force_n * np.array([math.cos(gamma), 0.0, math.sin(gamma)])
    weight = np.array([0.0, 0.0, -box.mass_kg * GRAVITY_M_S2])
    return np.cross(contact - pivot, pull) + np.cross(com - pivot, weight)


@settings(deadline=None)
@given(box=boxes, height_fraction=st.floats(0.05, 1.0), gamma=angles)
def test_force_to_tip_balances_moments_about_pivot(
    box: BoxGeometry, height_fraction: float, gamma: float
) -> None:
    height = height_fraction * box.height_m
    force = force_to_tip_n(box, height, gamma)
    scale = box.mass_kg * GRAVITY_M_S2 * box.length_m
    np.testing.assert_allclose(
        _moment_about_pivot(box, height, gamma, force), 0.0, atol=1e-12 * scale
    )
    # A slightly stronger pull tips the box forward (positive moment about +y).
    assert _moment_about_pivot(box, height, gamma, 1.01 * force)[1] > 0.0


@settings(deadline=None)
@given(box=boxes, mu=st.floats(0.01, 2.0), gamma=angles)
def test_force_to_slide_saturates_coulomb_friction(
    box: BoxGeometry, mu: float, gamma: float
) -> None:
    force = force_to_slide_n(box, mu, gamma)
    normal = box.mass_kg * GRAVITY_M_S2 - force * math.sin(gamma)
    assert normal >= 0.0
    assert force * math.cos(gamma) == pytest.approx(mu * normal, rel=1e-9, abs=1e-12)


@settings(deadline=None)
@given(
    box=boxes,
    height_fraction=st.floats(0.05, 1.0),
    gamma=angles,
    factor=st.one_of(st.floats(0.5, 0.99), st.floats(1.01, 2.0)),
)
def test_threshold_separates_roll_from_drag(
    box: BoxGeometry, height_fraction: float, gamma: float, factor: float
) -> None:
    height = height_fraction * box.height_m
    threshold = friction_threshold(box, height, gamma)
    expected = "roll" if factor > 1.0 else "drag"
    assert tip_or_slide(box, factor * threshold, height, gamma).action == expected


# --- net pull and quad thrust ---------------------------------------------------------------


@settings(deadline=None)
@given(gamma=angles, alpha=st.floats(0.0, 1.5), tension=st.floats(0.0, 5.0))
def test_net_pull_matches_sum_of_legs(gamma: float, alpha: float, tension: float) -> None:
    contact = ContactGeometry(gamma, alpha, 0.1, 0.5)
    total = tension * sum(leg_directions(contact))
    assert net_pull_n(tension, gamma, alpha) == pytest.approx(np.linalg.norm(total), abs=1e-12)
    assert abs(total[1]) < 1e-12
    if tension > 1e-3:
        elevation = math.atan2(total[2], total[0])
        assert net_pull_elevation_rad(gamma, alpha) == pytest.approx(elevation, abs=1e-9)


def test_net_pull_elevation_steepens_with_opening() -> None:
    assert net_pull_elevation_rad(GAMMA, 0.0) == pytest.approx(GAMMA)
    assert net_pull_elevation_rad(GAMMA, 0.6) > GAMMA
    assert net_pull_n(1.0, 0.0, 0.0) == pytest.approx(2.0)
    assert net_pull_n(1.0, 0.0, math.pi / 3) == pytest.approx(1.0)


directions = (
    st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1))
    .map(np.array)
    .filter(lambda v: np.linalg.norm(v) > 0.1)
)


@settings(deadline=None)
@given(direction=directions, mass=st.floats(0.02, 1.0), margin=st.floats(1.0, 3.0))
def test_max_leg_tension_saturates_thrust(
    direction: np.ndarray, mass: float, margin: float
) -> None:
    weight = mass * GRAVITY_M_S2
    f_max = margin * weight
    tension = max_leg_tension_n(mass, f_max, direction)
    unit = direction / np.linalg.norm(direction)
    assert tension >= 0.0

    def thrust(t: float) -> float:
        return float(np.linalg.norm(weight * np.array([0.0, 0.0, 1.0]) + t * unit))

    assert thrust(tension) == pytest.approx(f_max, rel=1e-9)
    assert thrust(tension + 1e-3 * weight) > f_max


def test_max_leg_tension_known_cases() -> None:
    weight = 0.035 * GRAVITY_M_S2
    # Horizontal leg: T² + (mg)² = f².
    assert max_leg_tension_n(0.035, 2 * weight, [1.0, 0.0, 0.0]) == pytest.approx(
        math.sqrt(3) * weight
    )
    # Quad straight above the contact: the cable pulls it down, thrust mg + T, so T = f − mg.
    # Quad straight below: the cable holds it up, thrust |mg − T|, so T = f + mg.
    assert max_leg_tension_n(0.035, 2 * weight, [0.0, 0.0, 1.0]) == pytest.approx(weight)
    assert max_leg_tension_n(0.035, 2 * weight, [0.0, 0.0, -3.0]) == pytest.approx(3 * weight)


@given(direction=directions, fraction=st.floats(0.0, 0.999))
def test_max_leg_tension_zero_below_hover(direction: np.ndarray, fraction: float) -> None:
    assert max_leg_tension_n(0.05, fraction * 0.05 * GRAVITY_M_S2, direction) == 0.0


# --- geometry -------------------------------------------------------------------------------


def test_inertia_matches_point_mass_grid() -> None:
    box = BoxGeometry(0.3, 0.5, 0.2, 2.0)
    n = 40
    axes = [(np.arange(n) + 0.5) / n * s - s / 2 for s in (box.length_m, box.width_m, box.height_m)]
    points = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    dm = box.mass_kg / len(points)
    grid = dm * (np.sum(points**2) * np.eye(3) - points.T @ points)
    np.testing.assert_allclose(box.inertia_kg_m2, grid, rtol=2e-3, atol=1e-12)


@settings(deadline=None)
@given(box=boxes, height_fraction=st.floats(0.0, 1.0))
def test_contact_points_on_rear_edges(box: BoxGeometry, height_fraction: float) -> None:
    height = height_fraction * box.height_m
    p1, p2 = contact_points(box, height)
    for p in (p1, p2):
        assert p[0] == pytest.approx(-box.length_m / 2)
        assert p[2] == pytest.approx(height - box.height_m / 2)
    assert p1[1] == pytest.approx(-box.width_m / 2)
    assert p2[1] == pytest.approx(box.width_m / 2)


@settings(deadline=None)
@given(
    box=boxes,
    gamma=angles,
    alpha=st.floats(0.01, math.pi / 2),
    height_fraction=st.floats(0.0, 1.0),
    leg=st.floats(0.1, 2.0),
)
def test_quad_offsets_leg_length_elevation_and_opening(
    box: BoxGeometry, gamma: float, alpha: float, height_fraction: float, leg: float
) -> None:
    contact = ContactGeometry(gamma, alpha, height_fraction * box.height_m, leg)
    points = contact_points(box, contact.height_m)
    offsets = quad_offsets(box, contact)
    for side, p, r in zip((-1.0, 1.0), points, offsets, strict=True):
        leg_vector = r - p
        horizontal = math.hypot(leg_vector[0], leg_vector[1])
        assert np.linalg.norm(leg_vector) == pytest.approx(leg, rel=1e-12)
        assert math.atan2(leg_vector[2], horizontal) == pytest.approx(gamma, abs=1e-9)
        if horizontal > 1e-6 * leg:
            # Outward: cf1 toward −y, cf2 toward +y, at angle α from +x.
            assert math.atan2(side * leg_vector[1], leg_vector[0]) == pytest.approx(alpha, abs=1e-9)
    # The formation is mirror-symmetric about the box's x–z plane.
    np.testing.assert_allclose(offsets[0] * [1, -1, 1], offsets[1], atol=1e-15)


def test_quad_offsets_worked_example() -> None:
    contact = ContactGeometry(math.pi / 6, 0.0, Z_ROLL_M, 1.0)
    r1, r2 = quad_offsets(CUBE, contact)
    half = CUBE.length_m / 2
    x, z = -half + math.cos(math.pi / 6), Z_ROLL_M - half + 0.5
    np.testing.assert_allclose(r1, [x, -half, z], atol=1e-12)
    np.testing.assert_allclose(r2, [x, half, z], atol=1e-12)


def test_box_rotation_conventions() -> None:
    tip, yaw = 0.4, 1.1
    np.testing.assert_allclose(box_rotation(0.0, tip)[:, 2], [math.sin(tip), 0.0, math.cos(tip)])
    np.testing.assert_allclose(box_rotation(yaw, 0.0)[:, 0], [math.cos(yaw), math.sin(yaw), 0.0])
    rotation = box_rotation(yaw, tip)
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(rotation) == pytest.approx(1.0)


# --- kinematics against finite differences --------------------------------------------------

STEP = 1e-5


def _sinusoid(rng: np.random.Generator, size: int):
    """Random smooth signal s(t) = Σ a sin(ω t + θ) with its first two derivatives."""
    a, w, th = rng.uniform(0.3, 1.5, size), rng.uniform(0.5, 3.0, size), rng.uniform(0, 6, size)
    return (
        lambda t: a * np.sin(w * t + th),
        lambda t: a * w * np.cos(w * t + th),
        lambda t: -a * w**2 * np.sin(w * t + th),
    )


def _random_reference(seed: int):
    rng = np.random.default_rng(seed)
    pos, vel, acc = _sinusoid(rng, 3)
    yaw, yaw_d, yaw_dd = _sinusoid(rng, 1)
    tip, tip_d, tip_dd = _sinusoid(rng, 1)

    def reference(t: float) -> BoxReference:
        return BoxReference(
            pos(t), vel(t), acc(t),
            float(yaw(t)[0]), float(yaw_d(t)[0]), float(yaw_dd(t)[0]),
            float(tip(t)[0]), float(tip_d(t)[0]), float(tip_dd(t)[0]),
        )  # fmt: skip

    return reference, rng.uniform(-1.0, 1.0, 3)


def _central(f, t: float) -> np.ndarray:
    return (f(t + STEP) - f(t - STEP)) / (2 * STEP)


@pytest.mark.parametrize("seed", range(8))
def test_quad_target_derivatives_match_finite_differences(seed: int) -> None:
    reference, offset = _random_reference(seed)
    for t in (0.0, 0.7, 2.3):
        _, velocity, acceleration = quad_target(reference(t), offset)
        fd_velocity = _central(lambda s: quad_target(reference(s), offset)[0], t)
        fd_acceleration = _central(lambda s: quad_target(reference(s), offset)[1], t)
        np.testing.assert_allclose(velocity, fd_velocity, rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(acceleration, fd_acceleration, rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("seed", range(8))
def test_quad_positions_are_quad_targets_positions_to_the_bit(seed: int) -> None:
    # The geofence check samples positions alone; it must see what the derivatives' caller sees.
    reference, _ = _random_reference(seed)
    offsets = np.random.default_rng(seed).uniform(-1.0, 1.0, (2, 3))
    for t in (0.0, 0.7, 2.3):
        for k in range(1, len(offsets) + 1):
            expected = quad_targets(reference(t), offsets[:k])[0]
            assert quad_positions(reference(t), offsets[:k]).tobytes() == expected.tobytes()


def test_quad_target_cross_term_pure_rates() -> None:
    # Stationary origin, constant rates: R̈ b = (Rz''Ry ψ̇² + 2 Rz'Ry' ψ̇φ̇ + Rz Ry'' φ̇²) b.
    # At ψ = φ = 0 with b = e3: Ry'' e3 = −e3, Rz'Ry' e3 = Rz'e1 = e2, Rz''e3 = 0.
    ref = BoxReference(np.zeros(3), yaw_rate_rad_s=2.0, tip_rate_rad_s=3.0)
    position, velocity, acceleration = quad_target(ref, [0.0, 0.0, 1.0])
    np.testing.assert_allclose(position, [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(velocity, [3.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(acceleration, [0.0, 12.0, -9.0], atol=1e-14)


@pytest.mark.parametrize("seed", range(5))
def test_tipping_reference_matches_finite_differences(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    box = BoxGeometry(*rng.uniform(0.1, 0.5, 3), mass_kg=0.1)
    pivot, yaw = rng.uniform(-1.0, 1.0, 3), float(rng.uniform(-3.0, 3.0))
    a, w = float(rng.uniform(0.2, 0.6)), float(rng.uniform(0.5, 3.0))

    def at(t: float) -> BoxReference:
        # φ(t) stays inside [0.1, 1.4] ⊂ [0, π/2].
        tip = 0.75 + a * math.sin(w * t)
        tip_d, tip_dd = a * w * math.cos(w * t), -a * w**2 * math.sin(w * t)
        return tipping_reference(box, pivot, yaw, tip, tip_d, tip_dd)

    for t in (0.0, 0.4, 1.9):
        ref = at(t)
        np.testing.assert_allclose(
            ref.velocity, _central(lambda s: at(s).position, t), rtol=1e-5, atol=1e-7
        )
        np.testing.assert_allclose(
            ref.acceleration, _central(lambda s: at(s).velocity, t), rtol=1e-5, atol=1e-7
        )
        # The front-bottom edge does not move while the box tips about it.
        edge_b = np.array([box.length_m / 2, 0.0, -box.height_m / 2])
        np.testing.assert_allclose(
            ref.position + box_rotation(yaw, ref.tip_rad) @ edge_b, pivot, atol=1e-12
        )
        assert ref.yaw_rad == yaw
        assert ref.yaw_rate_rad_s == 0.0


def test_tipping_reference_end_points() -> None:
    box = BoxGeometry(0.2, 0.3, 0.1, 0.5)
    com, yaw = np.array([1.0, -2.0, box.height_m / 2]), 0.8
    pivot = pivot_point(box, com, yaw)
    np.testing.assert_allclose(
        pivot, com + np.array([0.15 * math.cos(yaw), 0.15 * math.sin(yaw), -0.05])
    )
    resting = tipping_reference(box, pivot, yaw, 0.0, 0.0, 0.0)
    np.testing.assert_allclose(resting.position, com, atol=1e-15)
    np.testing.assert_allclose(resting.velocity, 0.0, atol=1e-15)
    # Lying on its front face: COM at pivot + Rz(ψ)[h/2, 0, l/2].
    fallen = tipping_reference(box, pivot, yaw, math.pi / 2, 0.0, 0.0)
    expected = pivot + box_rotation(yaw, 0.0) @ [box.height_m / 2, 0.0, box.length_m / 2]
    np.testing.assert_allclose(fallen.position, expected, atol=1e-15)


# --- validation -----------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [0.0, -0.1, math.nan, math.inf])
@pytest.mark.parametrize("index", range(4))
def test_box_geometry_rejects_bad_fields(bad: float, index: int) -> None:
    fields = [0.1, 0.2, 0.3, 0.4]
    fields[index] = bad
    with pytest.raises(ValueError):
        BoxGeometry(*fields)


@pytest.mark.parametrize(
    "fields",
    [(-0.1, 0.1, 0.1, 1.0), (1.6, 0.1, 0.1, 1.0), (0.1, -0.1, 0.1, 1.0), (0.1, 0.1, -0.1, 1.0),
     (0.1, 0.1, 0.1, 0.0), (math.nan, 0.1, 0.1, 1.0)],
)  # fmt: skip
def test_contact_geometry_rejects_bad_fields(fields: tuple[float, ...]) -> None:
    with pytest.raises(ValueError):
        ContactGeometry(*fields)


def test_invalid_inputs_raise() -> None:
    with pytest.raises(ValueError):
        contact_points(CUBE, 0.2)
    with pytest.raises(ValueError):
        contact_points(CUBE, -0.01)
    with pytest.raises(ValueError):
        quad_offsets(CUBE, ContactGeometry(0.1, 0.1, 0.2, 1.0))
    with pytest.raises(ValueError):
        BoxReference(np.zeros(2))
    with pytest.raises(ValueError):
        BoxReference(np.zeros(3), tip_rad=math.nan)
    with pytest.raises(ValueError):
        quad_target(BoxReference(np.zeros(3)), [0.0, math.inf, 0.0])
    with pytest.raises(ValueError):
        tipping_reference(CUBE, np.zeros(3), 0.0, -0.1, 0.0, 0.0)
    with pytest.raises(ValueError):
        force_to_tip_n(CUBE, 0.2, GAMMA)
    with pytest.raises(ValueError):
        force_to_slide_n(CUBE, -0.1, GAMMA)
    with pytest.raises(ValueError):
        force_to_slide_n(CUBE, 0.5, 2.0)
    with pytest.raises(ValueError):
        friction_threshold(CUBE, Z_ROLL_M, -0.1)
    with pytest.raises(ValueError):
        net_pull_n(-1.0, GAMMA, 0.1)
    with pytest.raises(ValueError):
        max_leg_tension_n(0.05, 1.0, [0.0, 0.0, 0.0])
    with pytest.raises(ValueError):
        max_leg_tension_n(0.0, 1.0, [1.0, 0.0, 0.0])


def test_reference_arrays_are_read_only_copies() -> None:
    source = np.array([1.0, 2.0, 3.0])
    ref = BoxReference(source)
    source[0] = 9.0
    assert ref.position[0] == 1.0
    with pytest.raises(ValueError):
        ref.position[0] = 5.0


def test_centre_travel_when_tipped_follows_the_pivot_rotation() -> None:
    box = BoxGeometry(width_m=0.2, length_m=0.3, height_m=0.1, mass_kg=0.1)
    assert centre_travel_when_tipped_m(box, 0.0) == 0.0
    # A quarter turn about the front edge: the centre goes from l/2 behind it to h/2 ahead.
    assert centre_travel_when_tipped_m(box, math.pi / 2) == pytest.approx(0.15 + 0.05)
    # Against the rotated corner-to-centre vector, at any angle.
    for tip in np.linspace(0.0, math.pi / 2, 7):
        start = np.array([-0.15, 0.05])
        c, s = math.cos(tip), math.sin(tip)
        turned = np.array([c * start[0] + s * start[1], -s * start[0] + c * start[1]])
        assert centre_travel_when_tipped_m(box, tip) == pytest.approx(turned[0] - start[0])
