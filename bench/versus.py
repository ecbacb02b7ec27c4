"""Whole missions from the command line, this checkout against another, side by side.

This virtual machine's speed drifts by ±20 % within an hour and about twofold between days,
so a table of one day says little against a table of another. This bench runs
``catenary fly MISSION --headless --speed max --quiet --log ...`` from both checkouts in turns
(A B A B ...), each its own missions and code (``PYTHONPATH``), and takes the ratio of wall
times pair by pair: a drift slower than one pair cancels out.

Run: python bench/versus.py OTHER_CHECKOUT [--runs 5] [--missions a,b]. Prints a table;
not a test.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MISSIONS = ("hover", "drag_semicircle", "roll", "drag_then_roll")


def fly_s(checkout: Path, mission: str, log: Path) -> float:
    """Wall time of one flight of ``mission`` by the code of ``checkout`` (s)."""
    environment = dict(os.environ, PYTHONPATH=str(checkout))
    command = [sys.executable, "-m", "groundstation.cli", "fly"]
    command += [str(checkout / "missions" / f"{mission}.yaml"), "--headless", "--speed", "max"]
    command += ["--quiet", "--log", str(log)]
    start = time.perf_counter()
    subprocess.run(command, cwd=checkout, env=environment, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("other", type=Path, help="the checkout to compare with (B)")
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--missions", default=",".join(MISSIONS))
    arguments = parser.parse_args()
    other = arguments.other.resolve()
    print(f"{'mission':<16} {'A s':>7} {'B s':>7} {'A/B':>6}   (A: {ROOT.name}, B: {other})")
    with tempfile.TemporaryDirectory() as folder:
        log = Path(folder) / "flight.mcap"
        for mission in arguments.missions.split(","):
            fly_s(ROOT, mission, log), fly_s(other, mission, log)  # warm-up, not counted
            pairs = [
                (fly_s(ROOT, mission, log), fly_s(other, mission, log))
                for _ in range(arguments.runs)
            ]
            a = statistics.median(pair[0] for pair in pairs)
            b = statistics.median(pair[1] for pair in pairs)
            ratio = statistics.median(pair[0] / pair[1] for pair in pairs)
            print(f"{mission:<16} {a:>7.2f} {b:>7.2f} {ratio:>6.2f}")
    print(
        f"(medians of {arguments.runs} pairs run in turns; A/B is the median of the pairs' ratios)"
    )


if __name__ == "__main__":
    main()
