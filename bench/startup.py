"""Start-up of `catenary`: wall time from starting the command to its first line on stdout.

Each command is started as a user starts it, in a fresh interpreter (``python -m
groundstation.cli``, what the ``catenary`` script runs), and killed once its first line has
arrived: a flight is not flown. ``fly`` says what is about to fly once the mission is loaded and
checked; ``check`` prints its first line once the mission is loaded and checked, too;
``--version`` prints its only line. Median of several runs, with the fastest and slowest.
Goal: <= 0.3 s to the first line.

Run: python bench/startup.py [--runs N]. Prints a table; not a test.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = {
    "fly --headless --speed max": [
        "fly", "missions/drag_semicircle.yaml", "--headless", "--speed", "max",
        "--log", "{folder}/flight.mcap",
    ],
    "check": ["check", "missions/drag_semicircle.yaml"],
    "--version": ["--version"],
}  # fmt: skip
"""Each command's arguments; ``{folder}`` is a temporary folder (for fly's log)."""


def first_line_s(argv: list[str]) -> tuple[float, str]:
    """Seconds from starting ``catenary ARGV`` to its first line on stdout, and that line."""
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        process = subprocess.Popen(
            [sys.executable, "-m", "groundstation.cli", *(a.format(folder=folder) for a in argv)],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        assert process.stdout is not None
        with process.stdout:
            line = process.stdout.readline()
            elapsed = time.perf_counter() - start
            process.kill()
            process.wait()
    if not line:
        raise SystemExit(f"catenary {' '.join(argv)} printed nothing on stdout")
    return elapsed, line.rstrip("\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    print(f"{'command':<28} {'median s':>8} {'min s':>6} {'max s':>6}  first line")
    for name, argv in COMMANDS.items():
        runs = [first_line_s(argv) for _ in range(args.runs)]
        times = [elapsed for elapsed, _ in runs]
        print(
            f"{name:<28} {statistics.median(times):>8.3f} {min(times):>6.3f} "
            f"{max(times):>6.3f}  {runs[0][1][:60]}",
            flush=True,
        )
    print(f"(median of {args.runs} runs; missions/drag_semicircle.yaml for fly and check)")


if __name__ == "__main__":
    main()
