"""Cost of the pure models the 120 Hz tick calls: median microseconds per call.

Run: python bench/models.py [--repeats N]. Prints a table; not a test.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Callable

import numpy as np

from groundstation.box import BoxGeometry, BoxReference, ContactGeometry, quad_offsets, quad_target
from groundstation.catenary import solve_catenary
from groundstation.formation import FormationReference, formation_targets
from groundstation.trajectories import Arc, Waypoints


def median_us(call: Callable[[], object], repeats: int, inner: int = 200) -> float:
    """Median over ``repeats`` batches of ``inner`` calls, in microseconds per call."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(inner):
            call()
        times.append((time.perf_counter() - start) / inner * 1e6)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=7)
    repeats = parser.parse_args().repeats

    box = BoxGeometry(0.155, 0.155, 0.155, 0.08)
    offsets = quad_offsets(box, ContactGeometry(math.pi / 12, math.pi / 4, 0.05, 0.4225))
    reference = BoxReference(np.array([0.3, 0.9, 0.0775]), np.array([0.2, -0.1, 0.0]),
                             yaw_rad=0.3, yaw_rate_rad_s=0.2)  # fmt: skip
    arc = Arc(np.array([0.0, 0.0, 0.0775]), 1.0, math.pi / 2, -math.pi, 15.7)
    waypoints = Waypoints(np.array([[0, 0, 0], [1, 0.5, 0], [2, 0, 0], [3, 1, 0.0]]),
                          np.array([0.0, 2.0, 4.0, 6.0]))  # fmt: skip
    formation = FormationReference(np.array([0.0, 0.0, 0.3]), 0.4, 0.7)
    cases = {
        "solve_catenary (unequal heights)": lambda: solve_catenary(
            (0, 0, 1), (0.5, 0.2, 1.3), 1.0, 0.01
        ),
        "solve_catenary (near-taut 0.999 L)": lambda: solve_catenary(
            (0, 0, 1), (0.999, 0, 1), 1.0, 0.01
        ),
        "formation_targets (both quads)": lambda: formation_targets(formation, 1.0, 0.01),
        "quad_target (one quad, eq. 9-11)": lambda: quad_target(reference, offsets[0]),
        "Arc.sample": lambda: arc.sample(3.3),
        "Waypoints.sample": lambda: waypoints.sample(3.3),
    }
    print(f"{'model':<38} {'median µs/call':>15}   ({repeats} runs × 200 calls)")
    for name, call in cases.items():
        print(f"{name:<38} {median_us(call, repeats):>15.1f}")
    budget_us = 1e6 / 120
    print(f"{'tick budget at 120 Hz':<38} {budget_us:>15.1f}")


if __name__ == "__main__":
    main()
