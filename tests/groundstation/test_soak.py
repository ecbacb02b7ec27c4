"""Soak: half an hour of simulated hover leaves the station's memory flat.

The real station (estimator, safety monitor, state machine, recorder, progress printer and the
flight log's sink and process) flies 30 simulated minutes in the kinematic lab at 120 Hz, in a
child process whose heap is sampled once a simulated minute (see ``soak_flight.py``). The
process writing the log is not sampled: unpaced, it runs a backlog that depends on the
machine's load (its resident size grew 0.02 MB a minute here, 0.18 under a CPU hog); the
writer's memory per chunk has its own test, and ``bench/soak.py`` samples both processes in
real time. After a
5-minute warm-up the least-squares growth must stay under 0.05 MB a minute — the goal for a
flight of hours; the per-tick metric lists the recorder used to keep grew it by ~0.5 MB a
minute in a hover, and the MCAP writer's message indexes by ~0.1 MB.
"""

from __future__ import annotations

import ctypes
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
HOLD_S = 30 * 60.0
WARM_UP_MIN = 5
GOAL_MB_PER_MIN = 0.05


def growth_mb_per_min(minutes: list[int], heap_bytes: list[int]) -> float:
    """Least-squares slope of the heap over the minutes (MB per minute)."""
    slope, _ = np.polyfit(np.array(minutes, dtype=float), np.array(heap_bytes) / 1e6, 1)
    return float(slope)


@pytest.mark.slow
@pytest.mark.skipif(
    not sys.platform.startswith("linux") or not hasattr(ctypes.CDLL(None), "mallinfo2"),
    reason="needs glibc's mallinfo2",
)
def test_half_an_hour_of_hover_keeps_memory_flat(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONMALLOC": "malloc"}
    child = subprocess.run(
        [
            sys.executable,
            "-m",
            "tests.groundstation.soak_flight",
            str(HOLD_S),
            str(tmp_path / "soak.mcap"),
        ],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=1800,
        check=False,
    )
    assert child.returncode == 0, child.stderr[-2000:]
    lines = [json.loads(line) for line in child.stdout.splitlines()]
    samples = [line for line in lines if "minute" in line]
    end = lines[-1]

    assert end["outcome"] == "completed"
    assert end["ticks"] > HOLD_S * 120
    assert end["dropped"] == 0
    assert len(samples) >= 30
    kept = [s for s in samples if s["minute"] >= WARM_UP_MIN]
    minutes = [s["minute"] for s in kept]
    growth = growth_mb_per_min(minutes, [s["heap_bytes"] for s in kept])
    assert growth < GOAL_MB_PER_MIN, f"the heap grew {growth:.3f} MB per simulated minute"
