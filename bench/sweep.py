"""Sweep throughput: flights per minute with 1 worker and with every core, and the scaling
efficiency (flights per minute with N workers / N × with 1), median of several runs.

    python bench/sweep.py [--flights 4] [--runs 3]

Each run flies the same small --vary sweep of the short test hover (tests/groundstation/sweep/
short_hover.yaml) through `catenary sweep`'s own run loop on a LocalPool. Prints a table.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from groundstation.sweep.loader import vary_sweep
from groundstation.sweep.pools import LocalPool, default_workers
from groundstation.sweep.run import run_sweep

MISSION = Path(__file__).parents[1] / "tests" / "groundstation" / "sweep" / "short_hover.yaml"


def flights_per_minute(workers: int, flights: int) -> float:
    """One sweep of ``flights`` flights on ``workers`` slots; flights per wall minute."""
    sweep = vary_sweep(str(MISSION), ["surface.friction=0.5"], flights)
    pool = LocalPool(workers)
    with tempfile.TemporaryDirectory() as out:
        start = time.monotonic()
        try:
            run_sweep(sweep, Path(out), pool)
        finally:
            pool.close()
        return flights / (time.monotonic() - start) * 60.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--flights", type=int, default=4)
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    cores = default_workers()
    rates = {
        workers: statistics.median(
            flights_per_minute(workers, args.flights) for _ in range(args.runs)
        )
        for workers in sorted({1, cores})
    }
    print(f"| workers | flights/min (median of {args.runs}) | scaling efficiency |")
    print("|---|---|---|")
    for workers, rate in rates.items():
        print(f"| {workers} | {rate:.1f} | {rate / (workers * rates[1]):.0%} |")


if __name__ == "__main__":
    main()
