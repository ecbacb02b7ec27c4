"""LogPipe: the flight log written by its own process — round trip, rejections, a full pipe,
a dead log process, and a station killed with SIGKILL (its whole process group).

The reports sent here are pickled lists of messages, which :class:`PickledMessages` unpickles
in the log process: the pipe and the writer see exactly the messages a test chose."""

from __future__ import annotations

import json
import math
import os
import pickle
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader

from groundstation.logs.pipe import LogPipe, _write
from groundstation.logs.recover import recover
from groundstation.logs.writer import FlightLogWriter
from tests.groundstation.logs.test_writer import ROOT

T0_NS = 1_700_000_000_000_000_000
TOPICS = {"/cf1/state": "s", "/cf2/state": "s", "/station/tick": "s"}
SCHEMAS: dict[str, dict[str, Any]] = {"s": {"type": "object"}}


class PickledMessages:
    """A translator whose reports are pickled lists of messages (and raises on anything else,
    as a translator with a bug would)."""

    def messages(self, payload: bytes) -> list[tuple[str, int, dict[str, Any]]]:
        return pickle.loads(payload)


def open_pipe(path: Path, **kwargs: Any) -> LogPipe:
    kwargs.setdefault("translator", PickledMessages())
    return LogPipe(
        path,
        schemas=SCHEMAS,
        topics=TOPICS,
        metadata={"flight": {"mission": "test"}},
        attachments=[("mission.yaml", "text/yaml", b"name: test\n")],
        **kwargs,
    )


def send(pipe: LogPipe, messages: list[tuple[str, int, Any]]) -> None:
    pipe.submit_report(pickle.dumps(messages))


def tick(k: int) -> list[tuple[str, int, dict[str, Any]]]:
    t = T0_NS + k * 8_333_333
    return [
        ("/cf1/state", t, {"k": k, "x": k / 3}),
        ("/cf2/state", t, {"k": k, "x": -k / 3}),
        ("/station/tick", t, {"k": k}),
    ]


def read_all(path: Path) -> tuple[list[tuple[str, int, Any]], dict[str, dict[str, str]]]:
    with path.open("rb") as stream:
        reader = make_reader(stream)
        messages = [
            (channel.topic, message.log_time, json.loads(message.data))
            for _, channel, message in reader.iter_messages(log_time_order=False)
        ]
        metadata = {record.name: dict(record.metadata) for record in reader.iter_metadata()}
        attachments = [a.name for a in reader.iter_attachments()]
    assert attachments == ["mission.yaml"]
    return messages, metadata


def test_every_message_and_the_closing_metadata_reach_the_file(tmp_path: Path) -> None:
    path = tmp_path / "flight.mcap"
    pipe = open_pipe(path)
    sent = [message for k in range(2000) for message in tick(k)]
    for k in range(2000):
        send(pipe, tick(k))
    stats = pipe.close({"metrics": {"json": "{}"}})

    assert stats.path == path and path.exists() and not Path(f"{path}.part").exists()
    assert (stats.messages, stats.dropped, stats.rejected) == (len(sent), 0, 0)
    assert stats.bytes == path.stat().st_size
    messages, metadata = read_all(path)
    assert messages == sent  # in order, times and contents as submitted
    assert metadata == {"flight": {"mission": "test"}, "metrics": {"json": "{}"}}
    assert pipe.close() is stats  # idempotent


def test_a_report_the_translator_cannot_read_is_counted_and_the_flight_goes_on(
    tmp_path: Path,
) -> None:
    path = tmp_path / "flight.mcap"
    pipe = open_pipe(path)
    for k in range(500):
        send(pipe, tick(k))
        if k % 100 == 50:
            pipe.submit_report(b"not a pickle")  # the translator raises: the flight goes on
    stats = pipe.close()

    assert (stats.messages, stats.dropped, stats.rejected, pipe.failed) == (3 * 500, 0, 0, 5)
    assert read_all(path)[0] == [message for k in range(500) for message in tick(k)]


def test_a_writer_queue_that_fills_in_the_log_process_drops_nothing(tmp_path: Path) -> None:
    """The log process waits for room in its writer's queue; a wait is not a drop (a refused
    submit retried was counted as one: 138 of a soak's messages under a CPU hog)."""
    path = tmp_path / "flight.mcap"
    writer = FlightLogWriter(
        str(path), schemas=SCHEMAS, topics=TOPICS, metadata={}, attachments=[], queue_size=3
    )
    sent = [message for k in range(400) for message in tick(k)]
    _write(writer, sent)
    stats = writer.close()
    assert (stats.messages, stats.dropped) == (len(sent), 0)


def test_reports_without_a_translator_are_counted_as_failed(tmp_path: Path) -> None:
    pipe = open_pipe(tmp_path / "flight.mcap", translator=None)
    send(pipe, tick(1))
    send(pipe, tick(2))
    stats = pipe.close()
    assert (stats.messages, pipe.failed) == (0, 2)


def test_unwritable_messages_are_counted_and_said_once_and_the_rest_of_the_tick_is_kept(
    tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "flight.mcap"
    pipe = open_pipe(path)
    for k in range(3):
        good, other, tick_message = tick(k)
        send(
            pipe,
            [
                good,
                ("/cf2/state", other[1], {"x": math.nan}),  # NaN: not JSON
                ("/nowhere", other[1], {"k": k}),  # no such topic
                ("/station/tick", -1, tick_message[2]),  # before 1970: not MCAP
                ("/station/tick", tick_message[1], {"x": object()}),  # not JSON at all
            ],
        )
    stats = pipe.close()

    assert (stats.messages, stats.rejected, stats.dropped) == (3, 12, 0)
    assert [message[2] for message in read_all(path)[0]] == [{"k": k, "x": k / 3} for k in range(3)]
    # The log process says it on its standard error, which it shares with ours.
    warned = [line for line in capfd.readouterr().err.splitlines() if "not written" in line]
    assert len(warned) == 3  # once per topic, whatever the reason
    assert any("/cf2/state" in w and "NaN" in w for w in warned)
    assert any("/nowhere" in w and "unknown topic" in w for w in warned)
    assert any("/station/tick" in w and "log time -1" in w for w in warned)


def test_a_stopped_log_process_never_blocks_the_station_and_drops_only_what_overflows(
    tmp_path: Path,
) -> None:
    """The log process frozen (SIGSTOP): submissions go on, fill the pipe and the buffer,
    and are dropped and counted beyond; once it runs again everything kept is written."""
    path = tmp_path / "flight.mcap"
    pipe = open_pipe(path, buffer_bytes=256 * 1024)
    os.kill(pipe.process_id, signal.SIGSTOP)
    submitted = 0
    try:

        def flood() -> None:
            nonlocal submitted
            while pipe.dropped == 0 or submitted < 30_000:
                send(pipe, tick(submitted))
                submitted += 1

        flooding = threading.Thread(target=flood, daemon=True)
        flooding.start()
        flooding.join(timeout=60)
        assert not flooding.is_alive(), "submit blocked on a full pipe"
    finally:
        os.kill(pipe.process_id, signal.SIGCONT)
    stats = pipe.close()

    assert stats.dropped > 0
    assert stats.messages + 3 * stats.dropped == 3 * submitted  # a dropped report: 3 messages
    assert len(read_all(path)[0]) == stats.messages


def test_a_dead_log_process_leaves_the_station_flying_and_close_says_so(tmp_path: Path) -> None:
    path = tmp_path / "flight.mcap"
    pipe = open_pipe(path)
    send(pipe, tick(0))
    os.kill(pipe.process_id, signal.SIGKILL)
    for k in range(1, 5000):  # into a pipe nobody reads: never raises, never blocks for long
        send(pipe, tick(k))
    with pytest.raises(OSError, match=r"flight log's process failed .* recover"):
        pipe.close()
    assert Path(f"{path}.part").exists()


STATION = """
import sys, time
from tests.groundstation.logs.test_pipe import open_pipe, send, tick
from pathlib import Path
pipe = open_pipe(Path(sys.argv[1]))
print(pipe.process_id, flush=True)
k, next_s = 0, time.monotonic()
while True:
    send(pipe, tick(k))
    print(k, time.monotonic(), flush=True)
    k += 1
    next_s += 1 / 120
    time.sleep(max(0.0, next_s - time.monotonic()))
"""


@pytest.mark.slow
def test_a_station_killed_with_its_process_group_loses_at_most_a_tenth_of_a_second(
    tmp_path: Path,
) -> None:
    """SIGKILL to the station's whole process group, as a terminal's or a supervisor's kill
    does: the log process, in a session of its own, writes everything that reached the pipe
    and leaves the .part file, which recovers to a gap-free prefix of what was submitted;
    what is lost was submitted within 0.1 s (the buffer's send period) of the last tick."""
    path = tmp_path / "flight.mcap"
    with subprocess.Popen(
        [sys.executable, "-c", STATION, str(path)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
        start_new_session=True,
    ) as station:
        assert station.stdout is not None
        printed: dict[int, float] = {}
        try:
            log_process = int(station.stdout.readline())
            while len(printed) < 360:  # 3 s of ticks
                k, at = station.stdout.readline().split()
                printed[int(k)] = float(at)
        finally:
            os.killpg(station.pid, signal.SIGKILL)
        for line in station.stdout.read().splitlines():
            if len(line.split()) == 2:  # not a line torn by the kill
                k, at = line.split()
                printed[int(k)] = float(at)
    deadline = time.monotonic() + 30
    while Path(f"/proc/{log_process}").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not Path(f"/proc/{log_process}").exists(), "the log process did not finish"
    assert not path.exists()

    report = recover(f"{path}.part", tmp_path / "recovered.mcap")
    got = read_all(tmp_path / "recovered.mcap")[0]
    assert report.messages == len(got)
    kept = len(got) // 3
    assert got == [message for k in range(kept) for message in tick(k)]
    last = max(printed)
    assert kept <= last + 1
    if kept <= last:  # the printing lags the submitting by a little on a loaded machine
        assert printed[last] - printed[kept] < 0.1 + 0.1


def test_the_process_says_when_it_is_writing_and_the_file_has_begun_by_then(
    tmp_path: Path,
) -> None:
    path = tmp_path / "flight.mcap"
    pipe = open_pipe(path)
    assert pipe.wait_ready(60.0)
    assert Path(f"{path}.part").read_bytes().startswith(b"\x89MCAP0\r\n")
    assert pipe.wait_ready(0.0)  # said once, kept
    for k in range(10):
        send(pipe, tick(k))
    stats = pipe.close()
    assert (stats.messages, stats.dropped) == (30, 0)
    assert len(read_all(path)[0]) == 30


def test_a_process_that_dies_before_it_is_writing_is_not_waited_for(tmp_path: Path) -> None:
    pipe = open_pipe(tmp_path / "flight.mcap")
    os.kill(pipe.process_id, signal.SIGKILL)  # long before its imports are done
    start = time.monotonic()
    assert not pipe.wait_ready(60.0)
    assert time.monotonic() - start < 30.0
    with pytest.raises(OSError, match="flight log's process failed"):
        pipe.close()


def test_the_log_process_runs_the_station_s_code_whatever_the_current_directory_holds(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A checkout of another version where the station was started: `python -m` imported it.
    other = tmp_path / "other_checkout"
    (other / "groundstation" / "logs").mkdir(parents=True)
    (other / "groundstation" / "__init__.py").write_text("")
    (other / "groundstation" / "logs" / "__init__.py").write_text("")
    (other / "groundstation" / "logs" / "pipe.py").write_text("raise SystemExit(3)\n")
    monkeypatch.chdir(other)
    monkeypatch.setenv("PYTHONPATH", str(ROOT))  # what the tests' translator is imported from
    path = tmp_path / "flight.mcap"
    pipe = open_pipe(path)
    for k in range(10):
        send(pipe, tick(k))
    stats = pipe.close()
    assert (stats.messages, stats.dropped) == (30, 0)
