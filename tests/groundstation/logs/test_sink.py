"""LogSink: the station's reports packed as they are, and turned into the very messages the
telemetry encoder makes of them, by a copy of the encoder as the log process gets it."""

from __future__ import annotations

import asyncio
import math
import pickle
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from drivers.sim import SimBackend
from groundstation.logs.messages import Message, TelemetryEncoder
from groundstation.logs.sink import LogSink, TelemetryTranslator
from groundstation.mission import load_mission
from groundstation.mission.plan import build_plan
from groundstation.reports import TickReport, Transition
from groundstation.station import Station
from tests.groundstation.logs.test_messages import _encoder, _report, _status

MISSIONS = Path(__file__).resolve().parents[3] / "missions"


class CapturingPipe:
    """Keeps what the sink would send to the log process."""

    failed = 0

    def __init__(self) -> None:
        self.payloads: list[bytes] = []

    def submit_report(self, payload: bytes) -> None:
        self.payloads.append(payload)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["hover", "roll"])
def test_packed_reports_become_exactly_the_encoders_messages(name: str) -> None:
    """Every tick and transition of a whole flight (the roll: a tip, a face rolled, the cable
    pressed; the hover: the free catenary), packed by the sink and translated by an unpickled
    copy of a fresh encoder, gives the same messages, float for float, as the encoder given
    the station's own objects."""
    mission = load_mission(MISSIONS / f"{name}.yaml").mission
    backend = SimBackend(mission, seed=1, speed=None)
    station = Station(mission, backend.fleet, backend.mocap)
    pipe = CapturingPipe()
    sink = LogSink(pipe)  # type: ignore[arg-type]
    reports: list[TickReport | Transition] = []
    for subscribers, record in (
        (station.tick_subscribers, sink.on_tick),
        (station.transition_subscribers, sink.on_transition),
    ):
        subscribers.append(reports.append)
        subscribers.append(record)
    try:
        asyncio.run(station.run())
    finally:
        backend.close()
    direct = TelemetryEncoder(mission, station.plan)
    expected: list[Message] = []
    for report in reports:
        if isinstance(report, TickReport):
            expected += direct.tick(report, report.box, report.contact, report.in_contact)
        else:
            expected += direct.transition(report)
    translator = TelemetryTranslator(TelemetryEncoder(mission, station.plan))
    translator = pickle.loads(pickle.dumps(translator))
    translated = [message for payload in pipe.payloads for message in translator.messages(payload)]

    assert len(pipe.payloads) == len(reports) > 1000
    assert sum(1 for topic, _, _ in expected if topic == "/scene") > 100
    assert translated == expected
    assert sink.failed == 0


def test_a_report_that_cannot_be_packed_is_counted_and_the_flight_goes_on(
    caplog: pytest.LogCaptureFixture,
) -> None:
    pipe = CapturingPipe()
    sink = LogSink(pipe)  # type: ignore[arg-type]
    sink.on_tick(object())  # type: ignore[arg-type]
    sink.on_tick(object())  # type: ignore[arg-type]
    assert pipe.payloads == [] and sink.failed == 2
    assert len([r for r in caplog.records if "could not be packed" in r.getMessage()]) == 1


def test_numpy_scalars_from_a_driver_are_packed_as_numbers() -> None:
    """A real driver may hand over ``np.float64`` (a battery voltage, a thrust) or a NaN:
    the report still packs, and its messages are those of the station's own objects."""
    status = replace(_status(), battery_v=np.float64(3.7), thrust_n=np.float64(math.nan))
    report = replace(
        _report(statuses={"cf1": status, "cf2": _status()}, compute_ms=np.float64(0.25)),
        faces_rolled=np.int64(1),
        held=np.bool_(False),
    )
    pipe = CapturingPipe()
    LogSink(pipe).on_tick(report)  # type: ignore[arg-type]
    translator = TelemetryTranslator(_encoder())
    assert translator.messages(pipe.payloads[0]) == _encoder().tick(report, None, None, False)


UNPICKLE_IN_A_FRESH_PROCESS = """
import pickle, sys
translator = pickle.loads(sys.stdin.buffer.read())
loaded = [name for name in sys.argv[1:] if name in sys.modules]
print(" ".join(loaded))
"""


@pytest.mark.parametrize("name", ["drag_semicircle", "roll"])
def test_the_log_process_takes_the_translator_without_the_station_or_the_mission_schema(
    name: str,
) -> None:
    # As the log process gets it with OPEN: before, unpickling it imported the station, the
    # state machine and pydantic's mission models, ~0.25 s of CPU at the start of each flight.
    mission = load_mission(MISSIONS / f"{name}.yaml").mission
    translator = TelemetryTranslator(TelemetryEncoder(mission, build_plan(mission)))
    heavy = ["groundstation.station", "groundstation.state_machine", "groundstation.mission"]
    heavy += ["pydantic", "yaml", "pybullet", "drivers"]
    done = subprocess.run(
        [sys.executable, "-c", UNPICKLE_IN_A_FRESH_PROCESS, *heavy],
        input=pickle.dumps(translator),
        capture_output=True,
        cwd=MISSIONS.parent,
        timeout=120,
        check=True,
    )
    assert done.stdout.decode().split() == []
