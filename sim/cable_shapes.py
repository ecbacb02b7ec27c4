"""Initial shapes of the cable: points along it, equally spaced in arc length.

The simulator lays its rigid-segment chain along one of these when it builds a world: hanging
as a catenary between two quads in the air, lying on the floor in a flat arc between two quads
standing on it, or along any polyline a test wants (for instance wrapped around a box).
"""

from __future__ import annotations

import math

import numpy as np

from groundstation.catenary import solve_catenary


def resample_polyline(points: np.ndarray, count: int) -> np.ndarray:
    """``count`` points equally spaced in arc length along a polyline (first and last kept)."""
    points = np.asarray(points, dtype=float)
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    targets = np.linspace(0.0, arc[-1], count)
    return np.column_stack([np.interp(targets, arc, points[:, axis]) for axis in range(3)])


def floor_arc(
    start: np.ndarray, end: np.ndarray, length_m: float, height_m: float, bulge: np.ndarray
) -> np.ndarray:
    """A horizontal circular arc of the given length from ``start`` to ``end`` at ``height_m``.

    ``bulge`` is a horizontal direction the arc bows toward. Its chord is the two ends' xy
    distance; it must be shorter than the length (a longer cable would lie in a loop).
    """
    a = np.array([start[0], start[1], height_m])
    b = np.array([end[0], end[1], height_m])
    chord = float(np.linalg.norm(b - a))
    if not 0.0 < chord < length_m:
        raise ValueError(f"cannot lay {length_m:g} m of cable between ends {chord:.3f} m apart")
    # Arc of central angle θ: length = R θ, chord = 2 R sin(θ/2)  ⇒  sin(θ/2)/(θ/2) = chord/length.
    half = _inverse_sinc(chord / length_m)
    radius = length_m / (2.0 * half)
    along = (b - a) / chord
    side = np.asarray(bulge, dtype=float) - np.dot(bulge, along) * along
    side[2] = 0.0
    side /= np.linalg.norm(side)
    middle = (a + b) / 2.0
    # Angle φ about the centre from the bulge direction: the ends sit at φ = ∓half.
    centre = middle - side * radius * math.cos(half)
    angles = np.linspace(-half, half, 4001)
    return centre + radius * (np.outer(np.sin(angles), along) + np.outer(np.cos(angles), side))


def _inverse_sinc(ratio: float) -> float:
    """The x in (0, π) with sin(x)/x = ratio, for 0 < ratio < 1, by bisection (sin(x)/x
    falls from 1 to 0 there) to the last bit."""
    low, high = 0.0, math.pi
    while True:
        middle = 0.5 * (low + high)
        if not low < middle < high:
            return middle
        if math.sin(middle) / middle > ratio:
            low = middle
        else:
            high = middle


def hanging(start: np.ndarray, end: np.ndarray, length_m: float) -> np.ndarray:
    """The static catenary between two ends (dense sample)."""
    return solve_catenary(start, end, length_m).sample(4001)
