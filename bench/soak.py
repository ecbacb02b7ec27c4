"""Memory and missed frames over a long real-time hover in the simulated lab.

The hover mission's hold step is stretched to ``--minutes`` and flown paced to the wall clock
(``--speed realtime``), with the flight log written as ``catenary fly`` does. Every 10 s the
resident set size (RSS, from /proc/PID/statm) of the station's process and of its log's
process together is sampled; the table shows it with
the frames missed in each interval. At the end: the RSS growth, the least-squares slope after
``--warm-up`` minutes (goal <= 0.05 MB/min: flat over a flight of hours), and the share of
frames missed over the whole flight. Linux only (/proc).

Run: python bench/soak.py [--minutes 5] [--warm-up 1] [--seed 0]. Prints a table; not a test.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drivers.sim import SimBackend
from groundstation.flight import open_log
from groundstation.mission import load_mission
from groundstation.mission.schema import HoldStep
from groundstation.reports import TickReport
from groundstation.station import Station

HOVER = Path(__file__).resolve().parent.parent / "missions" / "hover.yaml"
SAMPLE_PERIOD_S = 10.0
_PAGE_BYTES = os.sysconf("SC_PAGE_SIZE")


def rss_mb(*processes: int | str) -> float:
    """The processes' resident set sizes, added up (MB)."""
    total = 0
    for process in processes:
        with open(f"/proc/{process}/statm") as statm:
            total += int(statm.read().split()[1])
    return total * _PAGE_BYTES / 1e6


@dataclass(frozen=True, slots=True)
class Sample:
    """One sample: flight time (min), RSS (MB), ticks and missed frames so far."""

    minute: float
    rss_mb: float
    ticks: int
    missed: int


def fly(minutes: float, seed: int, log_dir: Path) -> tuple[list[Sample], str]:
    """Hover ``minutes`` in real time; the samples and how the flight ended."""
    mission = load_mission(HOVER).mission
    plan = tuple(
        step.model_copy(update={"duration_s": 60.0 * minutes})
        if isinstance(step, HoldStep)
        else step
        for step in mission.plan
    )
    mission = mission.model_copy(update={"plan": plan})
    backend = SimBackend(mission, seed=seed, speed=1.0)
    samples: list[Sample] = []
    try:
        station = Station(mission, backend.fleet, backend.mocap)
        sink = open_log(log_dir / "soak.mcap", mission, station.plan, HOVER)
        station.transition_subscribers.append(sink.on_transition)
        station.tick_subscribers.append(sink.on_tick)
        ticks = 0

        def sample(report: TickReport) -> None:
            nonlocal ticks
            ticks += 1
            if report.frame.time_s >= SAMPLE_PERIOD_S * len(samples):
                rss = rss_mb("self", sink.log_process_id)
                row = Sample(report.frame.time_s / 60.0, rss, ticks, backend.mocap.missed_frames)
                samples.append(row)
                _print_row(row, samples[-2] if len(samples) > 1 else None)

        station.tick_subscribers.append(sample)
        result = asyncio.run(station.run())
        sink.close(result.metrics)
    finally:
        backend.close()
    return samples, f"{result.outcome.value}: {result.reason}"


def _print_row(row: Sample, previous: Sample | None) -> None:
    ticks = row.ticks - (previous.ticks if previous else 0)
    missed = row.missed - (previous.missed if previous else 0)
    share = 100.0 * missed / ticks if ticks else 0.0
    print(f"{row.minute:>8.2f} {row.rss_mb:>9.2f} {missed:>7} {share:>8.2f}", flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=5.0, help="hold time (min)")
    parser.add_argument("--warm-up", type=float, default=1.0, help="left out of the slope (min)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if not args.minutes > 0 or not 0 <= args.warm_up < args.minutes:
        print(
            "error: bench/soak.py: need --minutes > 0 and 0 <= --warm-up < --minutes",
            file=sys.stderr,
        )
        return 2
    print(f"{'min':>8} {'RSS MB':>9} {'missed':>7} {'missed %':>8}")
    try:
        with tempfile.TemporaryDirectory() as log_dir:
            samples, ending = fly(args.minutes, args.seed, Path(log_dir))
    except KeyboardInterrupt:
        print("error: bench/soak.py: interrupted", file=sys.stderr)
        return 130
    kept = [s for s in samples if s.minute >= args.warm_up]
    slope = float("nan")
    if len(kept) >= 2:
        slope = float(np.polyfit([s.minute for s in kept], [s.rss_mb for s in kept], 1)[0])
    last = samples[-1]
    print(ending)
    print(
        f"RSS {samples[0].rss_mb:.2f} -> {last.rss_mb:.2f} MB; growth after {args.warm_up:g} min: "
        f"{slope:.3f} MB/min (goal <= 0.05); missed frames {last.missed} of {last.ticks} "
        f"({100.0 * last.missed / max(last.ticks, 1):.2f} %)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
