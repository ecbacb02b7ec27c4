"""Tick compute time and missed frames of the station over whole missions.

Each shipped mission is flown in the simulated lab at full speed (median of several runs),
and drag_semicircle once more paced to the wall clock, where a frame the station is still busy
with when the next is due counts as missed. The tick's compute time excludes the simulator's
physics (on a real lab that runs elsewhere). Goal: p99 <= 1 ms (the frame budget is 8.3 ms),
no missed frames in real time.

Run: python bench/tick.py [--runs N] [--no-realtime]. Prints a table; not a test.
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
from pathlib import Path

from drivers.sim import SimBackend
from groundstation.mission import load_mission
from groundstation.station import Station
from groundstation.stream_stats import BinnedPercentiles

MISSIONS = Path(__file__).resolve().parent.parent / "missions"
NAMES = ("hover", "drag_semicircle", "roll", "drag_then_roll")


def fly(name: str, speed: float | None, seed: int) -> tuple[BinnedPercentiles, int]:
    """Tick compute times (ms, as the recorder's histogram) and missed frames of one flight."""
    mission = load_mission(MISSIONS / f"{name}.yaml").mission
    backend = SimBackend(mission, seed=seed, speed=speed)
    try:
        station = Station(mission, backend.fleet, backend.mocap)
        result = asyncio.run(station.run())
    finally:
        backend.close()
    return station.recorder.compute_ms, result.metrics.missed_ticks


def _known(value: float | None) -> float:
    """A statistic of a flight that ticked (every flight does)."""
    if value is None:
        raise SystemExit("error: bench/tick.py: a flight recorded no ticks")
    return value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--no-realtime", action="store_true")
    args = parser.parse_args()
    print(
        f"{'mission':<16} {'speed':>8} {'ticks':>6} {'p50 ms':>7} {'p99 ms':>7} "
        f"{'max ms':>7} {'missed':>7}"
    )
    cases = [(name, None) for name in NAMES]
    if not args.no_realtime:
        cases.append(("drag_semicircle", 1.0))
    for name, speed in cases:
        runs = [fly(name, speed, seed) for seed in range(args.runs if speed is None else 1)]
        p50 = statistics.median(_known(ms.percentile(50.0)) for ms, _ in runs)
        p99 = statistics.median(_known(ms.percentile(99.0)) for ms, _ in runs)
        worst = statistics.median(_known(ms.maximum) for ms, _ in runs)
        missed = max(m for _, m in runs)
        label = "max" if speed is None else "realtime"
        print(
            f"{name:<16} {label:>8} {runs[0][0].count:>6} {p50:>7.3f} {p99:>7.3f} "
            f"{worst:>7.2f} {missed:>7}"
        )
    print(f"(median of {args.runs} runs at max speed; 1 run in real time)")


if __name__ == "__main__":
    main()
