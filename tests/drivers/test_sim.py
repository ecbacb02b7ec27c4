"""The in-process simulated lab as a mocap source: pacing and the frames a busy station misses."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

import pytest

from drivers.sim import SimBackend
from groundstation.mission import load_mission

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


@pytest.mark.slow
def test_a_busy_station_misses_the_frames_due_meanwhile_each_counted_once():
    mission = load_mission(MISSIONS / "hover.yaml").mission
    rate_hz = mission.mocap.rate_hz
    backend = SimBackend(mission, seed=1, speed=1.0)
    before_pause, after_pause, pause_s = 30, 600, 0.5  # 5 s after: time to catch up

    async def consume() -> tuple[float, int, int]:
        # Timed from the first frame, which sets the pace (building it, the lab's first steps,
        # is not part of it: under load that alone took 0.1 s).
        first = (await backend.mocap.next_frame()).index
        start = time.perf_counter()
        for _ in range(before_pause - 1):
            await backend.mocap.next_frame()
        before = backend.mocap.missed_frames
        time.sleep(pause_s)  # the station stuck for 60 frame periods
        for _ in range(after_pause):
            frame = await backend.mocap.next_frame()
        return time.perf_counter() - start, before, frame.index - first

    try:
        elapsed_s, before, frames = asyncio.run(consume())
    finally:
        backend.close()
    missed = backend.mocap.missed_frames - before
    # Every frame due during the pause came late; no frame is missed twice, so no more than
    # were delivered after it. The source then catches up: real time is kept.
    assert pause_s * rate_hz <= missed <= after_pause
    assert elapsed_s == pytest.approx(frames / rate_hz, abs=0.05)
