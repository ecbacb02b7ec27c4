"""The catenary solver against analytic relations, independent integration and reference tables."""

from __future__ import annotations

import math
import subprocess
import sys
from decimal import Decimal, getcontext

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.optimize import brentq, minimize

from groundstation.catenary import NEAR_TAUT_SLACK_RATIO, log_sinhc, solve_catenary, solve_sinhc
from groundstation.constants import GRAVITY_M_S2

coordinate = st.floats(-2.0, 2.0, allow_nan=False)
length = st.floats(0.2, 3.0)
density = st.floats(0.0, 0.2)
slack = st.floats(1e-7, 0.999)  # chord / length


@st.composite
def cable_cases(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Random ends (any heights, including near-vertical and near-taut) and cables."""
    length_m = draw(length)
    p1 = np.array([draw(coordinate), draw(coordinate), draw(coordinate)])
    chord = length_m * draw(slack)
    elevation = draw(
        st.one_of(
            st.floats(-math.pi / 2 + 1e-6, math.pi / 2 - 1e-6),
            st.sampled_from([math.pi / 2 - 1e-7, -math.pi / 2 + 1e-7, 0.0]),
        )
    )
    azimuth = draw(st.floats(-math.pi, math.pi))
    offset = chord * np.array(
        [
            math.cos(elevation) * math.cos(azimuth),
            math.cos(elevation) * math.sin(azimuth),
            math.sin(elevation),
        ]
    )
    return p1, p1 + offset, length_m, draw(density)


def arc_length(solution) -> float:
    """Arc length by integrating sqrt(1 + z'(x)²) with z' from a central difference of height_at."""
    if solution.span < 1e-9:
        return float(np.sum(np.linalg.norm(np.diff(solution.sample(3), axis=0), axis=1)))

    def integrand(x: float) -> float:
        h = 1e-7 * max(solution.span, 1e-3)
        slope = (solution.height_at(x + h) - solution.height_at(x - h)) / (2 * h)
        return math.sqrt(1.0 + float(slope) ** 2)

    value, _ = quad(integrand, 0.0, solution.span, limit=400, epsabs=1e-12, epsrel=1e-10)
    return value


@settings(max_examples=300, deadline=None)
@given(cable_cases())
def test_sampled_curve_passes_through_both_ends(case) -> None:
    p1, p2, length_m, lam = case
    points = solve_catenary(p1, p2, length_m, lam).sample(50)
    assert np.max(np.abs(points[0] - p1)) < 1e-9
    assert np.max(np.abs(points[-1] - p2)) < 1e-9


@settings(max_examples=200, deadline=None)
@given(cable_cases())
def test_polyline_length_equals_cable_length(case) -> None:
    p1, p2, length_m, lam = case
    solution = solve_catenary(p1, p2, length_m, lam)
    # A chord polyline cuts the fold of a cable with a tiny parameter (almost two strands) by
    # about one spacing; those shapes are covered by the strand and integration tests.
    assume(solution.parameter > 2e-3 * length_m)
    points = solution.sample(20001)
    polyline = np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1))
    # A polyline under-estimates a curve; equal arc-length spacing bounds the gap.
    assert polyline <= length_m * (1 + 1e-9)
    assert polyline == pytest.approx(length_m, rel=1e-6)


@settings(max_examples=150, deadline=None)
@given(cable_cases())
def test_integrated_arc_length_equals_cable_length(case) -> None:
    p1, p2, length_m, lam = case
    solution = solve_catenary(p1, p2, length_m, lam)
    assume(solution.span > 1e-3 and solution.parameter > 1e-3)  # quad needs a smooth slope
    assert arc_length(solution) == pytest.approx(length_m, rel=1e-6)


@settings(max_examples=300, deadline=None)
@given(cable_cases())
def test_end_forces_balance_cable_weight(case) -> None:
    p1, p2, length_m, lam = case
    solution = solve_catenary(p1, p2, length_m, lam)
    total = solution.force_on_1 + solution.force_on_2
    weight = lam * GRAVITY_M_S2 * length_m
    assert total[2] == pytest.approx(-weight, rel=1e-9, abs=1e-12)
    assert np.abs(total[:2]).max() <= 1e-9 * max(weight, 1e-12) + 1e-15


@settings(max_examples=200, deadline=None)
@given(cable_cases())
def test_forces_are_tangent_and_match_tension_formula(case) -> None:
    p1, p2, length_m, lam = case
    assume(lam > 0.01)
    solution = solve_catenary(p1, p2, length_m, lam)
    assume(solution.span > 1e-4 and solution.parameter > 1e-4)
    h = 1e-7 * solution.parameter
    for force, x, inward in (
        (solution.force_on_1, 0.0, 1.0),
        (solution.force_on_2, solution.span, -1.0),
    ):
        slope = float(solution.height_at(x + h) - solution.height_at(x - h)) / (2 * h)
        tangent = inward * np.append(solution.direction[:2], slope)
        tangent /= np.linalg.norm(tangent)
        assert float(np.dot(force / np.linalg.norm(force), tangent)) == pytest.approx(1, abs=1e-6)
        # T = λ g (a + height of the end above the vertex)
        end = p1 if inward > 0 else p2
        expected = lam * GRAVITY_M_S2 * (solution.parameter + end[2] - solution.vertex[2])
        assert np.linalg.norm(force) == pytest.approx(expected, rel=1e-7)


@settings(max_examples=200, deadline=None)
@given(cable_cases())
def test_lowest_point_is_lowest_of_the_curve(case) -> None:
    p1, p2, length_m, lam = case
    solution = solve_catenary(p1, p2, length_m, lam)
    points = solution.sample(2001)
    assert solution.lowest_point[2] <= points[:, 2].min() + 1e-9
    # ... and it lies on the curve
    distance = np.linalg.norm(points - solution.lowest_point, axis=1).min()
    assert distance < 2 * length_m / 2000


@pytest.mark.parametrize(
    ("span", "parameter", "sag"),
    [
        (0.30, 0.0500, 0.4525),
        (0.50, 0.1148, 0.3982),
        (0.60, 0.1632, 0.3628),
        (0.70, 0.2311, 0.3197),
        (0.80, 0.3382, 0.2654),
        (0.90, 0.5601, 0.1907),
        (0.95, 0.8519, 0.1359),
        (0.99, 2.014, 0.0611),
    ],
)
def test_equal_height_table(span: float, parameter: float, sag: float) -> None:
    solution = solve_catenary((0, 0, 1), (span, 0, 1), 1.0, 0.01)
    assert solution.parameter == pytest.approx(parameter, abs=6e-4)
    assert solution.sag == pytest.approx(sag, abs=6e-5)
    assert solution.lowest_point == pytest.approx([span / 2, 0, 1 - solution.sag], abs=1e-12)
    # Equal heights: each end carries half the weight and an inward pull λ g a.
    weight = 0.01 * GRAVITY_M_S2
    assert solution.force_on_1 == pytest.approx(
        [weight * solution.parameter, 0, -weight / 2], rel=1e-9
    )
    assert solution.force_on_2 == pytest.approx(
        [-weight * solution.parameter, 0, -weight / 2], rel=1e-9
    )


def test_matches_an_energy_minimising_chain() -> None:
    """An independent discrete model: a 24-link chain of least potential energy."""
    p1, p2, length_m, links = np.array([0, 0, 1.0]), np.array([0.5, 0.2, 1.3]), 1.0, 24
    link = length_m / links
    solution = solve_catenary(p1, p2, length_m, 0.05)
    guess = solution.sample(links + 1)[1:-1].ravel()

    def energy(flat: np.ndarray) -> float:
        return float(np.sum(flat.reshape(-1, 3)[:, 2]))

    def stretch(flat: np.ndarray) -> np.ndarray:
        chain = np.vstack([p1, flat.reshape(-1, 3), p2])
        return np.linalg.norm(np.diff(chain, axis=0), axis=1) - link

    perturbed = guess + 0.01 * np.random.default_rng(1).standard_normal(guess.shape)
    result = minimize(
        energy,
        perturbed,
        constraints={"type": "eq", "fun": stretch},
        method="SLSQP",
        options={"maxiter": 500, "ftol": 1e-12},
    )
    assert result.success
    # Chain node i sits at arc length i·link: compare it with the curve at the same arc length.
    chain = result.x.reshape(-1, 3)
    gaps = np.linalg.norm(chain - solution.sample(links + 1)[1:-1], axis=1)
    assert gaps.max() < 3e-3
    assert chain[:, 2].min() == pytest.approx(solution.lowest_point[2], abs=1e-3)


def test_vertex_outside_span_gives_lower_end() -> None:
    solution = solve_catenary((0, 0, 0.0), (0.2, 0, 0.95), 1.0, 0.01)
    assert not 0.0 <= solution.vertex_offset <= solution.span
    assert solution.lowest_point == pytest.approx([0, 0, 0])
    # The cable pulls the lower end up: its vertex is virtual, below and behind it.
    assert solution.force_on_1[2] > 0


def test_near_taut_is_reported_not_raised() -> None:
    solution = solve_catenary((0, 0, 1), (0.9999, 0, 1), 1.0, 0.01)
    assert solution.taut
    assert solution.parameter > 10.0
    slack_case = solve_catenary((0, 0, 1), (1 - 2 * NEAR_TAUT_SLACK_RATIO, 0, 1), 1.0)
    assert not slack_case.taut


def test_exactly_taut_is_a_straight_segment() -> None:
    solution = solve_catenary((0, 0, 1), (0.6, 0, 1.8), 1.0, 0.01)
    assert solution.taut
    assert math.isinf(solution.parameter)
    points = solution.sample(11)
    assert points == pytest.approx(np.linspace([0, 0, 1], [0.6, 0, 1.8], 11))
    assert solution.force_on_1[0] == math.inf and solution.force_on_1[1] == 0.0
    assert not np.any(np.isnan(solution.force_on_1))


def test_chord_longer_than_cable_raises_clearly() -> None:
    with pytest.raises(ValueError, match=r"apart but the cable is only 1 m long"):
        solve_catenary((0, 0, 0), (1.01, 0, 0), 1.0)


@pytest.mark.parametrize("p2", [(0, 0, 1.3), (0, 0, 1.0), (1e-12, 0, 0.7)])
def test_vertical_and_coincident_ends_hang_as_two_strands(p2) -> None:
    p1 = np.array([0, 0, 1.0])
    solution = solve_catenary(p1, p2, 1.0, 0.02)
    z_low = (1.0 + p2[2] - 1.0) / 2
    assert solution.lowest_point[2] == pytest.approx(z_low)
    assert solution.force_on_1 == pytest.approx([0, 0, -0.02 * GRAVITY_M_S2 * (1.0 - z_low)])
    assert solution.force_on_2 == pytest.approx([0, 0, -0.02 * GRAVITY_M_S2 * (p2[2] - z_low)])
    points = solution.sample(101)
    assert points[0] == pytest.approx(p1) and points[-1] == pytest.approx(p2)
    assert np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)) == pytest.approx(1.0)


def test_small_horizontal_span_stays_finite_and_close_to_strands() -> None:
    solution = solve_catenary((0, 0, 1), (1e-6, 0, 1.3), 1.0, 0.02)
    assert np.all(np.isfinite(solution.force_on_1)) and np.all(np.isfinite(solution.force_on_2))
    assert solution.lowest_point[2] == pytest.approx(0.65, abs=1e-5)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (((0, 0, 0), (0.5, 0, 0), 0.0), "length must be positive"),
        (((0, 0, 0), (0.5, 0, 0), 1.0, -1.0), "density must be >= 0"),
        (((0, 0, math.nan), (0.5, 0, 0), 1.0), "finite"),
    ],
)
def test_bad_arguments_raise(args, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        solve_catenary(*args)


def test_zero_density_gives_shape_without_forces() -> None:
    solution = solve_catenary((0, 0, 1), (0.6, 0, 1), 1.0)
    assert solution.sag == pytest.approx(0.3628, abs=1e-4)
    assert not solution.force_on_1.any() and not solution.force_on_2.any()


def test_sample_needs_two_points() -> None:
    with pytest.raises(ValueError, match="at least 2"):
        solve_catenary((0, 0, 1), (0.6, 0, 1), 1.0).sample(1)


# --- the sinhc root -------------------------------------------------------------------------


def _log_sinhc_50_digits(u: float) -> float:
    getcontext().prec = 50
    d = Decimal(u)
    e = d.exp()
    return float((((e - 1 / e) / 2) / d).ln())


@pytest.mark.parametrize("u", np.logspace(-8, 1.2, 60))
def test_log_sinhc_is_exact_to_double_precision(u: float) -> None:
    assert log_sinhc(float(u)) == pytest.approx(_log_sinhc_50_digits(float(u)), rel=2e-15)


@pytest.mark.parametrize("ratio", [*(1.0 + np.logspace(-14, 0, 15)), *np.logspace(0.05, 12, 15)])
def test_newton_finds_the_root_brent_finds(ratio: float) -> None:
    """The solver the station uses (Newton kept in a bracket) against scipy's brentq on the
    same equation, from near-taut cables (ratio → 1) to ends almost together (ratio ≫ 1)."""
    target = math.log(ratio)
    upper = 1.0
    while log_sinhc(upper) < target:
        upper *= 2.0
    brent = brentq(lambda u: log_sinhc(u) - target, 1e-300, upper, xtol=1e-300, rtol=1e-15)
    assert solve_sinhc(float(ratio)) == pytest.approx(brent, rel=4e-15)


def test_the_mission_commands_import_no_scipy() -> None:
    """`catenary check` and the station's models start without scipy (0.7 s to import)."""
    code = (
        "import sys, groundstation.mission, groundstation.station; print(sorted("
        "m for m in sys.modules if m in ('scipy.optimize', 'scipy.interpolate')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
