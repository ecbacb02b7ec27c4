"""Reading a recorded flight: :class:`FlightLog` for analysis, :class:`ReplaySource` for replay.

A flight log is an indexed MCAP file of JSON messages (DESIGN.md, log channels). Both
classes read through the file's chunk index, so a query touches only the chunks that hold the
asked topics and times, and messages are decoded one at a time as they are yielded: memory stays
bounded by a chunk or two, however long the flight (a 30-minute flight at 120 Hz is about
2.6 million messages). A file without an index (a recording cut short by a crash) is refused
with a :class:`LogReadError` that names the salvage command, ``catenary log recover``.

Times are seconds on the log's clock: a message's ``time_s`` is its MCAP log time (integer
nanoseconds) divided by 10⁹, the flight time the station stamped it with. Time bounds given in
seconds select the messages whose ``time_s`` falls in them, exactly, even where a float cannot
hold every nanosecond (epoch-based clocks).

Nothing here imports the station: a log replays without it.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any, NamedTuple

from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Message
from mcap.summary import Summary

_NS_PER_S = 1_000_000_000
_LOOK_BACK_S = 1.0
"""First look-back window of :meth:`ReplaySource.state_at` (s): every 120 Hz topic is in it."""
_WIDEN = 8
"""Each further look-back window is this many times wider than the one before."""

_Record = tuple[Channel, Message]


class LogReadError(Exception):
    """A flight log that cannot be read; the message is one line, ``FILE: what is wrong``."""


@dataclass(frozen=True, slots=True)
class LoggedMessage:
    """One decoded message of a flight log.

    Attributes:
        topic: the channel's topic, e.g. ``/box/state``.
        time_s: the message's log time (s, the log's clock).
        data: the decoded JSON object.
    """

    topic: str
    time_s: float
    data: dict[str, Any]


class PhaseMark(NamedTuple):
    """One ``/station/phase`` message, for a replay timeline.

    Attributes:
        time_s: when the state changed (s, the log's clock).
        step: index of the plan step (0-based).
        action: what the step does (``takeoff``, ``drag``, ``roll``, ...).
        state: the state entered (``free``, ``action``, ``done``, ...).
    """

    time_s: float
    step: int
    action: str
    state: str


def _ns_at_or_before(time_s: float) -> int:
    """The last nanosecond ``n`` whose time in seconds, ``n / 10⁹`` as a float, is ≤ ``time_s``."""
    ns = round(time_s * _NS_PER_S)
    while ns / _NS_PER_S > time_s:
        ns -= 1
    while (ns + 1) / _NS_PER_S <= time_s:
        ns += 1
    return ns


def _ns_at_or_after(time_s: float) -> int:
    """The first nanosecond ``n`` whose time in seconds, ``n / 10⁹`` as a float, is ≥ ``time_s``."""
    return _ns_at_or_before(math.nextafter(time_s, -math.inf)) + 1


def _finite(name: str, value: float) -> float:
    """``value`` as a float, or a ``ValueError`` naming it when it is not finite."""
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


class FlightLog:
    """An open, indexed flight log (a context manager; :meth:`close` is idempotent).

    Args:
        path: the MCAP file.

    Raises:
        LogReadError: the file is missing or unreadable, is not MCAP, or has no index (a
            recording cut short: salvage it with ``catenary log recover``).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            self._file: IO[bytes] = self.path.open("rb")
        except OSError as exc:
            raise LogReadError(f"{self.path}: cannot open: {exc.strerror or exc}") from None
        try:
            self._reader, self._summary = self._open_index()
        except LogReadError:
            self._file.close()
            raise
        chunks = self._summary.chunk_indexes
        self._start_ns = min((chunk.message_start_time for chunk in chunks), default=0)
        self._end_ns = max((chunk.message_end_time for chunk in chunks), default=0)
        self._flight_start_s: float | None = None

    def _open_index(self) -> tuple[SeekingReader, Summary]:
        """The file's reader and summary, or a :class:`LogReadError` saying why there are none."""
        try:
            reader = SeekingReader(self._file)
        except (McapError, struct.error):
            raise LogReadError(f"{self.path}: not an MCAP file") from None
        recover = f"salvage it with `catenary log recover {self.path} OUT.mcap`"
        try:
            summary = reader.get_summary()
        except (McapError, struct.error, OSError, ValueError):
            summary = None
        if summary is None:
            raise LogReadError(f"{self.path}: no index (the recording was cut short?); {recover}")
        statistics = summary.statistics
        if not summary.chunk_indexes and statistics is not None and statistics.message_count:
            raise LogReadError(f"{self.path}: messages are not chunk-indexed; {recover}")
        return reader, summary

    def close(self) -> None:
        """Close the file; the log cannot be read afterwards."""
        self._file.close()

    @property
    def closed(self) -> bool:
        return self._file.closed

    def __enter__(self) -> FlightLog:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    @property
    def start_s(self) -> float:
        """Log time of the first message (s); 0 for a log without messages."""
        return self._start_ns / _NS_PER_S

    @property
    def flight_start_s(self) -> float:
        """Log time the flight began (s): its first ``/station/tick`` in flight (the arming).

        Before it the station waited on the ground (for Start, for the pre-flight checks);
        those messages stay in the log but no figure counts them. A log without ticks in
        flight starts its flight at its end; one older than the ``in_flight`` field, at its
        first message.
        """
        if self._flight_start_s is None:
            start = None
            for message in self.messages(("/station/tick",)):
                if message.data.get("in_flight", True) is True:
                    start = message.time_s
                    break
            self._flight_start_s = self.end_s if start is None else start
        return self._flight_start_s

    @property
    def end_s(self) -> float:
        """Log time of the last message (s); 0 for a log without messages."""
        return self._end_ns / _NS_PER_S

    @property
    def topics(self) -> tuple[str, ...]:
        """The topics of the log's channels, sorted."""
        return tuple(sorted({channel.topic for channel in self._summary.channels.values()}))

    def messages(
        self,
        topics: Iterable[str] | None = None,
        start_s: float | None = None,
        end_s: float | None = None,
    ) -> Iterator[LoggedMessage]:
        """The messages in log-time order (file order among equal times), decoded one by one.

        Args:
            topics: the topics to read; ``None`` reads every topic.
            start_s: first log time to include (s); ``None`` from the start.
            end_s: last log time to include (s); ``None`` to the end.

        Returns:
            An iterator over each message with ``start_s <= time_s <= end_s``.

        Raises:
            ValueError: if a bound is not finite (at once).
            LogReadError: a message cannot be read or decoded (while iterating).
        """
        starting_at = None if start_s is None else _ns_at_or_after(_finite("start_s", start_s))
        ending_at = None if end_s is None else _ns_at_or_before(_finite("end_s", end_s))
        if starting_at is not None and ending_at is not None and starting_at > ending_at:
            return iter(())
        selected = [topics] if isinstance(topics, str) else topics
        records = self._records(selected, starting_at=starting_at, ending_at=ending_at)
        return map(self._decode, records)

    def metadata(self, name: str) -> dict[str, str] | None:
        """The metadata record called ``name`` (the last one if there are several), or ``None``."""
        found = None
        try:
            for record in self._reader.iter_metadata():
                if record.name == name:
                    found = dict(record.metadata)
        except (McapError, struct.error) as exc:
            raise LogReadError(f"{self.path}: metadata: {exc}") from None
        return found

    def attachment(self, name: str) -> bytes | None:
        """The data of the attachment called ``name`` (the mission file is ``mission.yaml``)."""
        try:
            for record in self._reader.iter_attachments():
                if record.name == name:
                    return bytes(record.data)
        except (McapError, struct.error) as exc:
            raise LogReadError(f"{self.path}: attachments: {exc}") from None
        return None

    def _records(
        self,
        topics: Iterable[str] | None,
        *,
        starting_at: int | None = None,
        starting_after: int | None = None,
        ending_at: int | None = None,
        ending_before: int | None = None,
    ) -> Iterator[_Record]:
        """Undecoded messages in log-time order within the given nanosecond bounds."""
        try:
            for _, channel, message in self._reader.iter_messages(
                None if topics is None else list(topics),
                starting_at=starting_at,
                starting_after=starting_after,
                ending_at=ending_at,
                ending_before=ending_before,
            ):
                yield channel, message
        except (McapError, struct.error) as exc:
            raise LogReadError(f"{self.path}: {exc}") from None

    def _decode(self, record: _Record) -> LoggedMessage:
        """A record as a :class:`LoggedMessage`, or a :class:`LogReadError` saying why not."""
        channel, message = record
        time_s = message.log_time / _NS_PER_S
        where = f"{self.path}: {channel.topic} at {time_s:.6f} s"
        if channel.message_encoding != "json":
            raise LogReadError(f"{where}: message encoding {channel.message_encoding!r}, not json")
        try:
            data = json.loads(message.data)
        except ValueError as exc:
            raise LogReadError(f"{where}: not JSON: {exc}") from None
        if not isinstance(data, dict):
            raise LogReadError(f"{where}: not a JSON object")
        return LoggedMessage(channel.topic, time_s, data)


class ReplaySource:
    """A recorded flight as a time-indexed stream, for the dashboard's replay mode.

    The position :attr:`time_s` means "everything up to and including this time has been
    played": :meth:`state_at` gives the picture at a time, :meth:`advance` the messages after
    the position. Playing forward reads the file sequentially through one open iterator; a
    :meth:`seek` drops it and the next :meth:`advance` opens a new one at the new position
    through the chunk index, so seeking costs about one chunk read wherever it lands.

    Args:
        log: the open flight log; it must stay open while the source is used. The position
            starts at the log's first message.
    """

    def __init__(self, log: FlightLog) -> None:
        self._log = log
        self._position_ns = _ns_at_or_before(log.start_s)
        self._pending: Iterator[_Record] | None = None
        self._next: _Record | None = None

    @property
    def time_s(self) -> float:
        """The current position (s, the log's clock)."""
        return self._position_ns / _NS_PER_S

    def seek(self, time_s: float) -> None:
        """Move the position to ``time_s``, clamped to the log's time span (s)."""
        clamped = min(max(_finite("time_s", time_s), self._log.start_s), self._log.end_s)
        self._position_ns = _ns_at_or_before(clamped)
        self._pending = None
        self._next = None

    def advance(self, dt_s: float) -> list[LoggedMessage]:
        """Play ``dt_s`` seconds forward: the messages in (t, t + dt], in log-time order.

        The position moves to t + dt (not past the log's end), so consecutive calls return
        contiguous runs of messages, none missing and none twice. The caller sets the playback
        speed by how much log time it asks for per call.

        Args:
            dt_s: how far to play (s of log time), ≥ 0.

        Returns:
            The messages after the old position up to and including the new one.

        Raises:
            ValueError: if ``dt_s`` is negative or not finite.
            LogReadError: a message cannot be read or decoded.
        """
        if _finite("dt_s", dt_s) < 0.0:
            raise ValueError(f"dt_s must be >= 0, got {dt_s!r}")
        target = min(self.time_s + dt_s, self._log.end_s)
        end_ns = max(_ns_at_or_before(target), self._position_ns)
        if self._pending is None:
            self._pending = self._log._records(None, starting_after=self._position_ns)
            self._next = next(self._pending, None)
        played: list[LoggedMessage] = []
        while self._next is not None and self._next[1].log_time <= end_ns:
            played.append(self._log._decode(self._next))
            self._next = next(self._pending, None)
        self._position_ns = end_ns
        return played

    def state_at(self, time_s: float) -> dict[str, LoggedMessage]:
        """The latest message of each topic at or before ``time_s``; the position is unchanged.

        Looks back over a window of :data:`_LOOK_BACK_S` before ``time_s``, then, for the topics
        not found there (sparse ones such as ``/station/phase``), over windows further back, each
        :data:`_WIDEN` times wider. The chunk index skips chunks without those topics, so the
        file is not scanned from its start.

        Args:
            time_s: the time to show (s, the log's clock).

        Returns:
            Topic → its latest message; topics without a message by then are absent.

        Raises:
            LogReadError: a message cannot be read or decoded.
        """
        end_ns = _ns_at_or_before(_finite("time_s", time_s)) + 1
        window_ns = round(_LOOK_BACK_S * _NS_PER_S)
        missing = set(self._log.topics)
        latest: dict[str, _Record] = {}
        while missing and end_ns > self._log._start_ns:
            start_ns = max(end_ns - window_ns, self._log._start_ns)
            found: dict[str, _Record] = {}
            for record in self._log._records(
                sorted(missing), starting_at=start_ns, ending_before=end_ns
            ):
                found[record[0].topic] = record
            latest.update(found)
            missing -= found.keys()
            end_ns, window_ns = start_ns, window_ns * _WIDEN
        return {topic: self._log._decode(record) for topic, record in sorted(latest.items())}

    def phase_marks(self) -> list[PhaseMark]:
        """Every ``/station/phase`` message as a timeline mark, in time order.

        Raises:
            LogReadError: a message cannot be read or decoded.
        """
        marks = []
        for message in self._log.messages(["/station/phase"]):
            data = message.data
            try:
                marks.append(
                    PhaseMark(message.time_s, int(data["step"]), data["action"], data["state"])
                )
            except (KeyError, TypeError, ValueError):
                raise LogReadError(
                    f"{self._log.path}: /station/phase at {message.time_s:.6f} s: "
                    "needs step, action and state"
                ) from None
        return marks
