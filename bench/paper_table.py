"""The paper's three experiments flown in the simulated lab, beside the paper's figures.

Mocap noise 1 mm and latency 10 ms (the shipped missions' settings). Errors are recomputed
from the simulator's ground truth at every tick of the action, over several seeds (median).
The paper's numbers are from its hardware runs (units as printed there; its dragging path ran
at 1 m/s, ours at 0.2 m/s).

Run: python bench/paper_table.py [--seeds N]. Prints a table; not a test.
"""

from __future__ import annotations

import argparse
import asyncio
import math
import statistics
from pathlib import Path

import numpy as np

from drivers.sim import SimBackend
from groundstation.mission import load_mission
from groundstation.reports import TickReport
from groundstation.station import Outcome, Station

MISSIONS = Path(__file__).resolve().parent.parent / "missions"


def fly(name: str, seed: int) -> dict[str, float]:
    """One flight's figures from ground truth."""
    mission = load_mission(MISSIONS / f"{name}.yaml").mission
    backend = SimBackend(mission, seed=seed, speed=None)
    errors: list[np.ndarray] = []
    yaw_errors: list[float] = []
    first: list[np.ndarray] = []
    station = Station(mission, backend.fleet, backend.mocap)

    def tick(report: TickReport) -> None:
        truth = backend.lab.truth()
        if not first:
            first.append(truth.box.quaternion_xyzw)
        if report.desired_box is not None and report.action == "drag":
            position, yaw = report.desired_box
            errors.append((position - truth.box.position)[:2])
            estimate = station.estimator.box(report.frame.time_s)
            yaw_errors.append(math.remainder(yaw - estimate.yaw_rad, 2 * math.pi))

    station.tick_subscribers.append(tick)
    try:
        result = asyncio.run(station.run())
        final = backend.lab.truth().box.quaternion_xyzw
    finally:
        backend.close()
    rotation = math.degrees(2 * math.acos(min(1.0, abs(float(np.dot(first[0], final))))))
    figures = {"success": float(result.outcome is Outcome.COMPLETED), "rotation_deg": rotation}
    if errors:
        e = np.array(errors)
        figures |= {
            "mean_x": float(np.abs(e[:, 0]).mean()),
            "mean_y": float(np.abs(e[:, 1]).mean()),
            "std_x": float(e[:, 0].std()),
            "std_y": float(e[:, 1].std()),
            "rms": float(np.sqrt(np.mean(np.sum(e**2, axis=1)))),
            "yaw_mean": float(np.abs(yaw_errors).mean()),
            "yaw_std": float(np.std(yaw_errors)),
        }
    for phase in result.metrics.phases:
        figures[f"{phase.action}_s"] = phase.end_s - phase.start_s
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=3)
    seeds = range(parser.parse_args().seeds)
    rows = [
        (
            "dragging",
            "drag_semicircle",
            [
                ("mean |error| x (m)", "mean_x", "0.052"),
                ("mean |error| y (m)", "mean_y", "0.2425"),
                ("std error x (m)", "std_x", "0.30"),
                ("std error y (m)", "std_y", "0.47"),
                ("RMS position error (m)", "rms", "—"),
                ("mean |yaw error| (rad)", "yaw_mean", "0.12"),
                ("std yaw error (rad)", "yaw_std", "0.006"),
            ],
        ),
        (
            "rolling",
            "roll",
            [
                ("box rotation (deg)", "rotation_deg", "90 (0 → π/2)"),
                ("roll step, with approach (s)", "roll_s", "—"),
                ("success (share of seeds)", "success", "yes"),
            ],
        ),
        (
            "drag then roll",
            "drag_then_roll",
            [
                ("free flight: take-off + move (s)", "free_s", "11"),
                ("drag step, with approach (s)", "drag_s", "5.5"),
                ("roll step, with approach (s)", "roll_s", "—"),
                ("box rotation (deg)", "rotation_deg", "90"),
                ("success (share of seeds)", "success", "yes"),
            ],
        ),
    ]
    print(f"{'experiment':<16} {'figure':<34} {'paper':>14} {'ours (median)':>14}")
    for experiment, mission, figures in rows:
        flights = [fly(mission, seed) for seed in seeds]
        for flight in flights:
            flight["free_s"] = flight.get("takeoff_s", 0.0) + flight.get("move_s", 0.0)
        for label, key, paper in figures:
            values = [flight.get(key, math.nan) for flight in flights]
            # A median of pass/fail flags says "yes" over 2 failures in 5: the share instead.
            ours = statistics.fmean(values) if key == "success" else statistics.median(values)
            print(f"{experiment:<16} {label:<34} {paper:>14} {ours:>14.3f}")
    print(f"({len(seeds)} seeds; mocap noise 1 mm, latency 10 ms; errors from ground truth)")


if __name__ == "__main__":
    main()
