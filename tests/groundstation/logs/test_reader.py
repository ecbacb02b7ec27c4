"""Tests for groundstation.logs.reader: FlightLog and ReplaySource on MCAP files built here.

:func:`write_flight` writes a synthetic 20 s flight at 120 Hz with :class:`mcap.writer.Writer`
directly, in the station's message shapes (DESIGN.md log channels): the box moves along a
known arc during the drag's action state, its desired pose is off by a known error, and the
phases, ticks, quads' states, ``/log`` and ``/tf`` are there too. The long-flight tests write
30 minutes at 120 Hz on four topics (plus a sparse ``/station/phase``) with tiny payloads.
"""

from __future__ import annotations

import json
import math
import random
import time
import tracemalloc
from collections.abc import Collection, Iterator, Sequence
from pathlib import Path

import pytest
from mcap.writer import CompressionType, Writer

from groundstation.logs.reader import (
    FlightLog,
    LoggedMessage,
    LogReadError,
    PhaseMark,
    ReplaySource,
)

NS_PER_S = 1_000_000_000
T0_NS = 1_700_000_000 * NS_PER_S
"""First tick of the synthetic flight (ns): an epoch-based clock, where a float second cannot
hold every nanosecond."""
RATE_HZ = 120
TICKS = 20 * RATE_HZ
ACTION_TICKS = range(600, 1800)
"""Ticks of the drag's action state: the only ones with a desired box pose (an even count)."""
TILT_PEAK_TICK = 1000
TILT_PEAK_RAD = 0.3
TILT_REST_RAD = 0.05
ARC_RADIUS_M = 1.0
ARC_ANGLE_RAD = 0.5
RECORDED_REAL_TIME_FACTOR = 12.5

PHASES = (
    (0, 0, "takeoff", "taking_off", "taking off to 0.5 m"),
    (359, 0, "takeoff", "done", "hovering at (0, 0, 0.5) m"),
    (360, 1, "drag", "free", "moving the cable to its lowest point"),
    (480, 1, "drag", "initial_contact", "cable on the box"),
    (600, 1, "drag", "action", "dragging"),
    (1800, 1, "drag", "done", "path done, box 0.010 m from its goal"),
    (1801, 2, "land", "landing", "landing"),
    (2399, 2, "land", "done", "landed"),
)
"""(tick, step, action, state, reason) of every /station/phase message."""

TOPICS = (
    "/box/desired",
    "/box/state",
    "/cf1/state",
    "/cf2/state",
    "/log",
    "/station/phase",
    "/station/tick",
    "/tf",
)
SCHEMAS = {
    "/box/state": "catenary.BoxState",
    "/box/desired": "catenary.BoxState",
    "/cf1/state": "catenary.VehicleState",
    "/cf2/state": "catenary.VehicleState",
    "/station/phase": "catenary.Phase",
    "/station/tick": "catenary.Tick",
    "/log": "foxglove.Log",
    "/tf": "foxglove.FrameTransforms",
}


def tick_ns(k: int) -> int:
    """Log time of tick ``k`` (ns)."""
    return T0_NS + round(k * NS_PER_S / RATE_HZ)


def tick_s(k: int) -> float:
    """Log time of tick ``k`` (s), as the reader gives it."""
    return tick_ns(k) / NS_PER_S


def box_pose(k: int) -> tuple[list[float], float, float]:
    """The box at tick ``k``: position (m), yaw (rad), tilt (rad).

    At rest at the arc's start before the action state, along the arc (radius 1 m about the
    origin, 0 to 0.5 rad) during it, at rest at its end after.
    """
    progress = min(max((k - ACTION_TICKS.start) / len(ACTION_TICKS), 0.0), 1.0)
    angle = ARC_ANGLE_RAD * progress
    position = [ARC_RADIUS_M * math.cos(angle), ARC_RADIUS_M * math.sin(angle), 0.1]
    tilt = TILT_PEAK_RAD if k == TILT_PEAK_TICK else TILT_REST_RAD
    return position, angle + math.pi / 2, tilt


def box_error(k: int) -> tuple[list[float], float]:
    """Desired − actual at tick ``k``: position (m) and yaw (rad), alternating tick by tick.

    x: 0.01 / 0.03 m, y: −0.02 m, z: ±0.005 m, yaw ±0.05 rad.
    """
    even = k % 2 == 0
    return [0.01 if even else 0.03, -0.02, 0.005 if even else -0.005], 0.05 if even else -0.05


def compute_ms(k: int) -> float:
    """Compute time of tick ``k`` (ms): 0.50 to 0.59 in steps of 0.01, cycling."""
    return 0.5 + 0.01 * (k % 10)


def missed(k: int) -> bool:
    """Whether tick ``k`` missed frames: one tick in a hundred (24 of the flight's 2400)."""
    return k % 100 == 99


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // NS_PER_S, "nsec": ns % NS_PER_S}


def _tick_messages(
    k: int, phases: Sequence[tuple[int, int, str, str, str]]
) -> Iterator[tuple[str, dict]]:
    """(topic, payload without timestamp) of every message of tick ``k``, in write order."""
    for tick, step, action, state, reason in phases:
        if tick == k:
            name = f"{step + 1}:{action}"
            change = {"step": step, "name": name, "action": action, "state": state}
            yield "/station/phase", {**change, "reason": reason}
            yield "/log", {"level": 2, "message": f"{name} {state}", "name": "", "file": ""}
    position, yaw, tilt = box_pose(k)
    yield "/box/state", {"position": position, "velocity": [0.0] * 3, "yaw": yaw, "tilt": tilt}
    if k in ACTION_TICKS:
        error, yaw_error = box_error(k)
        desired = [p + e for p, e in zip(position, error, strict=True)]
        yield (
            "/box/desired",
            {"position": desired, "velocity": [0.0] * 3, "yaw": yaw + yaw_error, "tilt": 0.0},
        )
    for name, side in (("cf1", -1.0), ("cf2", 1.0)):
        quad = [position[0] - 0.4, position[1] + 0.4 * side, 0.6]
        state = {"position": quad, "velocity": [0.0] * 3, "orientation": [0.0, 0.0, 0.0, 1.0]}
        yield f"/{name}/state", state
    if k % 12 == 0:
        translation = dict(zip("xyz", position, strict=True))
        transform = {
            "timestamp": _stamp(tick_ns(k)),
            "parent_frame_id": "world",
            "child_frame_id": "box",
            "translation": translation,
            "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
        }
        yield "/tf", {"transforms": [transform]}
    yield "/station/tick", {"compute_ms": compute_ms(k), "frame_age_ms": 1.0, "missed": missed(k)}


def _register(writer: Writer, topics: Collection[str]) -> dict[str, int]:
    """Register a schema (title only) and a JSON channel per topic; topic → channel id."""
    channels: dict[str, int] = {}
    schemas: dict[str, int] = {}
    for topic in topics:
        name = SCHEMAS[topic]
        if name not in schemas:
            data = json.dumps({"title": name, "type": "object"}).encode()
            schemas[name] = writer.register_schema(name, "jsonschema", data)
        channels[topic] = writer.register_channel(topic, "json", schemas[name])
    return channels


def recorded_metrics_json() -> dict:
    """The metrics metadata the synthetic flight's station wrote (only two values matter)."""
    return {"success": True, "real_time_factor": RECORDED_REAL_TIME_FACTOR, "ticks": TICKS}


def write_flight(
    path: Path,
    *,
    metrics: bool = True,
    finish: bool = True,
    phases: Sequence[tuple[int, int, str, str, str]] = PHASES,
    topics: Collection[str] = TOPICS,
) -> Path:
    """Write the synthetic flight to ``path``.

    Args:
        path: the MCAP file to write.
        metrics: whether to add the ``metrics`` metadata (a clean finish writes it).
        finish: whether to finish the file; ``False`` leaves it as a crash does (flushed
            chunks, no summary).
        phases: the /station/phase schedule, (tick, step, action, state, reason).
        topics: the topics to write (all by default).

    Returns:
        ``path``.
    """
    with path.open("wb") as stream:
        writer = Writer(stream, chunk_size=64 * 1024, compression=CompressionType.ZSTD)
        writer.start(profile="", library="test_reader")
        channels = _register(writer, topics)
        for k in range(TICKS):
            ns = tick_ns(k)
            for topic, payload in _tick_messages(k, phases):
                if topic in channels:
                    data = json.dumps({"timestamp": _stamp(ns), **payload}).encode()
                    writer.add_message(channels[topic], ns, data, ns)
        if metrics:
            writer.add_metadata("metrics", {"json": json.dumps(recorded_metrics_json())})
        writer.add_metadata("mission", {"name": "synthetic"})
        if finish:
            writer.finish()
        else:
            writer.flush()
    return path


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The synthetic flight, written once for the module's tests (which only read it)."""
    return write_flight(tmp_path_factory.mktemp("flight") / "flight.mcap")


@pytest.fixture(scope="module")
def all_messages(flight: Path) -> list[LoggedMessage]:
    with FlightLog(flight) as log:
        return list(log.messages())


def latest_by_brute_force(messages: Sequence[LoggedMessage], time_s: float) -> dict:
    """Topic → its last message with ``time_s`` at or before ``time_s``, by a full scan."""
    latest: dict[str, LoggedMessage] = {}
    for message in messages:
        if message.time_s <= time_s:
            latest[message.topic] = message
    return latest


# --- FlightLog ---------------------------------------------------------------------------------


def test_flight_log_reads_back_what_was_written(flight: Path) -> None:
    with FlightLog(flight) as log:
        assert log.topics == TOPICS
        assert log.start_s == tick_s(0)
        assert log.end_s == tick_s(TICKS - 1)
        box = list(log.messages(["/box/state"]))
        desired = list(log.messages("/box/desired"))
        phases = list(log.messages(["/station/phase"]))
        assert log.metadata("metrics") == {"json": json.dumps(recorded_metrics_json())}
        assert log.metadata("mission") == {"name": "synthetic"}
        assert log.metadata("absent") is None
    assert len(box) == TICKS
    assert len(desired) == len(ACTION_TICKS)
    k = 1234
    position, yaw, tilt = box_pose(k)
    assert box[k] == LoggedMessage(
        "/box/state",
        tick_s(k),
        {
            "timestamp": _stamp(tick_ns(k)),
            "position": position,
            "velocity": [0.0] * 3,
            "yaw": yaw,
            "tilt": tilt,
        },
    )
    assert [(m.time_s, m.data["step"], m.data["state"]) for m in phases] == [
        (tick_s(tick), step, state) for tick, step, _, state, _ in PHASES
    ]


def test_messages_are_in_time_order_and_bounded_inclusively(
    flight: Path, all_messages: list[LoggedMessage]
) -> None:
    times = [message.time_s for message in all_messages]
    assert times == sorted(times)
    assert len(all_messages) == 4 * TICKS + len(ACTION_TICKS) + 2 * len(PHASES) + TICKS // 12
    with FlightLog(flight) as log:
        window = list(log.messages(["/station/tick"], start_s=tick_s(100), end_s=tick_s(199)))
        assert list(log.messages(start_s=tick_s(5), end_s=tick_s(4))) == []
        first = next(log.messages())
        with pytest.raises(ValueError, match="start_s must be finite"):
            log.messages(start_s=math.nan)
    assert [m.time_s for m in window] == [tick_s(k) for k in range(100, 200)]
    assert first == all_messages[0]
    assert isinstance(log.messages(), Iterator)


def test_missing_file_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(LogReadError, match=r"absent\.mcap: cannot open: No such file"):
        FlightLog(tmp_path / "absent.mcap")


@pytest.mark.parametrize("content", [b"", b"definitely not an MCAP file" * 100])
def test_garbage_is_not_an_mcap_file(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "garbage.mcap"
    path.write_bytes(content)
    with pytest.raises(LogReadError, match=r"garbage\.mcap: not an MCAP file$"):
        FlightLog(path)


def test_crashed_file_points_to_recover(tmp_path: Path) -> None:
    path = write_flight(tmp_path / "crashed.mcap", metrics=False, finish=False)
    with pytest.raises(LogReadError) as caught:
        FlightLog(path)
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: no index")
    assert f"catenary log recover {path} OUT.mcap" in message


def test_cut_file_points_to_recover(flight: Path, tmp_path: Path) -> None:
    data = flight.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 3 // 4])
    with pytest.raises(LogReadError, match="catenary log recover"):
        FlightLog(cut)


# --- ReplaySource -------------------------------------------------------------------------------


def test_state_at_is_the_latest_message_of_each_topic(
    flight: Path, all_messages: list[LoggedMessage]
) -> None:
    times = [
        tick_s(0),
        tick_s(1),
        tick_s(600) - 1e-4,
        tick_s(600),
        (tick_s(1000) + tick_s(1001)) / 2,
        tick_s(1799),
        tick_s(TICKS - 1),
        tick_s(TICKS - 1) + 10.0,
    ]
    with FlightLog(flight) as log:
        replay = ReplaySource(log)
        for time_s in times:
            replay.seek(time_s)
            assert replay.state_at(time_s) == latest_by_brute_force(all_messages, time_s)
        assert replay.state_at(tick_s(0) - 1.0) == {}
    # /station/phase changes rarely: at 15 s its latest is 13 s back, beyond the first window.
    assert latest_by_brute_force(all_messages, tick_s(1799))["/station/phase"].time_s == tick_s(600)


def test_advance_plays_every_message_once_in_order(
    flight: Path, all_messages: list[LoggedMessage]
) -> None:
    start = tick_s(300) + 1e-3
    steps = (1 / 60, 0.0, 0.004, 0.25, 1 / 120, 1.3, 1e-7)
    with FlightLog(flight) as log:
        replay = ReplaySource(log)
        replay.seek(start)
        played: list[LoggedMessage] = []
        runs: list[list[LoggedMessage]] = []
        k = 0
        while replay.time_s < log.end_s:
            before = replay.time_s
            run = replay.advance(steps[k % len(steps)])
            assert all(before < message.time_s <= replay.time_s for message in run)
            runs.append(run)
            played += run
            k += 1
        assert replay.advance(1.0) == []
        assert replay.time_s == log.end_s
    assert played == [message for message in all_messages if message.time_s > start]
    assert sum(1 for run in runs if run) > 40


def test_seek_restarts_playback_anywhere(flight: Path, all_messages: list[LoggedMessage]) -> None:
    with FlightLog(flight) as log:
        replay = ReplaySource(log)
        assert replay.time_s == log.start_s
        first = replay.advance(0.1)
        replay.seek(tick_s(2000))
        late = replay.advance(0.05)
        replay.seek(tick_s(10))
        early = replay.advance(0.05)
        replay.seek(-1e12)
        assert replay.time_s == log.start_s
        replay.seek(1e12)
        assert replay.time_s == log.end_s
        with pytest.raises(ValueError, match="dt_s must be >= 0"):
            replay.advance(-0.1)
        with pytest.raises(ValueError, match="time_s must be finite"):
            replay.seek(math.inf)

    def between(low: float, high: float) -> list[LoggedMessage]:
        return [message for message in all_messages if low < message.time_s <= high]

    assert first == between(tick_s(0), tick_s(0) + 0.1)
    assert late == between(tick_s(2000), tick_s(2000) + 0.05)
    assert early == between(tick_s(10), tick_s(10) + 0.05)


def test_phase_marks(flight: Path) -> None:
    with FlightLog(flight) as log:
        marks = ReplaySource(log).phase_marks()
    assert marks == [
        PhaseMark(tick_s(tick), step, action, state) for tick, step, action, state, _ in PHASES
    ]


# --- a 30-minute flight --------------------------------------------------------------------------

LONG_TOPICS = ("/box/state", "/cf1/state", "/cf2/state", "/station/tick")
LONG_TICKS = 30 * 60 * RATE_HZ
LONG_PHASE_EVERY = 5 * 60 * RATE_HZ
"""A /station/phase message every 5 minutes: a sparse topic far behind most times."""


@pytest.fixture(scope="module")
def long_flight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """30 minutes at 120 Hz on four topics (864 000 messages), tiny payloads, zstd chunks."""
    path = tmp_path_factory.mktemp("long") / "long.mcap"
    with path.open("wb") as stream:
        writer = Writer(stream, chunk_size=256 * 1024, compression=CompressionType.ZSTD)
        writer.start()
        schema = writer.register_schema("tiny", "jsonschema", b'{"type": "object"}')
        channels = [writer.register_channel(topic, "json", schema) for topic in LONG_TOPICS]
        phase = writer.register_channel("/station/phase", "json", schema)
        add = writer.add_message
        for k in range(LONG_TICKS):
            ns = tick_ns(k)
            data = b'{"k": %d}' % k
            if k % LONG_PHASE_EVERY == 0:
                add(phase, ns, data, ns)
            for channel in channels:
                add(channel, ns, data, ns)
        writer.finish()
    return path


def _random_times(count: int) -> list[float]:
    rng = random.Random(7)
    return [tick_s(0) + rng.uniform(0.0, LONG_TICKS / RATE_HZ) for _ in range(count)]


def _latest_tick(time_s: float) -> int:
    """The last tick at or before ``time_s``, from the schedule."""
    k = math.floor((time_s - tick_s(0)) * RATE_HZ)
    while tick_s(k + 1) <= time_s:
        k += 1
    while tick_s(k) > time_s:
        k -= 1
    return k


@pytest.mark.slow
def test_long_flight_seek_and_state_at_are_fast_and_exact(long_flight: Path) -> None:
    with FlightLog(long_flight) as log:
        assert log.end_s - log.start_s == pytest.approx((LONG_TICKS - 1) / RATE_HZ)
        replay = ReplaySource(log)
        for time_s in _random_times(8):
            started = time.perf_counter()
            replay.seek(time_s)
            state = replay.state_at(time_s)
            elapsed = time.perf_counter() - started
            assert elapsed < 1.0, f"seek + state_at at {time_s - log.start_s:.1f} s: {elapsed} s"
            k = _latest_tick(time_s)
            assert {topic: m.data["k"] for topic, m in state.items()} == {
                **dict.fromkeys(LONG_TOPICS, k),
                "/station/phase": k - k % LONG_PHASE_EVERY,
            }
            started = time.perf_counter()
            played = replay.advance(2.0)
            assert time.perf_counter() - started < 1.0
            assert [m.data["k"] for m in played[:: len(LONG_TOPICS)]] == list(
                range(k + 1, _latest_tick(replay.time_s) + 1)
            )


@pytest.mark.slow
def test_long_flight_seeking_keeps_memory_bounded(long_flight: Path) -> None:
    with FlightLog(long_flight) as log:
        replay = ReplaySource(log)
        tracemalloc.start()
        try:
            for time_s in _random_times(3):
                replay.seek(time_s)
                replay.state_at(time_s)
                replay.advance(0.5)
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
    assert peak < 50 * 2**20, f"peak {peak / 2**20:.1f} MiB"
