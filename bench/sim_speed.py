"""Real-time factor of the simulated lab, headless, with the time split physics / Python.

The full scene of a shipped mission: two quads with their onboard firmware at 500 Hz, the
cable, the box, mocap at 120 Hz with noise, and full-state setpoints streamed every frame as
the station does. Two phases are timed separately: hovering with the cable hanging free
(most of a mission), and lifting off with the cable lying on the floor (its contacts with an
articulated chain are what PyBullet finds expensive).

Run: python bench/sim_speed.py [--runs N] [--seconds S]. Prints a table; not a test.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import pybullet

import sim.lab
from groundstation.mission import load_mission
from sim.lab import SimLab
from sim.onboard import FullState

MISSION = Path(__file__).resolve().parent.parent / "missions" / "drag_semicircle.yaml"


class PhysicsTimer:
    """Wraps pybullet.stepSimulation as the lab sees it, adding up the time spent in it."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self._step = pybullet.stepSimulation

    def __call__(self, *args: object) -> None:
        start = time.perf_counter()
        self._step(*args)
        self.seconds += time.perf_counter() - start


def hover(lab: SimLab, seconds: float) -> None:
    """Stream hover setpoints above the start positions, frame by frame."""
    targets = [
        FullState((float(p[0]), float(p[1]), 0.6)) for p in lab.truth().cable_points[[0, -1]]
    ]
    end = lab.time_s + seconds
    while lab.time_s < end:
        for name, target in zip(("cf1", "cf2"), targets, strict=True):
            lab.vehicle(name).send_full_state(target)
        lab.step_to_next_frame()


def measure(phase: str, seconds: float) -> tuple[float, float, float]:
    """(real-time factor, physics µs per step, Python µs per step) for one run."""
    mission = load_mission(MISSION).mission
    if phase == "hover":
        starts = (np.array([-0.3, 1.0, 0.6]), np.array([0.3, 1.0, 0.6]))
        lab = SimLab(mission, seed=1, start_positions=starts)
    else:
        lab = SimLab(mission, seed=1)
    for name in ("cf1", "cf2"):
        lab.vehicle(name).arm()
    hover(lab, 0.1)  # settle the first frames outside the timing
    timer = PhysicsTimer()
    sim.lab.pybullet.stepSimulation = timer  # type: ignore[attr-defined]
    try:
        start_sim, start = lab.time_s, time.perf_counter()
        hover(lab, seconds)
        wall = time.perf_counter() - start
        steps = (lab.time_s - start_sim) * lab.settings.physics_rate_hz
    finally:
        sim.lab.pybullet.stepSimulation = timer._step  # type: ignore[attr-defined]
        lab.close()
    return (
        (lab.time_s - start_sim) / wall,
        timer.seconds / steps * 1e6,
        (wall - timer.seconds) / steps * 1e6,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=5.0)
    args = parser.parse_args()
    print(f"{'phase':<34} {'real-time ×':>11} {'physics µs/step':>16} {'python µs/step':>15}")
    for phase, label, seconds in (
        ("hover", "flying, cable hanging free", args.seconds),
        ("liftoff", "lift-off, cable on the floor", 1.0),
    ):
        runs = [measure(phase, seconds) for _ in range(args.runs)]
        rtf, physics, python = (statistics.median(column) for column in zip(*runs, strict=True))
        print(f"{label:<34} {rtf:>11.1f} {physics:>16.0f} {python:>15.0f}")
    print(f"(median of {args.runs} runs; physics 500 Hz, 16 cable segments, mocap 120 Hz)")


if __name__ == "__main__":
    main()
