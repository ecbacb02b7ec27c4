"""FlightLogWriter: round trip, rejected and dropped messages, flush cadence, Ctrl-C, no close."""

from __future__ import annotations

import json
import math
import shutil
import signal
import subprocess
import sys
import threading
import time
import tracemalloc
from pathlib import Path
from typing import Any

import mcap
import pytest
from mcap.reader import make_reader

from groundstation.logs.recover import recover
from groundstation.logs.writer import FlightLogWriter

ROOT = Path(__file__).resolve().parents[3]

SCHEMAS: dict[str, dict[str, Any]] = {
    "test.Pose": {
        "title": "test.Pose",
        "type": "object",
        "properties": {"i": {"type": "integer"}, "x": {"type": "number"}},
    },
    "test.Text": {"title": "test.Text", "type": "object", "properties": {"s": {"type": "string"}}},
}
TOPICS = {
    "/cf1/pose": "test.Pose",
    "/cf2/pose": "test.Pose",
    "/note": "test.Text",
    "/unused": "test.Text",
}
FLIGHT = {"software_version": "9.9.9", "command_line": "catenary fly m.yaml", "mission": "m"}
MISSION_YAML = b"name: m\nsteps: []\n"
T0_NS = 1_700_000_000_000_000_000


def open_writer(path: Path, **kwargs: Any) -> FlightLogWriter:
    return FlightLogWriter(
        str(path),
        schemas=SCHEMAS,
        topics=TOPICS,
        metadata={"flight": FLIGHT},
        attachments=[("mission.yaml", "text/yaml", MISSION_YAML)],
        **kwargs,
    )


def payload(topic: str, i: int) -> dict[str, Any]:
    return {"s": f"note {i}"} if topic == "/note" else {"i": i, "x": i / 7}


def test_round_trip_keeps_every_message_in_order(tmp_path: Path) -> None:
    path = tmp_path / "flight.mcap"
    writer = open_writer(path)
    topics = ["/cf1/pose", "/cf2/pose", "/note"]
    sent = [(topics[i % 3], T0_NS + i * 1_000_000, payload(topics[i % 3], i)) for i in range(1000)]
    assert all(writer.submit(*message) for message in sent)
    stats = writer.close({"metrics": {"json": '{"success": true}'}})

    assert (stats.messages, stats.dropped, stats.rejected) == (1000, 0, 0)
    assert stats.path == path
    assert stats.bytes == path.stat().st_size
    assert not Path(f"{path}.part").exists()
    with path.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None
        assert sorted(c.topic for c in summary.channels.values()) == sorted(topics)  # lazily
        received = list(reader.iter_messages())
        metadata = {record.name: record.metadata for record in reader.iter_metadata()}
        attachments = list(reader.iter_attachments())
    assert [(c.topic, m.log_time, json.loads(m.data)) for _, c, m in received] == sent
    for schema, channel, message in received:
        assert schema is not None
        assert schema.name == TOPICS[channel.topic]
        assert schema.encoding == "jsonschema"
        assert json.loads(schema.data) == SCHEMAS[schema.name]
        assert channel.message_encoding == "json"
        assert message.publish_time == message.log_time
    assert len({s.name for s in summary.schemas.values()}) == len(summary.schemas) == 2
    assert metadata == {"flight": FLIGHT, "metrics": {"json": '{"success": true}'}}
    assert [(a.name, a.media_type, a.data) for a in attachments] == [
        ("mission.yaml", "text/yaml", MISSION_YAML)
    ]


def test_messages_that_cannot_be_written_are_rejected_and_counted(tmp_path: Path) -> None:
    writer = open_writer(tmp_path / "flight.mcap")
    bad = [
        ("/cf1/pose", T0_NS, {"i": 1, "x": math.nan}),
        ("/cf1/pose", T0_NS, {"i": 2, "x": math.inf}),
        ("/cf1/pose", T0_NS, {"i": 3, "x": object()}),
        ("/nowhere", T0_NS, {"i": 4}),
        ("/cf1/pose", -1, {"i": 5}),
    ]
    for message in bad:
        assert writer.submit(*message)  # queued: the thread finds out, not the caller
    assert writer.submit("/cf1/pose", T0_NS + 1, {"i": 6, "x": 0.5})
    stats = writer.close()

    assert (stats.messages, stats.rejected, stats.dropped) == (1, 5, 0)
    with stats.path.open("rb") as stream:
        received = [json.loads(m.data) for _, _, m in make_reader(stream).iter_messages()]
    assert received == [{"i": 6, "x": 0.5}]


class Gate(str):
    """A topic whose lookup holds the writer's thread until the test opens it.

    The writer looks every topic up in its channel table in its own thread; hashing this
    string waits there (the first time).
    """

    def __new__(cls, topic: str) -> Gate:
        gate = super().__new__(cls, topic)
        gate.entered = threading.Event()
        gate.open = threading.Event()
        return gate

    def __hash__(self) -> int:
        if not self.entered.is_set():
            self.entered.set()
            self.open.wait(timeout=10)
        return super().__hash__()

    def __eq__(self, other: object) -> bool:
        return str.__eq__(self, other)


def test_a_full_queue_drops_and_counts_without_blocking(tmp_path: Path) -> None:
    writer = open_writer(tmp_path / "flight.mcap", queue_size=10)
    gate = Gate("/note")
    assert writer.submit(gate, T0_NS, {"gate": True})
    assert gate.entered.wait(timeout=10)  # the thread is now stuck encoding the gate

    accepted = [writer.submit("/cf1/pose", T0_NS + i, {"i": i}) for i in range(1, 16)]
    assert accepted == [True] * 10 + [False] * 5
    assert writer.dropped == 5
    gate.open.set()
    stats = writer.close()

    assert (stats.messages, stats.dropped, stats.rejected) == (11, 5, 0)


def test_close_is_idempotent_and_ends_submitting(tmp_path: Path) -> None:
    writer = open_writer(tmp_path / "flight.mcap")
    assert writer.submit("/note", T0_NS, {"s": "a"})
    first = writer.close()
    assert writer.close({"metrics": {"json": "{}"}}) is first
    assert not writer.submit("/note", T0_NS + 1, {"s": "b"})
    assert first.messages == 1
    assert first.dropped == 0


def test_topics_must_name_given_schemas(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"test\.Missing"):
        FlightLogWriter(
            str(tmp_path / "flight.mcap"),
            schemas=SCHEMAS,
            topics={"/x": "test.Missing"},
            metadata={},
            attachments=[],
        )


def test_an_unwritable_path_fails_at_once(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        open_writer(tmp_path / "missing-directory" / "flight.mcap")


def test_the_part_file_is_never_more_than_about_a_second_behind(tmp_path: Path) -> None:
    """Writing steadily for 2.5 s, a copy of the .part file holds all but the last 1.5 s."""
    path = tmp_path / "flight.mcap"
    writer = open_writer(path)
    submitted_at: list[float] = []  # monotonic time of each submit (s)
    start = time.monotonic()
    while time.monotonic() - start < 2.5:
        i = len(submitted_at)
        assert writer.submit("/cf1/pose", T0_NS + i * 1_000_000, {"i": i, "x": 0.0})
        submitted_at.append(time.monotonic())
        time.sleep(0.002)
    copied_at = time.monotonic()
    shutil.copyfile(f"{path}.part", tmp_path / "copy.mcap")
    writer.close()

    report = recover(tmp_path / "copy.mcap", tmp_path / "recovered.mcap")
    old_enough = sum(1 for t in submitted_at if t <= copied_at - 1.5)
    assert old_enough > 0
    assert report.messages >= old_enough
    assert report.tail_error is not None  # it was a torn copy, not a finished file


_TRACE_FRAMES = 3
"""Deep enough to see mcap's frames under the index's append and its records' __init__."""
_MCAP_CODE = str(Path(mcap.__file__).parent / "*")


def _kept_and_chunks(path: Path, ticks: int) -> tuple[int, int]:
    """Bytes the MCAP writer still holds once closed, and the chunks it wrote, for ``ticks``
    ticks of the station's 18 channels in chunks of 2 kB.

    Only memory allocated under mcap's code counts (the packed index is appended to from
    there): the queue's message tuples end in the interpreter's free lists, whose fill
    depends on how far the writer thread fell behind — up to ~130 kB either way on a busy
    machine, 40 bytes a chunk of noise in the difference below."""
    topics = {f"/t{i}": "s" for i in range(18)}
    tracemalloc.start(_TRACE_FRAMES)
    try:
        before = tracemalloc.take_snapshot()
        writer = FlightLogWriter(
            str(path),
            schemas={"s": {"type": "object"}},
            topics=topics,
            metadata={},
            attachments=[],
            chunk_size=2000,
        )
        for k in range(ticks):
            for topic in topics:
                # A full queue (the writer thread slowed by tracemalloc on a busy machine)
                # drops the message: offer it again, the memory is what is measured here.
                while not writer.submit(topic, T0_NS + k * 8_000_000, {"tick": k, "x": k / 7}):
                    time.sleep(0.001)
        writer.close()
        after = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()
    under_mcap = [tracemalloc.Filter(True, _MCAP_CODE, all_frames=True)]
    kept = sum(
        stat.size_diff
        for stat in after.filter_traces(under_mcap).compare_to(
            before.filter_traces(under_mcap), "filename"
        )
    )
    with path.open("rb") as file:
        reader = make_reader(file)
        chunks = len(reader.get_summary().chunk_indexes)  # type: ignore[union-attr]
        assert sum(1 for _ in reader.iter_messages(log_time_order=True)) == ticks * 18
    return kept, chunks


def test_memory_kept_per_chunk_is_small(tmp_path: Path) -> None:
    """What the writer keeps until the file is finished grows by its index entry a chunk,
    packed: 64 bytes. Message indexes, one per channel per chunk, made it 1.6 kB (~100 kB a
    minute of flight at a chunk a second), mcap's own entries 0.26 kB. Measured as the growth
    between a flight and one twice as long, so what any flight holds once (channels, the
    chunk in progress) does not count."""
    short = _kept_and_chunks(tmp_path / "short.mcap", 750)
    long = _kept_and_chunks(tmp_path / "long.mcap", 1500)
    chunks = long[1] - short[1]
    assert chunks > 300
    per_chunk = (long[0] - short[0]) / chunks
    assert per_chunk < 100, f"{per_chunk:.0f} bytes kept per chunk"


def wait_for_line(process: subprocess.Popen[str], expected: str, timeout_s: float = 20) -> None:
    """Read the child's stdout until a line equal to ``expected`` (fails on exit or timeout)."""
    assert process.stdout is not None
    result: list[str] = []

    def read() -> None:
        assert process.stdout is not None
        for line in process.stdout:
            if line.strip() == expected:
                result.append(line)
                return

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(timeout_s)
    assert result, f"child never printed {expected!r} (exit code {process.poll()})"


CHILD_HEADER = """
import json, signal, sys, time
from groundstation.logs.writer import FlightLogWriter
topics = {f"/t{i}": "s" for i in range(10)}
writer = FlightLogWriter(
    sys.argv[1], schemas={"s": {"type": "object"}}, topics=topics,
    metadata={"flight": {"software_version": "test"}}, attachments=[],
)
"""

SIGINT_CHILD = (
    CHILD_HEADER
    + """
stop = False
def on_sigint(signum, frame):
    global stop
    stop = True
signal.signal(signal.SIGINT, on_sigint)
print("ready", flush=True)
tick, next_s = 0, time.monotonic()
while not stop:
    now_ns = time.time_ns()
    for topic in topics:
        writer.submit(topic, now_ns, {"tick": tick})
    tick += 1
    next_s += 1 / 120
    time.sleep(max(0.0, next_s - time.monotonic()))
stats = writer.close()
print(json.dumps({"ticks": tick, "messages": stats.messages, "dropped": stats.dropped}))
"""
)


@pytest.mark.slow
def test_ctrl_c_handled_by_the_program_leaves_a_complete_log(tmp_path: Path) -> None:
    path = tmp_path / "flight.mcap"
    with subprocess.Popen(
        [sys.executable, "-c", SIGINT_CHILD, str(path)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    ) as process:
        try:
            wait_for_line(process, "ready")
            time.sleep(1.0)
            process.send_signal(signal.SIGINT)
            out, err = process.communicate(timeout=20)
        finally:
            process.kill()
    assert process.returncode == 0, err
    result = json.loads(out.strip().splitlines()[-1])
    assert result["ticks"] > 0
    assert result["messages"] == 10 * result["ticks"]
    assert result["dropped"] == 0
    assert not Path(f"{path}.part").exists()
    with path.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == result["messages"]
        ticks = [json.loads(m.data)["tick"] for _, _, m in reader.iter_messages()]
    assert sorted(ticks) == sorted(t for t in range(result["ticks"]) for _ in range(10))


FORGETFUL_CHILD = (
    CHILD_HEADER
    + """
for tick in range(100):
    writer.submit("/t0", 1_000 + tick, {"tick": tick})
raise RuntimeError("the flight loop crashed and nobody closed the log")
"""
)


@pytest.mark.slow
def test_a_program_that_never_closes_the_writer_still_finishes_the_file(tmp_path: Path) -> None:
    path = tmp_path / "flight.mcap"
    done = subprocess.run(
        [sys.executable, "-c", FORGETFUL_CHILD, str(path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert done.returncode == 1
    assert "nobody closed the log" in done.stderr
    assert not Path(f"{path}.part").exists()
    with path.open("rb") as stream:
        reader = make_reader(stream)
        assert reader.get_summary() is not None
        assert [json.loads(m.data)["tick"] for _, _, m in reader.iter_messages()] == list(
            range(100)
        )
