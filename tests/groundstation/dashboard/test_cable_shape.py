"""Tests for groundstation.cable_shape: the cable the dashboard and the log's scene draw.

A free cable is checked against the catenary worked out here by hand for ends at equal
height (span h, length L: 2a sinh(h / 2a) = L, sag a (cosh(h / 2a) - 1), each end carrying
half the cable's weight vertically), and against :func:`solve_catenary`. A pressed cable is
checked against contact points computed from the box's size and yaw.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from groundstation.box import BoxGeometry, ContactGeometry
from groundstation.cable_shape import CABLE_SAMPLES, free_cable, pressed_cable
from groundstation.catenary import solve_catenary
from groundstation.constants import GRAVITY_M_S2

LENGTH_M = 1.0
DENSITY_KG_M = 0.01
SPAN_M = 0.8
HEIGHT_M = 0.6
FIRST = np.array([0.2, -0.1, HEIGHT_M])
SECOND = FIRST + np.array([SPAN_M * math.cos(0.3), SPAN_M * math.sin(0.3), 0.0])
"""Ends at equal height, the cable plane turned 0.3 rad from the x axis."""


def _parameter(span_m: float, length_m: float) -> float:
    """The catenary parameter a of ends at equal height: 2 a sinh(span / 2a) = length."""
    return brentq(lambda a: 2.0 * a * math.sinh(span_m / (2.0 * a)) - length_m, 1e-3, 1e3)


def test_free_cable_hangs_as_the_hand_worked_catenary() -> None:
    a = _parameter(SPAN_M, LENGTH_M)
    sag = a * (math.cosh(SPAN_M / (2.0 * a)) - 1.0)
    middle = (FIRST + SECOND) / 2.0
    lowest = middle - np.array([0.0, 0.0, sag])

    cable = free_cable(FIRST, SECOND, LENGTH_M, DENSITY_KG_M)

    assert cable.kind == "catenary"
    assert cable.contacts.shape == (0, 3)
    points = cable.points
    assert points.shape[1] == 3 and len(points) > 2
    np.testing.assert_array_equal(points[0], FIRST)
    np.testing.assert_array_equal(points[-1], SECOND)
    # The solver agrees with the hand-worked vertex, and the polyline's lowest sample is at it.
    solution = solve_catenary(FIRST, SECOND, LENGTH_M, DENSITY_KG_M)
    np.testing.assert_allclose(solution.lowest_point, lowest, atol=1e-9)
    low = points[np.argmin(points[:, 2])]
    assert low[2] == pytest.approx(solution.lowest_point[2], abs=1e-3)
    assert low[2] >= lowest[2] - 1e-9, "no point of the cable hangs below its vertex"
    # ... and is the sample nearest the vertex: within half a sample's arc of it.
    half_spacing_m = LENGTH_M / (CABLE_SAMPLES - 1) / 2.0
    assert float(np.linalg.norm(low - solution.lowest_point)) <= half_spacing_m + 1e-9
    # Every point lies in the vertical plane of the ends, on z = z_low + a (cosh(x / a) - 1).
    along = (SECOND - FIRST) / SPAN_M
    across = np.cross(along, [0.0, 0.0, 1.0])
    np.testing.assert_allclose((points - FIRST) @ across, 0.0, atol=1e-9)
    x = (points - middle) @ along
    np.testing.assert_allclose(points[:, 2], lowest[2] + a * (np.cosh(x / a) - 1.0), atol=1e-9)
    # The samples are spread along the whole cable: the polyline is nearly its full length.
    polyline = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
    assert LENGTH_M * 0.99 < polyline <= LENGTH_M + 1e-9


def test_free_cable_tension_is_the_catenary_end_force() -> None:
    a = _parameter(SPAN_M, LENGTH_M)
    weight_n = DENSITY_KG_M * GRAVITY_M_S2 * LENGTH_M
    horizontal_n = DENSITY_KG_M * GRAVITY_M_S2 * a
    by_hand = math.hypot(horizontal_n, weight_n / 2.0)

    cable = free_cable(FIRST, SECOND, LENGTH_M, DENSITY_KG_M)

    solution = solve_catenary(FIRST, SECOND, LENGTH_M, DENSITY_KG_M)
    ends = [float(np.linalg.norm(f)) for f in (solution.force_on_1, solution.force_on_2)]
    assert cable.tension_n == pytest.approx(max(ends), rel=1e-12)
    assert cable.tension_n == pytest.approx(by_hand, rel=1e-9)


def test_a_heavier_cable_pulls_harder_in_proportion() -> None:
    light = free_cable(FIRST, SECOND, LENGTH_M, DENSITY_KG_M)
    heavy = free_cable(FIRST, SECOND, LENGTH_M, 3.0 * DENSITY_KG_M)
    assert heavy.tension_n == pytest.approx(3.0 * light.tension_n, rel=1e-12)
    np.testing.assert_allclose(heavy.points, light.points, atol=1e-12)


def test_uneven_ends_take_the_larger_end_tension() -> None:
    high = SECOND + np.array([0.0, 0.0, 0.3])
    cable = free_cable(FIRST, high, LENGTH_M, DENSITY_KG_M)
    solution = solve_catenary(FIRST, high, LENGTH_M, DENSITY_KG_M)
    lower_end = float(np.linalg.norm(solution.force_on_1))
    upper_end = float(np.linalg.norm(solution.force_on_2))
    assert upper_end > lower_end, "the higher end carries more of the cable"
    assert cable.tension_n == pytest.approx(upper_end, rel=1e-12)
    np.testing.assert_array_equal(cable.points[-1], high)


@pytest.mark.parametrize(
    "offset",
    [
        (1.0, 0.0, 0.0),  # exactly the length (binary fractions: no rounding)
        (0.0, 0.6, 0.8),  # the length up to rounding: |offset| is 1 - 1.1e-16
        (0.0, 0.75, 1.0),  # further than the length
    ],
)
def test_ends_a_cable_length_apart_make_a_taut_straight_cable(
    offset: tuple[float, float, float],
) -> None:
    first = np.array([0.25, -0.5, 0.5])
    second = first + np.array(offset)
    assert float(np.linalg.norm(second - first)) >= LENGTH_M * (1.0 - 1e-15)
    cable = free_cable(first, second, LENGTH_M, DENSITY_KG_M)
    assert cable.kind == "taut"
    assert cable.tension_n == math.inf
    assert cable.points.shape == (2, 3)
    np.testing.assert_array_equal(cable.points, [first, second])
    assert cable.contacts.shape == (0, 3)


def test_a_nearly_taut_cable_still_hangs_with_a_finite_tension() -> None:
    # 1 mm of slack on a 1 m cable: a catenary pulling several times the cable's weight.
    span_m = LENGTH_M - 1e-3
    second = FIRST + np.array([span_m, 0.0, 0.0])
    cable = free_cable(FIRST, second, LENGTH_M, DENSITY_KG_M)
    assert cable.kind == "catenary"
    weight_n = DENSITY_KG_M * GRAVITY_M_S2 * LENGTH_M
    horizontal_n = DENSITY_KG_M * GRAVITY_M_S2 * _parameter(span_m, LENGTH_M)
    assert cable.tension_n == pytest.approx(math.hypot(horizontal_n, weight_n / 2.0), rel=1e-6)
    assert cable.tension_n > 5.0 * weight_n
    assert len(cable.points) > 2


def test_a_cable_between_low_quads_is_never_drawn_below_the_floor() -> None:
    # Quads 0.2 m up and 0.3 m apart: the free catenary would sag about 0.35 m, into the floor.
    first, second = np.array([0.0, 0.0, 0.2]), np.array([0.3, 0.0, 0.2])
    assert solve_catenary(first, second, LENGTH_M, DENSITY_KG_M).lowest_point[2] < 0.0
    cable = free_cable(first, second, LENGTH_M, DENSITY_KG_M)
    assert np.all(cable.points[:, 2] >= 0.0)
    np.testing.assert_array_equal(cable.points[[0, -1]], [first, second])


# --- pressed on a box -------------------------------------------------------------------------

BOX = BoxGeometry(width_m=0.2, length_m=0.3, height_m=0.15, mass_kg=0.1)
"""Not a cube, so a swapped width and length shows."""
CONTACT = ContactGeometry(
    gamma_rad=math.pi / 12, alpha_rad=math.pi / 4, height_m=0.05, leg_length_m=0.4
)
CENTRE = np.array([1.0, 2.0, BOX.height_m / 2.0])
"""The box resting on the floor."""
CF1 = np.array([0.5, 1.6, 0.5])
CF2 = np.array([0.5, 2.4, 0.5])


def test_pressed_cable_unturned_box() -> None:
    cable = pressed_cable(CF1, CF2, BOX, CENTRE, 0.0, CONTACT, 0.7)
    assert cable is not None
    assert cable.kind == "contact"
    assert cable.tension_n == 0.7
    # Rear face at x = 1 - 0.3 / 2; cf1's leg on the -y edge, cf2's on the +y edge.
    rear_x = 1.0 - 0.15
    expected = np.array([[rear_x, 2.0 - 0.1, 0.05], [rear_x, 2.0 + 0.1, 0.05]])
    np.testing.assert_allclose(cable.contacts, expected, atol=1e-12)
    np.testing.assert_allclose(cable.points, [CF1, *expected, CF2], atol=1e-12)


def test_pressed_cable_turns_with_the_box_yaw() -> None:
    # A quarter turn: the box's x axis points along world +y, its +y axis along world -x. The
    # rear face is then at y = 2 - 0.15, the -y edge (cf1) at x = 1 + 0.1, the +y edge at 0.9.
    cable = pressed_cable(CF1, CF2, BOX, CENTRE, math.pi / 2, CONTACT)
    assert cable is not None
    expected = np.array([[1.1, 1.85, 0.05], [0.9, 1.85, 0.05]])
    np.testing.assert_allclose(cable.contacts, expected, atol=1e-12)
    assert cable.points.shape == (4, 3)
    np.testing.assert_array_equal(cable.points[0], CF1)
    np.testing.assert_allclose(cable.points[1:3], expected, atol=1e-12)
    np.testing.assert_array_equal(cable.points[3], CF2)
    assert math.isnan(cable.tension_n), "no estimate given: tension unknown"


def test_pressed_cable_contacts_keep_the_box_dimensions_at_any_yaw() -> None:
    yaw = 2.3
    cable = pressed_cable(CF1, CF2, BOX, CENTRE, yaw, CONTACT)
    assert cable is not None
    first, second = cable.contacts
    assert float(np.linalg.norm(second - first)) == pytest.approx(BOX.width_m, abs=1e-12)
    # The rear edge's midpoint is half a length behind the centre, against the box's heading.
    heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    middle = (first + second) / 2.0
    np.testing.assert_allclose(middle[:2], (CENTRE - 0.5 * BOX.length_m * heading)[:2], atol=1e-12)
    # cf1's contact is on the box's right (-y) side: to the right of the heading.
    assert float(np.cross(heading, first - middle)[2]) < 0.0


@pytest.mark.parametrize("height_m", [0.0, 0.05, BOX.height_m])
def test_contacts_are_at_the_contact_height_above_the_floor(height_m: float) -> None:
    contact = ContactGeometry(math.pi / 12, math.pi / 4, height_m, 0.4)
    cable = pressed_cable(CF1, CF2, BOX, CENTRE, 0.4, contact)
    assert cable is not None
    np.testing.assert_allclose(cable.contacts[:, 2], height_m, atol=1e-12)


def test_contacts_ride_with_a_lifted_box() -> None:
    lifted = CENTRE + np.array([0.0, 0.0, 0.2])
    cable = pressed_cable(CF1, CF2, BOX, lifted, 0.0, CONTACT)
    assert cable is not None
    np.testing.assert_allclose(cable.contacts[:, 2], 0.2 + CONTACT.height_m, atol=1e-12)


def test_a_contact_above_the_box_draws_nothing() -> None:
    above = ContactGeometry(math.pi / 12, math.pi / 4, BOX.height_m + 0.01, 0.4)
    assert pressed_cable(CF1, CF2, BOX, CENTRE, 0.0, above, 0.5) is None
