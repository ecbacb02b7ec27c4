"""Logs of real flights: every shipped mission, recorded by the station, renders a report whose
figures are the station's own, and a wait on the ground before the start dilutes none."""

from __future__ import annotations

import asyncio
import json
import os
import signal
from pathlib import Path

import pytest
from mcap.reader import make_reader

from drivers.sim import SimBackend
from groundstation import cli
from groundstation.cli import MCAP_MAGIC
from groundstation.dashboard.replay import ReplayModel
from groundstation.flight import open_log
from groundstation.logs.info import format_info, log_info
from groundstation.logs.reader import FlightLog
from groundstation.logs.report import write_report
from groundstation.logs.sink import LogSink
from groundstation.mission import load_mission
from groundstation.reports import TickReport
from groundstation.station import FlightResult, Station

pytestmark = pytest.mark.slow

MISSIONS = Path(__file__).resolve().parents[3] / "missions"


def fly_logged(name: str, tmp_path: Path, start_after_s: float | None = None):
    """Fly a shipped mission in the simulated lab with its log; waits ``start_after_s`` on
    the ground for the start when given. Returns the result and the log's path."""
    mission_file = MISSIONS / f"{name}.yaml"
    mission = load_mission(mission_file).mission
    backend = SimBackend(mission, seed=3, speed=None)
    log_path = tmp_path / f"{name}.mcap"
    try:
        station = Station(
            mission, backend.fleet, backend.mocap, wait_for_start=start_after_s is not None
        )

        def start(report: TickReport) -> None:
            if start_after_s is not None and report.frame.time_s >= start_after_s:
                station.request_start()

        sink = open_log(log_path, mission, station.plan, mission_file)
        station.tick_subscribers.append(start)
        station.tick_subscribers.append(sink.on_tick)
        station.transition_subscribers.append(sink.on_transition)
        result = asyncio.run(station.run())
    finally:
        backend.close()
    stats = sink.close(result.metrics)
    assert stats.dropped == stats.rejected == sink.failed == 0
    return result, log_path


def assert_one_truth(result: FlightResult, log_path: Path, report: dict) -> None:
    """The summary's figures (the station's metrics), the report's recomputed from the log and
    what `log info` says agree on ticks, missed frames, duration, phases and the tip."""
    station = result.metrics.to_json_dict()
    for key in ("ticks", "missed_ticks", "success", "box_faces_rolled"):
        assert report[key] == station[key], key
    for key in ("duration_s", "box_tilt_max_rad", "box_position_error_rms_m"):
        assert report[key] == pytest.approx(station[key], abs=1e-6), key
    assert [p["name"] for p in report["phases"]] == [p["name"] for p in station["phases"]]
    for ours, theirs in zip(report["phases"], station["phases"], strict=True):
        assert ours["start_s"] == pytest.approx(theirs["start_s"], abs=1e-6)
        assert ours["end_s"] == pytest.approx(theirs["end_s"], abs=1e-6)
    info = log_info(log_path)
    assert info.duration_s == pytest.approx(station["duration_s"], abs=1e-6)
    with FlightLog(log_path) as log:
        in_flight = [m for m in log.messages(["/station/tick"]) if m.data["in_flight"]]
        assert len(in_flight) == station["ticks"]
        assert sum(m.data["missed"] for m in in_flight) == station["missed_ticks"]


@pytest.mark.parametrize("name", ["hover", "drag_semicircle", "roll", "drag_then_roll"])
def test_each_shipped_mission_logs_and_reports(name: str, tmp_path: Path) -> None:
    result, log_path = fly_logged(name, tmp_path)
    with log_path.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        topics = {channel.topic for channel in summary.channels.values()}
        stored = {record.name: record.metadata for record in reader.iter_metadata()}
        attachments = [a.name for a in reader.iter_attachments()]
    assert {"/tf", "/scene", "/log", "/cf1/state", "/station/tick", "/station/phase"} <= topics
    assert json.loads(stored["metrics"]["json"])["success"] is True
    assert stored["flight"]["mission"] == name and attachments == ["mission.yaml"]
    written = write_report(log_path, tmp_path / "report")
    assert {p.name for p in written} >= {"positions.png", "xy_path.png", "metrics.json"}
    assert all(p.stat().st_size > 1000 for p in written)
    assert_one_truth(result, log_path, json.loads((tmp_path / "report/metrics.json").read_text()))


def test_a_wait_for_start_is_logged_but_counts_in_no_figure(tmp_path: Path) -> None:
    wait_s = 3.0
    result, log_path = fly_logged("hover", tmp_path, start_after_s=wait_s)
    phases = result.metrics.phases
    assert phases[0].start_s == 0.0  # the flight's own clock: from the start
    report = json.loads(write_report(log_path, tmp_path / "report")[-1].read_text())
    assert_one_truth(result, log_path, report)
    info = log_info(log_path)
    assert info.waited_s == pytest.approx(wait_s, abs=0.02)
    assert info.duration_s == pytest.approx(result.metrics.duration_s, abs=1e-6)
    take_off = next(t for t in info.transitions if "taking_off" in t.text)
    assert take_off.time_s == pytest.approx(0.0, abs=1e-6)
    # The quads' setpoints stream at the tick rate in flight: not diluted by the wait.
    rates = {c.topic: c.rate_hz for c in info.channels}
    setpoints = rates["/cf1/setpoint"]
    assert 60.0 < setpoints <= 120.0
    text = format_info(info)
    assert f"{info.duration_s:.1f} s of flight" in text and "before the flight: 3.0 s" in text
    with FlightLog(log_path) as log:
        assert log.flight_start_s - log.start_s == pytest.approx(wait_s, abs=0.02)
        replay = ReplayModel(log)  # its timeline is the flight's
        assert replay.start_s == log.flight_start_s
        assert replay.frame().flight_time_s == 0.0


SHORT_HOVER = MISSIONS.parent / "tests" / "groundstation" / "sweep" / "short_hover.yaml"


@pytest.mark.parametrize("speed", ["10", "max"])
def test_a_flight_against_the_clock_starts_once_its_log_is_being_written(
    speed: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The log's process starting beside the first frames (~0.2 s of imports) missed frames
    # in real time on a loaded machine. At full speed there is no clock to keep: no wait.
    log = tmp_path / "flight.mcap"
    begun: list[bytes] = []
    waits: list[float] = []
    fly = Station.run

    async def run(station: Station) -> FlightResult:
        begun.append(Path(f"{log}.part").read_bytes()[: len(MCAP_MAGIC)])
        return await fly(station)

    wait_ready = LogSink.wait_ready

    def counted(sink: LogSink, timeout_s: float) -> bool:
        waits.append(timeout_s)
        return wait_ready(sink, timeout_s)

    monkeypatch.setattr(Station, "run", run)
    monkeypatch.setattr(LogSink, "wait_ready", counted)
    argv = ["fly", str(SHORT_HOVER), "--headless", "--quiet", "--speed", speed, "--log", str(log)]
    assert cli.main(argv) == 0
    assert len(begun) == 1
    if speed == "max":
        assert waits == []
    else:
        assert len(waits) == 1 and begun == [MCAP_MAGIC]
    with FlightLog(log) as flight:
        assert flight.attachment("mission.yaml") == SHORT_HOVER.read_bytes()


def test_a_log_process_that_dies_in_flight_is_one_line_and_the_flight_ends_as_flown(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    log = tmp_path / "flight.mcap"
    on_tick = LogSink.on_tick

    def killing(sink: LogSink, report: TickReport) -> None:
        if report.frame.index == 300:  # in the air, after the log's first chunk
            os.kill(sink.log_process_id, signal.SIGKILL)
        on_tick(sink, report)

    monkeypatch.setattr(LogSink, "on_tick", killing)
    argv = ["fly", str(SHORT_HOVER), "--headless", "--quiet", "--speed", "max", "--log", str(log)]
    assert cli.main(argv) == 0  # the flight's own outcome
    out, err = capsys.readouterr()
    assert "mission succeeded" in out
    assert err.splitlines() == [
        f"error: {log}: the flight log's process failed (exit -9); its .part file is left for "
        "`catenary log recover`"
    ]
    assert not log.exists() and log_info(Path(f"{log}.part")).messages > 0
