"""A long hover of the real station in the kinematic lab, printing its heap once a minute.

Run as a child process by ``test_soak.py`` (``python -m``, with ``PYTHONMALLOC=malloc`` so that
every Python allocation goes through malloc too, whose in-use bytes glibc's ``mallinfo2``
reports without slowing the flight the way tracemalloc would, ~5×). The station flies
``missions/hover.yaml`` with its hold step stretched, with the flight log sink writing an MCAP
file and the progress printer subscribed as in ``catenary fly``. One JSON line per simulated
minute, once the log threads have caught up: ``{"minute": ..., "heap_bytes": ...}``; a last
line with the outcome, ticks and dropped log messages.
"""

from __future__ import annotations

import asyncio
import ctypes
import gc
import json
import sys
import time
from pathlib import Path

from groundstation.flight import ProgressPrinter, open_log
from groundstation.mission import load_mission
from groundstation.mission.schema import HoldStep
from groundstation.reports import TickReport
from groundstation.station import Station
from tests.groundstation.kinematic_lab import KinematicFleet, KinematicMocap

HOVER = Path(__file__).resolve().parents[2] / "missions" / "hover.yaml"


class _MallInfo2(ctypes.Structure):
    _fields_ = [
        (name, ctypes.c_size_t)
        for name in (
            "arena",
            "ordblks",
            "smblks",
            "hblks",
            "hblkhd",
            "usmblks",
            "fsmblks",
            "uordblks",
            "fordblks",
            "keepcost",
        )
    ]


def heap_in_use_bytes() -> int:
    """Bytes malloc has handed out and not had back (all arenas and mmapped blocks)."""
    libc = ctypes.CDLL(None)
    libc.mallinfo2.restype = _MallInfo2
    info = libc.mallinfo2()
    return int(info.uordblks + info.hblkhd)


def main(hold_s: float, log_path: str) -> None:
    """Fly the hover with a ``hold_s`` hold, logging to ``log_path``; print the samples."""
    mission = load_mission(HOVER).mission
    plan = tuple(
        step.model_copy(update={"duration_s": hold_s}) if isinstance(step, HoldStep) else step
        for step in mission.plan
    )
    mission = mission.model_copy(update={"plan": plan})
    fleet = KinematicFleet(mission)
    station = Station(mission, fleet, KinematicMocap(mission, fleet))
    printer = ProgressPrinter(len(station.plan), quiet=True)
    station.transition_subscribers.append(printer.transition)
    station.tick_subscribers.append(printer.tick)
    sink = open_log(Path(log_path), mission, station.plan, HOVER)
    station.transition_subscribers.append(sink.on_transition)
    station.tick_subscribers.append(sink.on_tick)
    next_minute = [0]

    def sample(report: TickReport) -> None:
        if report.frame.time_s >= 60.0 * next_minute[0]:
            # The station outpaces the log's process here (no real-time pacing): let the
            # pipe take the station's buffer, so the sample holds no backlog. (What the log
            # process holds is in its own heap, not measured here.)
            sink.flush()
            while sink.pending:
                time.sleep(0.01)
                sink.flush()
            gc.collect()
            line = {"minute": next_minute[0], "heap_bytes": heap_in_use_bytes()}
            print(json.dumps(line), flush=True)
            next_minute[0] += 1

    station.tick_subscribers.append(sample)
    result = asyncio.run(station.run())
    stats = sink.close(result.metrics)
    end = {
        "outcome": result.outcome.value,
        "ticks": result.metrics.ticks,
        "dropped": stats.dropped + stats.rejected + sink.failed,
    }
    print(json.dumps(end), flush=True)


if __name__ == "__main__":
    main(float(sys.argv[1]), sys.argv[2])
