"""The in-process simulated lab as a mocap source: pacing and the frames a busy station misses."""

from __future__ import annotations

import asyncio
import time
from typing import Any

import pytest

from drivers.sim import SimMocap
from sim.mocap import MocapFrame

RATE_HZ = 120.0


class InstantLab:
    """A lab whose frames cost nothing to make (frame k captured at k / rate, no bodies): the
    pacing is tested, not how fast PyBullet steps (with the cable lying on the floor, a loaded
    2-core machine steps it barely faster than real time, too slow to catch up a pause)."""

    def __init__(self) -> None:
        self.index = -1

    @property
    def time_s(self) -> float:
        return self.index / RATE_HZ

    def step_to_next_frame(self) -> MocapFrame:
        self.index += 1
        return MocapFrame(self.index, self.time_s, {})


@pytest.mark.slow  # 5 s of real time
def test_a_busy_station_misses_the_frames_due_meanwhile_each_counted_once():
    lab: Any = InstantLab()
    mocap = SimMocap(lab, speed=1.0)
    before_pause, after_pause, pause_s = 30, 600, 0.5  # 5 s after: time to catch up

    async def consume() -> tuple[float, int, int]:
        # Timed from the first frame, which sets the pace.
        first = (await mocap.next_frame()).index
        start = time.perf_counter()
        for _ in range(before_pause - 1):
            await mocap.next_frame()
        before = mocap.missed_frames
        time.sleep(pause_s)  # the station stuck for 60 frame periods
        for _ in range(after_pause):
            frame = await mocap.next_frame()
        return time.perf_counter() - start, before, frame.index - first

    elapsed_s, before, frames = asyncio.run(consume())
    missed = mocap.missed_frames - before
    # Every frame due during the pause came late; no frame is missed twice, so no more than
    # were delivered after it. The source then catches up: real time is kept.
    assert pause_s * RATE_HZ <= missed <= after_pause
    assert elapsed_s == pytest.approx(frames / RATE_HZ, abs=0.05)


def test_the_first_frame_sets_the_clock_and_is_not_late():
    # It counted as missed in every flight against the clock: the lateness was measured a
    # moment after the clock was set from it.
    lab: Any = InstantLab()
    mocap = SimMocap(lab, speed=1.0)

    async def first_frames() -> list[int]:
        counts = []
        for _ in range(3):  # the next two are due 8.3 and 16.7 ms on: the source waits
            await mocap.next_frame()
            counts.append(mocap.missed_frames)
        return counts

    assert asyncio.run(first_frames()) == [0, 0, 0]
