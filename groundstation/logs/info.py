"""What a flight log holds, for ``catenary log info``: duration, channels, flight, transitions.

:func:`log_info` reads a complete log through its summary and index (statistics, channel
records, metadata index), and reads only the chunks holding state transitions
(``/station/phase``) and log lines (``/log``). A log cut by a crash has no summary: it is then
scanned record by record as :mod:`groundstation.logs.recover` does (nothing is written), and the
result says that the file is crashed and how it ends. :func:`format_info` renders either for a
terminal.

Times and rates are the flight's: from its start (the first ``/station/tick`` in flight, the
arming) to the last message. The wait on the ground before it (for Start, for the pre-flight
checks) is in the log and said as such, but dilutes no rate; transitions before the start
have negative times.

Message payloads are JSON and decoded here directly, so this module depends on no other part of
the station.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.writer import MCAP0_MAGIC

from groundstation.logs.recover import READ_ERRORS, RecordScan

PHASE_TOPIC = "/station/phase"
"""State transitions of the plan: ``{timestamp, step, name, action, state, reason}``."""

LOG_TOPIC = "/log"
"""Log lines, ``foxglove.Log``: ``{timestamp, level, message, name, file, line}``."""

TICK_TOPIC = "/station/tick"
"""One per station tick: ``{timestamp, compute_ms, frame_age_ms, missed, in_flight}``."""

_TRANSITION_TOPICS = (PHASE_TOPIC, LOG_TOPIC)

_LEVELS = {0: "UNKNOWN", 1: "DEBUG", 2: "INFO", 3: "WARNING", 4: "ERROR", 5: "FATAL"}
"""``foxglove.LogLevel`` values."""


@dataclass(frozen=True, slots=True)
class ChannelInfo:
    """One channel of a log.

    Attributes:
        topic: the channel's topic.
        schema: name of its schema (``""`` if it has none).
        messages: messages on it.
        rate_hz: messages in flight over the flight's duration (Hz); 0 if it lasts no time.
    """

    topic: str
    schema: str
    messages: int
    rate_hz: float


@dataclass(frozen=True, slots=True)
class AttachmentInfo:
    """A file stored in a log.

    Attributes:
        name: its name (e.g. ``mission.yaml``).
        media_type: its media type (e.g. ``text/yaml``).
        size_bytes: its size (bytes).
    """

    name: str
    media_type: str
    size_bytes: int


@dataclass(frozen=True, slots=True)
class TransitionInfo:
    """A state transition or a log line.

    Attributes:
        time_s: time after the flight's start (s; negative on the ground before it).
        topic: ``/station/phase`` or ``/log``.
        text: one line for people.
    """

    time_s: float
    topic: str
    text: str


@dataclass(frozen=True, slots=True)
class LogInfo:
    """What a flight log holds.

    Attributes:
        path: the file.
        size_bytes: its size (bytes).
        tail_error: ``None`` for a complete file; for a crashed one (no summary), why reading
            it stopped (e.g. ``"EndOfFile"``).
        library: the writer named in the file's header.
        start_ns: log time of the first message (ns); 0 without messages.
        end_ns: log time of the last message (ns); 0 without messages.
        flight_start_ns: log time the flight began (ns): its first tick in flight; the end
            for a log with none, the first message for one older than that field.
        messages: messages in the file.
        channels: its channels, by topic.
        metadata: its metadata records, name → ``{key: value}``.
        attachments: the files stored in it.
        metrics: the flight's metrics, parsed from metadata ``metrics`` ``{"json": ...}``;
            ``None`` if absent or not JSON.
        transitions: ``/station/phase`` and ``/log`` messages in time order.
    """

    path: Path
    size_bytes: int
    tail_error: str | None
    library: str
    start_ns: int
    end_ns: int
    flight_start_ns: int
    messages: int
    channels: tuple[ChannelInfo, ...]
    metadata: Mapping[str, Mapping[str, str]]
    attachments: tuple[AttachmentInfo, ...]
    metrics: Any
    transitions: tuple[TransitionInfo, ...]

    @property
    def crashed(self) -> bool:
        """Whether the file has no summary because its writer never finished it."""
        return self.tail_error is not None

    @property
    def duration_s(self) -> float:
        """The flight's duration: from its start to the last message (s)."""
        return (self.end_ns - self.flight_start_ns) / 1e9

    @property
    def waited_s(self) -> float:
        """Time logged on the ground before the flight's start (s)."""
        return (self.flight_start_ns - self.start_ns) / 1e9


@dataclass(frozen=True, slots=True)
class _Contents:
    """What either way of reading a file gathers, before it becomes a :class:`LogInfo`."""

    library: str
    start_ns: int
    end_ns: int
    flight_start_ns: int
    schemas: Mapping[int, Schema]
    channels: Mapping[int, Channel]
    counts: Mapping[int, int]
    ground_counts: Mapping[int, int]
    """Messages per channel before the flight's start."""
    metadata: Mapping[str, Mapping[str, str]]
    attachments: tuple[AttachmentInfo, ...]
    transitions: tuple[tuple[int, str, bytes], ...]
    """(log time, topic, payload) of every ``/station/phase`` and ``/log`` message."""


def log_info(path: str | os.PathLike[str]) -> LogInfo:
    """Summarise a flight log, complete or crashed.

    Args:
        path: the MCAP file.

    Returns:
        Its duration, channels, metadata, attachments, metrics and transitions.

    Raises:
        LogError: the file is missing, unreadable or not MCAP.
    """
    scan = RecordScan(path)  # checks that it exists and is MCAP
    contents = _read_indexed(scan.path) or _read_scanned(scan)
    duration_s = (contents.end_ns - contents.flight_start_ns) / 1e9

    def rate_hz(channel: Channel) -> float:
        in_flight = contents.counts.get(channel.id, 0) - contents.ground_counts.get(channel.id, 0)
        return in_flight / duration_s if duration_s > 0 else 0.0

    channels = sorted(
        (
            ChannelInfo(
                topic=channel.topic,
                schema=contents.schemas[channel.schema_id].name
                if channel.schema_id in contents.schemas
                else "",
                messages=contents.counts.get(channel.id, 0),
                rate_hz=rate_hz(channel),
            )
            for channel in contents.channels.values()
        ),
        key=lambda c: c.topic,
    )
    return LogInfo(
        path=scan.path,
        size_bytes=scan.path.stat().st_size,
        tail_error=scan.tail_error,
        library=contents.library,
        start_ns=contents.start_ns,
        end_ns=contents.end_ns,
        flight_start_ns=contents.flight_start_ns,
        messages=sum(contents.counts.values()),
        channels=tuple(channels),
        metadata=contents.metadata,
        attachments=contents.attachments,
        metrics=_metrics(contents.metadata),
        transitions=tuple(
            TransitionInfo((t - contents.flight_start_ns) / 1e9, topic, _describe(topic, data))
            for t, topic, data in sorted(contents.transitions, key=lambda m: m[0])
        ),
    )


def _read_indexed(path: Path) -> _Contents | None:
    """Read a complete file through its summary; ``None`` if it has no usable summary."""
    with path.open("rb") as stream:
        stream.seek(0, os.SEEK_END)
        if stream.tell() < 2 * len(MCAP0_MAGIC):
            return None
        stream.seek(-len(MCAP0_MAGIC), os.SEEK_END)
        if stream.read() != MCAP0_MAGIC:
            return None
        stream.seek(0)
        reader = make_reader(stream)
        try:
            summary = reader.get_summary()
        except READ_ERRORS:
            return None
        if summary is None or summary.statistics is None:
            return None
        statistics = summary.statistics
        wanted = [c.topic for c in summary.channels.values() if c.topic in _TRANSITION_TOPICS]
        transitions = (
            tuple(
                (message.log_time, channel.topic, message.data)
                for _, channel, message in reader.iter_messages(topics=wanted)
            )
            if wanted
            else ()
        )
        ground = _GroundCounter()
        for _, channel, message in reader.iter_messages(log_time_order=True):
            if not ground.add(channel, message):
                break
        return _Contents(
            library=reader.get_header().library,
            start_ns=statistics.message_start_time,
            end_ns=statistics.message_end_time,
            flight_start_ns=ground.flight_start_ns(
                statistics.message_start_time, statistics.message_end_time
            ),
            schemas=dict(summary.schemas),
            channels=dict(summary.channels),
            counts=dict(statistics.channel_message_counts),
            ground_counts=ground.ground_counts,
            metadata={record.name: dict(record.metadata) for record in reader.iter_metadata()},
            attachments=tuple(
                AttachmentInfo(index.name, index.media_type, index.data_size)
                for index in summary.attachment_indexes
            ),
            transitions=transitions,
        )


class _GroundCounter:
    """Finds the flight's start in messages read in time order, counting those before it."""

    def __init__(self) -> None:
        self.counts: dict[int, int] = {}
        self._found: int | None = None
        self._ticks_seen = False
        self._instant_ns: int | None = None
        self._instant: dict[int, int] = {}  # messages counted at the latest log time

    @property
    def ground_counts(self) -> dict[int, int]:
        """Messages per channel before the flight's start (none in a log older than it)."""
        return self.counts if self._ticks_seen else {}

    def flight_start_ns(self, start_ns: int, end_ns: int) -> int:
        """The first tick in flight; for a log of ``start_ns`` … ``end_ns`` without one, its
        end, or its start if it is older than the ``in_flight`` field (no ticks say it)."""
        if self._found is not None:
            return self._found
        return end_ns if self._ticks_seen else start_ns

    def add(self, channel: Channel | None, message: Message) -> bool:
        """Count one message; False once the flight's start is found (no more needed).

        The messages of the start's own instant (its tick's /tf, /box/state, …) are the
        flight's, whichever order they were written in.
        """
        if self._found is not None:
            return False
        if channel is not None and channel.topic == TICK_TOPIC:
            self._ticks_seen = True
            if _in_flight(message.data):
                self._found = message.log_time
                for channel_id, count in self._instant.items():
                    self.counts[channel_id] -= count
                return False
        if message.log_time != self._instant_ns:
            self._instant_ns, self._instant = message.log_time, {}
        self._instant[message.channel_id] = self._instant.get(message.channel_id, 0) + 1
        self.counts[message.channel_id] = self.counts.get(message.channel_id, 0) + 1
        return True


def _in_flight(data: bytes) -> bool:
    """Whether a ``/station/tick`` payload is the flight's (a tick without the field is)."""
    try:
        payload = json.loads(data)
    except ValueError:
        return False
    return isinstance(payload, dict) and payload.get("in_flight", True) is True


def _read_scanned(scan: RecordScan) -> _Contents:
    """Read every record of a file that has no summary (a crashed one)."""
    library = ""
    start_ns = end_ns = 0
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    counts: dict[int, int] = {}
    metadata: dict[str, dict[str, str]] = {}
    attachments: list[AttachmentInfo] = []
    transitions: list[tuple[int, str, bytes]] = []
    ground = _GroundCounter()
    for record in scan:
        if isinstance(record, Message):
            start_ns = min(start_ns, record.log_time) if counts else record.log_time
            end_ns = max(end_ns, record.log_time)
            counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
            channel = channels.get(record.channel_id)
            ground.add(channel, record)
            if channel is not None and channel.topic in _TRANSITION_TOPICS:
                transitions.append((record.log_time, channel.topic, record.data))
        elif isinstance(record, Schema):
            schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            channels.setdefault(record.id, record)
        elif isinstance(record, Metadata):
            metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Attachment):
            attachments.append(AttachmentInfo(record.name, record.media_type, len(record.data)))
        elif isinstance(record, Header):
            library = record.library
    return _Contents(
        library=library,
        start_ns=start_ns,
        end_ns=end_ns,
        flight_start_ns=ground.flight_start_ns(start_ns, end_ns),
        schemas=schemas,
        channels=channels,
        counts=counts,
        ground_counts=ground.ground_counts,
        metadata=metadata,
        attachments=tuple(attachments),
        transitions=tuple(transitions),
    )


def _metrics(metadata: Mapping[str, Mapping[str, str]]) -> Any:
    """The parsed ``metrics`` metadata record, or ``None``."""
    text = metadata.get("metrics", {}).get("json")
    if text is None:
        return None
    try:
        return json.loads(text)
    except ValueError:
        return None


def _describe(topic: str, data: bytes) -> str:
    """One line for a ``/station/phase`` or ``/log`` payload."""
    try:
        payload = json.loads(data)
    except ValueError:
        return f"(not JSON: {len(data)} bytes)"
    if not isinstance(payload, dict):
        return f"(not a JSON object: {data[:60]!r})"
    if topic == PHASE_TOPIC:
        return (
            f"phase {payload.get('name', '?')} → {payload.get('state', '?')}: "
            f"{payload.get('reason', '')}"
        )
    level = _LEVELS.get(payload.get("level"), str(payload.get("level", "?")))
    return f"log {level} {payload.get('name', '?')}: {payload.get('message', '')}"


def format_info(info: LogInfo) -> str:
    """Render :func:`log_info`'s result for a terminal (several lines, no trailing newline)."""
    lines = [
        f"{info.path}: {info.duration_s:.1f} s of flight, {info.messages} messages on "
        f"{len(info.channels)} channels, {info.size_bytes} bytes",
    ]
    if info.waited_s > 0:
        lines.append(
            f"before the flight: {info.waited_s:.1f} s on the ground (waiting for Start, "
            "pre-flight checks), logged but not counted; times are from the flight's start"
        )
    if info.crashed:
        lines.append(
            f"CRASHED: no summary (its writer never finished it; the file ends with: "
            f"{info.tail_error}). Figures come from a scan of every record; "
            f"`catenary log recover` makes a valid copy."
        )
    flight = info.metadata.get("flight", {})
    lines += [
        f"software: {flight.get('software_version', '?')} (writer: {info.library})",
        f"command line: {flight.get('command_line', '?')}",
        f"mission: {flight.get('mission', '?')}",
    ]
    width = max((len(c.topic) for c in info.channels), default=5)
    schema_width = max((len(c.schema) for c in info.channels), default=6)
    lines.append("channels:")
    lines.append(
        f"  {'topic':<{width}}  {'schema':<{schema_width}}  {'messages':>8}  {'rate Hz':>8}"
    )
    lines += [
        f"  {c.topic:<{width}}  {c.schema:<{schema_width}}  {c.messages:>8}  {c.rate_hz:>8.1f}"
        for c in info.channels
    ]
    if info.attachments:
        lines.append("attachments:")
        lines += [f"  {a.name} ({a.media_type}, {a.size_bytes} bytes)" for a in info.attachments]
    others = {
        name: values for name, values in info.metadata.items() if name not in ("flight", "metrics")
    }
    if others:
        lines.append("metadata:")
        lines += [
            f"  {name}: " + ", ".join(f"{key}={value}" for key, value in values.items())
            for name, values in others.items()
        ]
    if info.metrics is not None:
        lines.append("metrics:")
        lines += _format_metrics(info.metrics)
    if info.transitions:
        lines.append("transitions:")
        lines += [f"  [{t.time_s:8.2f} s] {t.text}" for t in info.transitions]
    return "\n".join(lines)


def _format_metrics(metrics: Any) -> list[str]:
    """One line per top-level metric; values other than numbers and text are shown as JSON."""
    if not isinstance(metrics, dict):
        return [f"  {json.dumps(metrics)}"]
    return [f"  {key}: {_plain(value)}" for key, value in metrics.items()]


def _plain(value: Any) -> str:
    """A number or text as Python prints it, anything else as compact JSON."""
    if isinstance(value, str | int | float) and not isinstance(value, bool):
        return str(value)
    return json.dumps(value, separators=(", ", ": "))
