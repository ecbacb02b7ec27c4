"""Falling behind real time is said while flying, and catching up again."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from drivers.sim import SimBackend
from groundstation.lateness import CLEAR_SHARE, WARN_SHARE, WINDOW_TICKS, MissedFramesWatch
from groundstation.mission import load_mission
from groundstation.mocap.source import MocapSource
from groundstation.station import Outcome, Station
from groundstation.types import MocapFrame

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def test_a_few_missed_frames_are_not_worth_a_warning() -> None:
    watch = MissedFramesWatch()
    words = [watch.update(1 if tick % 50 == 0 else 0) for tick in range(10 * WINDOW_TICKS)]
    assert words == [None] * len(words)  # 2 % missed
    assert watch.share == pytest.approx(0.02, abs=0.005)


def test_falling_behind_warns_once_then_says_when_it_keeps_up_again() -> None:
    watch = MissedFramesWatch()
    said = []
    for tick in range(3 * WINDOW_TICKS):  # one frame missed every 8 ticks: 12.5 %
        if (words := watch.update(1 if tick % 8 == 0 else 0)) is not None:
            said.append((tick, words))
    assert len(said) == 1 and watch.behind
    tick, words = said[0]
    assert tick == WINDOW_TICKS - 1  # as soon as the window is full
    assert words.startswith("falling behind real time: 12 % of the frames of the last 2 s")
    for tick in range(2 * WINDOW_TICKS):
        if (words := watch.update(0)) is not None:
            said.append((tick, words))
    assert len(said) == 2 and not watch.behind
    assert said[1][1].startswith("keeping up again")
    assert watch.share < CLEAR_SHARE < WARN_SHARE


class _LateMocap(MocapSource):
    """The simulated mocap, with one frame in ``every`` counted missed (a busy station)."""

    def __init__(self, inner: MocapSource, every: int) -> None:
        self._inner, self._every, self._frames = inner, every, 0

    async def next_frame(self) -> MocapFrame:
        self._frames += 1
        if self._frames % self._every == 0:
            self.missed_frames += 1
        return await self._inner.next_frame()

    async def close(self) -> None:
        await self._inner.close()


@pytest.mark.slow
def test_a_flight_that_falls_behind_says_so_while_flying_and_in_its_figures() -> None:
    mission = load_mission(MISSIONS / "hover.yaml").mission
    backend = SimBackend(mission, seed=1, speed=None)
    try:
        station = Station(mission, backend.fleet, _LateMocap(backend.mocap, every=5))
        transitions = []
        station.transition_subscribers.append(transitions.append)
        result = asyncio.run(station.run())
    finally:
        backend.close()
    assert result.outcome is Outcome.COMPLETED
    warnings = [t for t in transitions if t.reason.startswith("falling behind real time")]
    assert len(warnings) == 1 and warnings[0].warning
    assert warnings[0].time_s < 3.0  # said in flight, within the first window
    metrics = result.metrics
    assert metrics.missed_ticks == pytest.approx(metrics.ticks / 5, rel=0.02)  # 1 a 5 ticks
