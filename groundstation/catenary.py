"""Static shape and end forces of an inextensible cable hanging between two points.

The cable of length L and linear density λ hangs in the vertical plane through its ends
P1 and P2 (world frame, z up, metres). In that plane, with x measured horizontally from P1
toward P2 along the unit vector ê, the curve is the catenary

    z(x) = z0 + a (cosh((x - x0) / a) - 1),        a = H / (λ g),

with vertex (x0, z0) and constant horizontal tension H. The parameter a follows from the span
h = |(P2 - P1)_xy| and the rise v = z2 - z1 through  sqrt(L² - v²) = 2 a sinh(h / (2a)),
solved here in the well-conditioned form  ln(sinh u / u) = ln r,  u = h / (2a),
r = sqrt(L² - v²) / h ≥ 1, whose left side is monotone in u (so the root is unique).

Degenerate cases:
- chord longer than the cable: impossible, ``ValueError``;
- chord equal to the cable (to 1e-9 L): a straight, taut segment; ``parameter`` is infinite and
  the end forces are unbounded for λ > 0 (infinite components along the chord);
- near-taut (slack below ``NEAR_TAUT_SLACK_RATIO`` L): solved normally, ``taut`` is True;
- vertical or coincident ends (h < 1e-9 m): two vertical strands meeting at
  z_low = (z1 + z2 - L) / 2, ``parameter`` 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from groundstation.constants import GRAVITY_M_S2

NEAR_TAUT_SLACK_RATIO = 1e-3
"""A cable whose chord is within this fraction of its length of it is reported taut."""

_EXACT_TAUT_RATIO = 1e-9
_VERTICAL_SPAN_M = 1e-9
_E3 = np.array([0.0, 0.0, 1.0])


_SINHC_TERMS = tuple(1.0 / math.factorial(2 * k + 1) for k in range(1, 11))
"""(sinh u - u) / u = Σ u^2k / (2k + 1)!, k = 1..10: to double precision for u ≤ 1."""


def log_sinhc(u: float) -> float:
    """ln(sinh(u) / u) for u > 0, accurate to double precision from u → 0 to very large u.

    Below u = 1 the ratio is 1 + q with q summed as a series and the log taken by log1p:
    ln(sinh(u)/u) computed directly loses every digit q has below 1e-16 (at u = 1e-4, 7 of
    16), which moved a near-taut cable's root by parts in 1e8.
    """
    if u < 1.0:
        square, power, q = u * u, 1.0, 0.0
        for term in _SINHC_TERMS:
            power *= square
            q += term * power
        return math.log1p(q)
    if u > 20.0:
        return u - math.log(2.0) - math.log(u) + math.log1p(-math.exp(-2.0 * u))
    return math.log(math.sinh(u) / u)


def _log_sinhc_slope(u: float) -> float:
    """d/du ln(sinh(u) / u) = coth(u) - 1/u, matching :func:`log_sinhc`'s branches."""
    if u < 0.1:  # coth u - 1/u cancels here: its series
        return u / 3.0 - u**3 / 45.0 + 2.0 * u**5 / 945.0
    if u > 20.0:
        return 1.0 - 1.0 / u + 2.0 / math.expm1(2.0 * u)
    return 1.0 / math.tanh(u) - 1.0 / u


def solve_sinhc(ratio: float) -> float:
    """The u > 0 with sinh(u)/u = ratio, for ratio > 1.

    Newton's method on ln(sinh u / u) = ln ratio, kept inside a bracket of the root (a step
    that would leave it bisects instead): the left side is increasing and convex, so the
    iteration converges from its start, ln(sinh u/u) ≈ u²/6 inverted, in a few steps to a
    relative 1e-15 (scipy's brentq gave the same root ~10 times slower, and scipy cost every
    command 0.5 s to import).
    """
    target = math.log(ratio)
    low, high = 0.0, 1.0
    while log_sinhc(high) < target:
        low, high = high, high * 2.0
    u = min(max(math.sqrt(6.0 * target), low), high)
    for _ in range(200):
        error = log_sinhc(u) - target
        if error == 0.0:
            return u
        if error < 0.0:
            low = u
        else:
            high = u
        slope = _log_sinhc_slope(u)
        step = error / slope if slope > 0.0 else math.inf
        following = u - step
        if not low < following < high:
            following = 0.5 * (low + high)
        if abs(following - u) <= 1e-15 * u or high - low <= 1e-15 * high:
            return following
        u = following
    return u


@dataclass(frozen=True, slots=True)
class CatenarySolution:
    """A solved hanging cable. Positions are world-frame metres, forces newtons.

    Attributes:
        p1: first end.
        p2: second end.
        length: cable length L (m).
        linear_density: λ (kg/m).
        parameter: catenary parameter a (m); 0 for vertical strands, inf when exactly taut.
        direction: horizontal unit vector ê from p1 toward p2 (x axis if the ends share x, y).
        span: horizontal distance h between the ends (m).
        vertex_offset: horizontal distance x0 of the vertex from p1 along ê (m); may lie
            outside [0, span], in which case the vertex is virtual.
        vertex: world position of the (possibly virtual) vertex.
        lowest_point: lowest point of the real cable: the vertex, or the lower end.
        sag: vertical distance from the chord's midpoint down to the cable at mid-span (m);
            for ends at equal heights it is the drop from the ends to the lowest point.
        force_on_1: force of the cable on the first end (N), tangent to the cable.
        force_on_2: force of the cable on the second end (N).
        taut: the chord is within ``NEAR_TAUT_SLACK_RATIO`` of the length.
    """

    p1: np.ndarray
    p2: np.ndarray
    length: float
    linear_density: float
    parameter: float
    direction: np.ndarray
    span: float
    vertex_offset: float
    vertex: np.ndarray
    lowest_point: np.ndarray
    sag: float
    force_on_1: np.ndarray
    force_on_2: np.ndarray
    taut: bool

    @property
    def horizontal_tension(self) -> float:
        """Horizontal tension H = λ g a, constant along the cable (N)."""
        if self.linear_density == 0.0:
            return 0.0
        return self.linear_density * GRAVITY_M_S2 * self.parameter

    def height_at(self, x: np.ndarray | float) -> np.ndarray:
        """Height above p1 of the cable at horizontal distance x from p1 along ê (m).

        Uses cosh(A) - cosh(B) = 2 sinh((A+B)/2) sinh((A-B)/2) so that a huge parameter
        (near-taut) keeps full precision.
        """
        x = np.asarray(x, dtype=float)
        a = self.parameter
        if math.isinf(a):
            return x * (self.p2[2] - self.p1[2]) / self.span
        return (
            2.0 * a * np.sinh((x - 2.0 * self.vertex_offset) / (2.0 * a)) * np.sinh(x / (2.0 * a))
        )

    def sample(self, n: int) -> np.ndarray:
        """n ≥ 2 points along the cable from p1 to p2, equally spaced in arc length, (n, 3)."""
        if n < 2:
            raise ValueError(f"sample needs at least 2 points, got {n}")
        arc = np.linspace(0.0, self.length, n)
        if self.span < _VERTICAL_SPAN_M:
            return self._sample_strands(arc)
        a = self.parameter
        if math.isinf(a):
            x = arc * self.span / self.length
        else:
            x = self.vertex_offset + a * np.arcsinh(arc / a - math.sinh(self.vertex_offset / a))
            x[0], x[-1] = 0.0, self.span
        points = self.p1 + np.outer(x, self.direction) + np.outer(self.height_at(x), _E3)
        return points

    def _sample_strands(self, arc: np.ndarray) -> np.ndarray:
        """Vertical-strand case: down from p1 to the lowest point, then up to p2."""
        low = self.lowest_point
        drop_1 = self.p1[2] - low[2]
        down = np.minimum(arc, drop_1)
        up = np.maximum(arc - drop_1, 0.0)
        z = self.p1[2] - down + up
        frac = np.clip(arc / self.length, 0.0, 1.0)
        xy = self.p1[:2] + np.outer(frac, self.p2[:2] - self.p1[:2])
        return np.column_stack([xy, z])


def solve_catenary(
    p1: np.ndarray | tuple[float, float, float],
    p2: np.ndarray | tuple[float, float, float],
    length: float,
    linear_density: float = 0.0,
) -> CatenarySolution:
    """Solve the static shape and end forces of a cable hanging between p1 and p2.

    Args:
        p1: first end, world frame (m).
        p2: second end, world frame (m).
        length: cable length L (m), > 0.
        linear_density: λ (kg/m), ≥ 0; 0 gives the shape with zero forces.

    Raises:
        ValueError: non-finite input, length ≤ 0, λ < 0, or chord longer than the cable.
    """
    p1 = np.array(p1, dtype=float).reshape(3)
    p2 = np.array(p2, dtype=float).reshape(3)
    if not (np.all(np.isfinite(p1)) and np.all(np.isfinite(p2))):
        raise ValueError("cable ends must be finite")
    if not (math.isfinite(length) and length > 0.0):
        raise ValueError(f"cable length must be positive, got {length}")
    if not (math.isfinite(linear_density) and linear_density >= 0.0):
        raise ValueError(f"linear density must be >= 0, got {linear_density}")

    delta = p2 - p1
    span = float(math.hypot(delta[0], delta[1]))
    rise = float(delta[2])
    chord = math.hypot(span, rise)
    if chord > length * (1.0 + _EXACT_TAUT_RATIO):
        raise ValueError(f"ends are {chord:.6g} m apart but the cable is only {length:.6g} m long")
    taut = chord >= length * (1.0 - NEAR_TAUT_SLACK_RATIO)
    weight = linear_density * GRAVITY_M_S2

    if span < _VERTICAL_SPAN_M:
        return _vertical_strands(p1, p2, length, linear_density, span, taut)
    direction = np.array([delta[0] / span, delta[1] / span, 0.0])

    if chord >= length * (1.0 - _EXACT_TAUT_RATIO):
        return _straight(p1, p2, length, linear_density, direction, span)

    u = solve_sinhc(math.sqrt(length * length - rise * rise) / span)
    a = span / (2.0 * u)
    # Vertex abscissa: tanh((h - 2 x0) / (2a)) = v / L.
    x0 = span / 2.0 - a * math.atanh(rise / length)
    vertex_height = -2.0 * a * math.sinh(x0 / (2.0 * a)) ** 2  # z0 - z1 = -a (cosh(x0/a) - 1)
    vertex = p1 + x0 * direction + vertex_height * _E3
    if 0.0 <= x0 <= span:
        lowest = vertex.copy()
    else:
        lowest = (p1 if p1[2] <= p2[2] else p2).copy()

    h_tension = weight * a
    force_1 = h_tension * (direction - math.sinh(x0 / a) * _E3)
    force_2 = h_tension * (-direction - math.sinh((span - x0) / a) * _E3)
    solution = CatenarySolution(
        p1, p2, length, linear_density, a, direction, span, x0, vertex, lowest, 0.0,
        force_1, force_2, taut,
    )  # fmt: skip
    object.__setattr__(solution, "sag", rise / 2.0 - float(solution.height_at(span / 2.0)))
    return solution


def _vertical_strands(
    p1: np.ndarray,
    p2: np.ndarray,
    length: float,
    linear_density: float,
    span: float,
    taut: bool,
) -> CatenarySolution:
    """Ends on one vertical line: the cable folds into two strands hanging straight down."""
    weight = linear_density * GRAVITY_M_S2
    z_low = min((p1[2] + p2[2] - length) / 2.0, p1[2], p2[2])
    lowest = np.array([(p1[0] + p2[0]) / 2.0, (p1[1] + p2[1]) / 2.0, z_low])
    force_1 = -weight * (p1[2] - z_low) * _E3
    force_2 = -weight * (p2[2] - z_low) * _E3
    sag = (p1[2] + p2[2]) / 2.0 - z_low
    return CatenarySolution(
        p1, p2, length, linear_density, 0.0, np.array([1.0, 0.0, 0.0]), span, 0.0,
        lowest.copy(), lowest, float(sag), force_1, force_2, taut,
    )  # fmt: skip


def _straight(
    p1: np.ndarray,
    p2: np.ndarray,
    length: float,
    linear_density: float,
    direction: np.ndarray,
    span: float,
) -> CatenarySolution:
    """Chord equal to the length: a straight segment whose tension is unbounded when λ > 0."""
    unit = (p2 - p1) / np.linalg.norm(p2 - p1)
    if linear_density > 0.0:
        pull = np.where(unit != 0.0, np.copysign(math.inf, unit), 0.0)
    else:
        pull = np.zeros(3)
    first_is_lower = p1[2] <= p2[2]
    lower = (p1 if first_is_lower else p2).copy()
    offset = 0.0 if first_is_lower else span
    return CatenarySolution(
        p1, p2, length, linear_density, math.inf, direction, span, offset, lower, lower.copy(),
        0.0, pull, -pull, True,
    )  # fmt: skip
