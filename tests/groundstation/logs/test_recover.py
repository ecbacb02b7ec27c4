"""recover and log info: torn files from SIGKILL and truncation, complete files, bad input."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader

from groundstation.logs.info import format_info, log_info
from groundstation.logs.recover import LogError, recover
from groundstation.logs.writer import FlightLogWriter
from tests.groundstation.logs.test_writer import CHILD_HEADER, ROOT, Gate, wait_for_line

T0_NS = 1_700_000_000_000_000_000
SCHEMAS: dict[str, dict[str, Any]] = {
    "test.State": {"type": "object"},
    "test.Phase": {"type": "object"},
    "test.Log": {"type": "object"},
}
TOPICS = {
    "/cf1/state": "test.State",
    "/cf2/state": "test.State",
    "/station/phase": "test.Phase",
    "/log": "test.Log",
}
FLIGHT = {"software_version": "1.2.3", "command_line": "catenary fly drag.yaml", "mission": "drag"}
METRICS = {"success": True, "duration_s": 2.0, "phases": [{"name": "1:takeoff"}]}


def phase(t_ns: int, step: int, action: str, state: str, reason: str) -> dict[str, Any]:
    return {
        "timestamp": {"sec": t_ns // 10**9, "nsec": t_ns % 10**9},
        "step": step,
        "name": f"{step + 1}:{action}",
        "action": action,
        "state": state,
        "reason": reason,
    }


def flight_messages() -> list[tuple[str, int, dict[str, Any]]]:
    """2 s of a flight: both vehicles at 100 Hz, two transitions and a warning."""
    messages: list[tuple[str, int, dict[str, Any]]] = []
    for i in range(200):
        t = T0_NS + i * 10_000_000
        messages += [("/cf1/state", t, {"i": i}), ("/cf2/state", t, {"i": i})]
        if i == 0:
            messages.append(("/station/phase", t, phase(t, 0, "takeoff", "taking_off", "start")))
        if i == 150:
            messages.append(("/station/phase", t, phase(t, 1, "drag", "free", "airborne")))
        if i == 100:
            log = {"level": 3, "message": "tension high", "name": "safety", "file": "", "line": 0}
            messages.append(("/log", t, {"timestamp": {"sec": 0, "nsec": 0}, **log}))
    return messages


def write_flight(path: Path, *, crash_copy: Path | None = None, **kwargs: Any) -> list[Any]:
    """Write the flight to ``path``; optionally copy the .part file as it is before closing."""
    if crash_copy is not None:
        kwargs["flush_period_s"] = 0.0  # every message is on disk before the next is written
    writer = FlightLogWriter(
        str(path),
        schemas=SCHEMAS,
        topics=TOPICS,
        metadata={"flight": FLIGHT},
        attachments=[("mission.yaml", "text/yaml", b"name: drag\n")],
        **kwargs,
    )
    messages = flight_messages()
    for message in messages:
        assert writer.submit(*message)
    if crash_copy is not None:
        gate = Gate("/log")  # once the thread looks it up, all before it has been flushed
        writer.submit(gate, messages[-1][1], {"gate": True})
        assert gate.entered.wait(timeout=10)
        shutil.copyfile(f"{path}.part", crash_copy)
        gate.open.set()
    writer.close({"metrics": {"json": json.dumps(METRICS)}})
    return messages


def read_back(path: Path) -> list[tuple[str, int, int, Any]]:
    with path.open("rb") as stream:
        reader = make_reader(stream)
        assert reader.get_summary() is not None
        return [
            (c.topic, m.log_time, m.publish_time, json.loads(m.data))
            for _, c, m in reader.iter_messages(log_time_order=False)
        ]


def test_recovering_a_complete_file_copies_everything(tmp_path: Path) -> None:
    sent = write_flight(tmp_path / "flight.mcap")
    report = recover(tmp_path / "flight.mcap", tmp_path / "copy.mcap")

    assert report.tail_error is None
    assert (report.messages, report.channels, report.schemas) == (len(sent), 4, 3)
    assert report.duration_s == pytest.approx(1.99)
    assert read_back(tmp_path / "copy.mcap") == [(topic, t, t, m) for topic, t, m in sent]
    with (tmp_path / "copy.mcap").open("rb") as stream:
        reader = make_reader(stream)
        metadata = {record.name: record.metadata for record in reader.iter_metadata()}
        attachments = [(a.name, a.data) for a in reader.iter_attachments()]
    assert metadata == {"flight": FLIGHT, "metrics": {"json": json.dumps(METRICS)}}
    assert attachments == [("mission.yaml", b"name: drag\n")]


def test_every_truncation_recovers_a_prefix_of_the_messages(tmp_path: Path) -> None:
    """Cut a many-chunk file at many offsets: each cut gives a valid file and a prefix."""
    sent = write_flight(tmp_path / "flight.mcap", chunk_size=2048)
    data = (tmp_path / "flight.mcap").read_bytes()
    expected = [(topic, t, t, m) for topic, t, m in sent]
    previous = 0
    for cut in [*range(0, len(data), 97), len(data) - 1]:
        torn = tmp_path / "torn.mcap"
        torn.write_bytes(data[:cut])
        try:
            report = recover(torn, tmp_path / "out.mcap")
        except LogError as exc:
            assert cut < 100, f"cut at {cut}: {exc}"  # inside the magic or the header
            continue
        assert report.tail_error is not None
        got = read_back(tmp_path / "out.mcap")
        assert got == expected[: len(got)], f"cut at {cut}"
        assert report.messages == len(got) >= previous
        previous = len(got)
    assert previous == len(sent)  # the last cut only loses the closing magic


SIGKILL_CHILD = (
    CHILD_HEADER
    + """
print("ready", flush=True)
tick, next_s = 0, time.monotonic()
while True:
    now_ns = time.time_ns()
    for topic in topics:
        writer.submit(topic, now_ns, {"tick": tick})
    tick += 1
    next_s += 1 / 120
    time.sleep(max(0.0, next_s - time.monotonic()))
"""
)


@pytest.mark.slow
def test_a_log_killed_with_sigkill_is_recovered_but_for_its_last_second(tmp_path: Path) -> None:
    path = tmp_path / "flight.mcap"
    with subprocess.Popen(
        [sys.executable, "-c", SIGKILL_CHILD, str(path)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
    ) as process:
        try:
            wait_for_line(process, "ready")
            time.sleep(3.0)
        finally:
            killed_ns = time.time_ns()
            process.kill()  # SIGKILL: no handler, no flush, no close
    assert not path.exists()

    report = recover(f"{path}.part", tmp_path / "recovered.mcap")
    got = read_back(tmp_path / "recovered.mcap")
    assert report.messages == len(got) > 0
    assert report.tail_error is not None
    assert report.channels == 10
    # a gap-free prefix of what was submitted: tick 0 on /t0../t9, tick 1, ...
    order = [(topic, m["tick"]) for topic, _, _, m in got]
    assert order == [(f"/t{i % 10}", i // 10) for i in range(len(got))]
    assert all(publish == log for _, log, publish, _ in got)
    assert got[-1][1] >= killed_ns - 1.5e9  # lost at most the last 1.5 s
    assert report.duration_s > 1.0


def test_recover_refuses_bad_input_in_one_line(tmp_path: Path) -> None:
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"this is not a flight log\n" * 10)
    write_flight(tmp_path / "flight.mcap")
    cases = [
        (tmp_path / "missing.mcap", tmp_path / "out.mcap", "no such file"),
        (garbage, tmp_path / "out.mcap", "not an MCAP file"),
        (tmp_path / "flight.mcap", tmp_path / "flight.mcap", "is the file being recovered"),
        (tmp_path / "flight.mcap", tmp_path / "." / "flight.mcap", "is the file being recovered"),
    ]
    for broken, out, what in cases:
        with pytest.raises(LogError) as caught:
            recover(broken, out)
        message = str(caught.value)
        assert what in message
        assert "\n" not in message
        assert message.startswith(str(broken if what != "is the file being recovered" else out))
    assert not (tmp_path / "out.mcap").exists()
    assert read_back(tmp_path / "flight.mcap")  # the input is untouched


def test_info_on_a_complete_log(tmp_path: Path) -> None:
    sent = write_flight(tmp_path / "flight.mcap")
    info = log_info(tmp_path / "flight.mcap")

    assert not info.crashed
    assert info.messages == len(sent)
    assert info.duration_s == pytest.approx(1.99)
    counts = {c.topic: (c.schema, c.messages) for c in info.channels}
    assert counts == {
        "/cf1/state": ("test.State", 200),
        "/cf2/state": ("test.State", 200),
        "/log": ("test.Log", 1),
        "/station/phase": ("test.Phase", 2),
    }
    rates = {c.topic: c.rate_hz for c in info.channels}
    assert rates["/cf1/state"] == pytest.approx(200 / 1.99)
    assert info.metadata["flight"] == FLIGHT
    assert info.metrics == METRICS
    assert [(a.name, a.media_type) for a in info.attachments] == [("mission.yaml", "text/yaml")]
    assert [(t.time_s, t.topic) for t in info.transitions] == [
        (0.0, "/station/phase"),
        (pytest.approx(1.0), "/log"),
        (pytest.approx(1.5), "/station/phase"),
    ]
    assert "1:takeoff → taking_off: start" in info.transitions[0].text
    assert "WARNING safety: tension high" in info.transitions[1].text

    text = format_info(info)
    assert "CRASHED" not in text
    for expected in ("1.2.3", "catenary fly drag.yaml", "/cf1/state", "100.5", "success: true"):
        assert expected in text
    assert text.index("taking_off") < text.index("tension high") < text.index("airborne")


def test_info_on_a_crashed_log_scans_it(tmp_path: Path) -> None:
    sent = write_flight(tmp_path / "flight.mcap", crash_copy=tmp_path / "crashed.mcap")
    info = log_info(tmp_path / "crashed.mcap")

    assert info.crashed
    assert info.tail_error is not None
    assert info.messages == len(sent)
    assert {c.topic: c.messages for c in info.channels}["/cf2/state"] == 200
    assert info.metadata == {"flight": FLIGHT}  # the metrics are written at close
    assert info.metrics is None
    assert [t.topic for t in info.transitions] == ["/station/phase", "/log", "/station/phase"]
    text = format_info(info)
    assert "CRASHED" in text
    assert info.tail_error in text
    assert "catenary fly drag.yaml" in text


def test_info_refuses_what_is_not_a_log(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(LogError, match="not an MCAP file"):
        log_info(tmp_path / "notes.txt")
    with pytest.raises(LogError, match="no such file"):
        log_info(tmp_path / "nothing.mcap")
