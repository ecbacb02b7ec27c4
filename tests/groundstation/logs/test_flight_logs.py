"""Logs of real flights: every shipped mission, recorded by the station, renders a report."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest
from mcap.reader import make_reader

from drivers.sim import SimBackend
from groundstation.flight import open_log
from groundstation.logs.reader import FlightLog
from groundstation.logs.report import write_report
from groundstation.mission import load_mission
from groundstation.station import Station

pytestmark = pytest.mark.slow

MISSIONS = Path(__file__).resolve().parents[3] / "missions"


@pytest.mark.parametrize("name", ["hover", "drag_semicircle", "roll", "drag_then_roll"])
def test_each_shipped_mission_logs_and_reports(name: str, tmp_path: Path) -> None:
    mission_file = MISSIONS / f"{name}.yaml"
    mission = load_mission(mission_file).mission
    backend = SimBackend(mission, seed=3, speed=None)
    log_path = tmp_path / f"{name}.mcap"
    try:
        station = Station(mission, backend.fleet, backend.mocap)
        sink = open_log(log_path, mission, station.plan, mission_file)
        station.tick_subscribers.append(sink.on_tick)
        station.transition_subscribers.append(sink.on_transition)
        result = asyncio.run(station.run())
    finally:
        backend.close()
    stats = sink.close(result.metrics)
    assert stats.dropped == stats.rejected == sink.dropped == 0
    with log_path.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        topics = {channel.topic for channel in summary.channels.values()}
        stored = {record.name: record.metadata for record in reader.iter_metadata()}
        attachments = [a.name for a in reader.iter_attachments()]
    assert {"/tf", "/scene", "/log", "/cf1/state", "/station/tick", "/station/phase"} <= topics
    assert json.loads(stored["metrics"]["json"])["success"] is True
    assert stored["flight"]["mission"] == name and attachments == ["mission.yaml"]
    with FlightLog(log_path) as log:
        ticks = sum(1 for _ in log.messages(topics=["/station/tick"]))
    assert ticks == result.metrics.ticks
    written = write_report(log_path, tmp_path / "report")
    assert {p.name for p in written} >= {"positions.png", "xy_path.png", "metrics.json"}
    assert all(p.stat().st_size > 1000 for p in written)
