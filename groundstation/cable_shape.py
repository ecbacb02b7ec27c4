"""Where the cable is, for drawing it: the catenary while it hangs free, straight legs on a box.

One function shared by the flight log's 3D scene and the live dashboard, so both draw the same
cable. Pure geometry; the tension it reports is what the cable's own weight puts on a free
cable (the catenary's end force), or the estimate the station gives for a pressed one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from groundstation.box import BoxGeometry, ContactGeometry, contact_points
from groundstation.catenary import solve_catenary

CABLE_SAMPLES = 24
FLOOR_Z_M = 0.003
"""A cable on the floor is drawn this high, just above the floor's surface."""

TENSION_SCALE_N = 0.1
"""Cable tension at which a drawn cable's colour is halfway from slack to taut."""

CableKind = Literal["catenary", "taut", "contact"]


def tension_fraction(tension_n: float) -> float:
    """How taut a cable is drawn, 0 (slack) to 1 (taut, or unbounded), for its colour."""
    return tension_n / (tension_n + TENSION_SCALE_N) if math.isfinite(tension_n) else 1.0


@dataclass(frozen=True, slots=True, eq=False)
class CableShape:
    """A cable as a polyline from cf1 to cf2.

    Attributes:
        points: (N, 3) world points (m), cf1 first.
        kind: ``catenary`` (hanging free), ``taut`` (quads a cable length apart) or
            ``contact`` (legs to the contact points on the box's rear edges).
        tension_n: the larger end tension (N); inf when taut, nan when not known.
        contacts: (K, 3) contact points on the box (m); K = 2 for ``contact``, else 0.
    """

    points: np.ndarray
    kind: CableKind
    tension_n: float
    contacts: np.ndarray


_NO_CONTACTS = np.zeros((0, 3))


def free_cable(
    first: np.ndarray, second: np.ndarray, length_m: float, density_kg_m: float
) -> CableShape:
    """The hanging catenary between two ends, or a straight taut cable a length apart.

    The tension is the catenary's (the cable's own weight, N); with part of the cable on the
    floor the real one is lower.
    """
    if float(np.linalg.norm(second - first)) >= length_m:
        return CableShape(np.array([first, second]), "taut", math.inf, _NO_CONTACTS)
    solution = solve_catenary(first, second, length_m, density_kg_m)
    if math.isinf(solution.parameter):  # straight to the solver's 1e-9 L (rounding): taut
        return CableShape(np.array([first, second]), "taut", math.inf, _NO_CONTACTS)
    points = solution.sample(CABLE_SAMPLES)
    points[0], points[-1] = first, second
    # Where the hanging curve would pass below the floor (quads standing or low), the real
    # cable lies on the floor: draw it there.
    points[:, 2] = np.maximum(points[:, 2], FLOOR_Z_M)
    tension = max(
        float(np.linalg.norm(solution.force_on_1)), float(np.linalg.norm(solution.force_on_2))
    )
    return CableShape(points, "catenary", tension, _NO_CONTACTS)


def pressed_cable(
    first: np.ndarray,
    second: np.ndarray,
    box: BoxGeometry,
    box_centre: np.ndarray,
    box_yaw_rad: float,
    contact: ContactGeometry,
    tension_n: float = math.nan,
) -> CableShape | None:
    """Straight legs cf1 → contact 1 → contact 2 → cf2 around a box.

    The contact points sit on the box's rear edges at the contact height, turned by the
    box's yaw. None when the contact height is above this box (nothing sensible to draw).
    """
    try:
        on_box = contact_points(box, contact.height_m)
    except ValueError:
        return None
    c, s = math.cos(box_yaw_rad), math.sin(box_yaw_rad)
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    contacts = np.array([box_centre + turn @ point for point in on_box])
    points = np.array([first, *contacts, second])
    return CableShape(points, "contact", tension_n, contacts)
