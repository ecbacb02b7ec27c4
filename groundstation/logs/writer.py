"""The flight log writer: JSON messages into an MCAP file, off the control tick, crash-safe.

:class:`FlightLogWriter` owns one file. The control loop calls :meth:`FlightLogWriter.submit`,
which only puts ``(topic, log time, dict)`` into a bounded queue and never blocks; a thread of
the writer's own encodes each dict as JSON and appends it to a zstd-compressed chunk. Once a
second (``flush_period_s``) the thread closes the chunk in progress, writes it out and fsyncs,
so a process killed at any moment loses at most the last second or so: what is on disk is a
torn but readable MCAP file that :func:`groundstation.logs.recover.recover` turns back into a
valid one.

The file is written as ``<path>.part``; :meth:`FlightLogWriter.close` drains the queue, writes
the closing metadata (the flight's metrics), the summary and the index, and renames it to
``<path>``. A ``.part`` file therefore always means a flight that did not end cleanly. If the
program ends without calling ``close`` (an exception in the flight loop), the thread notices
that the main thread has finished and closes the file itself.

The thread is not a daemon: the interpreter waits for it, so the file is finished before the
process exits. The station's flight log runs this writer in a process of its own
(:mod:`groundstation.logs.pipe`), which submits the messages it makes of the station's
packed reports.
"""

from __future__ import annotations

import json
import logging
import os
import threading
import time
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import msgspec
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, IndexType, Writer

from groundstation import __version__
from groundstation.logs.chunk_index import pack_chunk_indexes

_LOG = logging.getLogger(__name__)

_IDLE_S = 0.002
"""How long the thread sleeps when there is nothing to write (s)."""

_Item = tuple[str, int, Mapping[str, Any]]
"""A submitted message: topic, log time (ns), JSON object."""

_NOTHING = object()
"""Stands for an empty poll, so the flush timer is checked then too."""

_BATCH = 256
"""Most messages taken from the queue at once between flush checks."""

_INDEXES = IndexType.ALL & ~IndexType.MESSAGE
"""The summary indexes chunks, attachments and metadata, not each chunk's messages: the mcap
writer keeps every index entry in memory until the file is finished, and message indexes
(one per channel per chunk, a chunk a second) made that ~110 kB per minute of flight; chunk
indexes alone were ~25 kB, ~4 kB packed (:mod:`~.chunk_index`). Readers find messages by
chunk (one second of flight each)."""

_MAX_TIME_NS = 2**64 - 1
"""MCAP times are unsigned 64-bit nanoseconds."""

_ENCODE = msgspec.json.Encoder().encode
"""Compact JSON (msgspec: ~10× the stdlib's speed). It writes NaN and infinity as null, and
our schemas allow no null, so a null value in the output can only be a NaN or an infinity."""

_UNENCODABLE = (TypeError, msgspec.EncodeError, RecursionError)
"""What encoding raises for non-JSON types and reference cycles."""


class UnwritableError(ValueError):
    """A message that cannot be written; the reason in words."""


def check_log_time(log_time_ns: int) -> None:
    """Raises :class:`UnwritableError` unless ``log_time_ns`` is an integer MCAP can hold."""
    if type(log_time_ns) is not int or not 0 <= log_time_ns <= _MAX_TIME_NS:
        raise UnwritableError(f"log time {log_time_ns!r} is not an integer in [0, 2**64) ns")


def encode_json(message: object) -> bytes:
    """``message`` as compact JSON.

    Raises:
        UnwritableError: it is not JSON-encodable (NaN, infinity, non-JSON types, cycles).
    """
    try:
        data = _ENCODE(message)
    except _UNENCODABLE as exc:
        raise UnwritableError(f"not JSON-encodable ({exc})") from None
    if b":null" in data or b",null" in data or b"[null" in data:
        raise UnwritableError("not JSON-encodable (NaN or infinity)")
    return data


def check_topics(schemas: Mapping[str, object], topics: Mapping[str, str]) -> None:
    """Raises ValueError if a topic names a schema that is not in ``schemas``."""
    unknown = sorted({name for name in topics.values() if name not in schemas})
    if unknown:
        raise ValueError(f"topics name schemas that are not given: {', '.join(unknown)}")


class Rejections:
    """Messages that could not be written: counted, and said once per topic."""

    __slots__ = ("_topics", "count")

    def __init__(self) -> None:
        self.count = 0
        self._topics: set[str] = set()

    def note(self, topic: str, reason: str) -> None:
        self.count += 1
        if topic not in self._topics:
            self._topics.add(topic)
            _LOG.warning("flight log: message on %s not written: %s", topic, reason)


Attachment = tuple[str, str, bytes]
"""``(name, media type, data)`` of a file stored in the log, e.g. the mission YAML."""


@dataclass(frozen=True, slots=True)
class LogStats:
    """What a closed flight log holds.

    Attributes:
        path: the finished MCAP file.
        messages: messages written.
        dropped: messages refused because the queue was full.
        rejected: messages that could not be written: not JSON-encodable (NaN, infinity,
            non-JSON types), a topic without a schema, or a log time outside MCAP's range.
        bytes: size of the file (bytes).
    """

    path: Path
    messages: int
    dropped: int
    rejected: int
    bytes: int


class FlightLogWriter:
    """Writes one flight's MCAP log from a thread of its own.

    Channels are registered on their topic's first message, each with the JSON Schema named
    by ``topics``; metadata records and attachments are written at once, before any message.

    Args:
        path: the finished log's path; it is written as ``path + ".part"`` until closed.
        schemas: JSON Schema of each schema name.
        topics: schema name of each topic that may be submitted.
        metadata: metadata records written first, name → ``{key: value}`` (e.g. ``"flight"``
            with the software version, the command line and the mission's name).
        attachments: files stored in the log, ``(name, media type, data)`` (e.g.
            ``("mission.yaml", "text/yaml", ...)``).
        queue_size: messages waiting to be written before new ones are dropped.
        flush_period_s: longest time a written message stays in memory before it reaches the
            file (s); a crash loses about this much of the flight.
        chunk_size: uncompressed size at which a chunk is written even before the flush
            period is up (bytes).
        file: ``path + ".part"`` already created and opened for writing, if the caller made
            it (the log process is given the station's); the writer closes it.

    Raises:
        ValueError: a topic names a schema that is not in ``schemas``.
        TypeError: a schema is not JSON-encodable (ValueError if it holds NaN or infinity).
        OSError: the ``.part`` file cannot be created or written.
    """

    __slots__ = (
        "_abandoned",
        "_capacity",
        "_close_lock",
        "_closed",
        "_drop_lock",
        "_dropped",
        "_extra_metadata",
        "_failure",
        "_file",
        "_flush_period_s",
        "_items",
        "_messages",
        "_part",
        "_path",
        "_rejected",
        "_schema_data",
        "_stats",
        "_stop",
        "_thread",
        "_topics",
        "_writer",
    )

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        schemas: Mapping[str, dict[str, Any]],
        topics: Mapping[str, str],
        metadata: Mapping[str, Mapping[str, str]],
        attachments: Sequence[Attachment],
        queue_size: int = 50_000,
        flush_period_s: float = 1.0,
        chunk_size: int = 256 * 1024,
        file: BinaryIO | None = None,
    ) -> None:
        check_topics(schemas, topics)
        self._schema_data = {
            name: json.dumps(schema, allow_nan=False, separators=(",", ":")).encode()
            for name, schema in schemas.items()
        }
        self._topics = dict(topics)
        self._path = Path(path)
        self._part = Path(f"{self._path}.part")
        self._flush_period_s = flush_period_s
        # Submitted messages (None, queued by close, stops the thread): a deque bounded by
        # hand — appends and pops are atomic, without queue.Queue's locking on every message;
        # the thread polls it every 2 ms when it is empty.
        self._items: deque[_Item | None] = deque()
        self._capacity = queue_size
        self._closed = False
        self._close_lock = threading.Lock()
        self._drop_lock = threading.Lock()
        self._stop = threading.Event()
        self._dropped = 0
        self._messages = 0
        self._rejected = Rejections()
        self._abandoned = False
        self._extra_metadata: Mapping[str, Mapping[str, str]] = {}
        self._failure: Exception | None = None
        self._stats: LogStats | None = None

        self._file = self._part.open("wb") if file is None else file
        try:
            self._writer = Writer(
                self._file,
                chunk_size=chunk_size,
                compression=CompressionType.ZSTD,
                index_types=_INDEXES,
            )
            pack_chunk_indexes(self._writer)
            self._writer.start(
                profile="", library=f"catenary-groundstation {__version__}; {LIBRARY_IDENTIFIER}"
            )
            now_ns = time.time_ns()
            for name, values in metadata.items():
                self._writer.add_metadata(name, dict(values))
            for name, media_type, data in attachments:
                self._writer.add_attachment(now_ns, now_ns, name, media_type, data)
            self._sync()
        except BaseException:
            self._file.close()
            self._part.unlink()
            raise
        self._thread = threading.Thread(target=self._run, name="flight-log-writer", daemon=False)
        self._thread.start()

    @property
    def dropped(self) -> int:
        """Messages refused so far because the queue was full."""
        return self._dropped

    @property
    def pending(self) -> int:
        """Messages submitted and not yet written."""
        return len(self._items)

    @property
    def full(self) -> bool:
        """Whether :meth:`submit` would refuse a message now (and count it as dropped)."""
        return len(self._items) >= self._capacity

    def submit(self, topic: str, log_time_ns: int, message: Mapping[str, Any]) -> bool:
        """Queue a message for writing; never blocks, never encodes.

        The message is encoded later, in the writer's thread: do not change it afterwards.

        Args:
            topic: one of the writer's topics.
            log_time_ns: the message's log time (and publish time) (ns since the Unix epoch).
            message: the JSON object to write.

        Returns:
            ``True`` if queued; ``False`` if the writer is closed or the queue is full (the
            message is then counted in :attr:`dropped`).
        """
        if self._closed:
            return False
        if len(self._items) >= self._capacity:
            with self._drop_lock:
                self._dropped += 1
            return False
        self._items.append((topic, log_time_ns, message))
        return True

    def close(self, extra_metadata: Mapping[str, Mapping[str, str]] = {}) -> LogStats:
        """Write every queued message, then ``extra_metadata``, finish and rename the file.

        Calling it again returns the same stats and writes nothing.

        Args:
            extra_metadata: metadata records written last, name → ``{key: value}`` (e.g.
                ``"metrics"`` with ``{"json": ...}``).

        Returns:
            What the finished file holds.

        Raises:
            OSError: writing failed; the ``.part`` file is left for recovery.
        """
        return self._end(extra_metadata, abandon=False)

    def abandon(self) -> LogStats:
        """Write every queued message and make the file durable, but do not finish it: the
        ``.part`` file is left as a crash leaves it, for :func:`~.recover.recover` (the
        station that was writing it is gone). Later calls return the same stats."""
        return self._end({}, abandon=True)

    def _end(self, extra_metadata: Mapping[str, Mapping[str, str]], abandon: bool) -> LogStats:
        with self._close_lock:
            if self._stats is not None:
                return self._stats
            self._closed = True
            self._abandoned = abandon
            self._extra_metadata = extra_metadata
            self._stop.set()
            self._items.append(None)
            self._thread.join()
            if self._failure is not None:
                raise self._failure
            with self._drop_lock:
                self._dropped += len(self._items)  # submitted while close was starting
            path = self._part if abandon else self._path
            self._stats = LogStats(
                path=path,
                messages=self._messages,
                dropped=self._dropped,
                rejected=self._rejected.count,
                bytes=path.stat().st_size,
            )
            return self._stats

    # --- the writer's thread -------------------------------------------------------------------

    def _run(self) -> None:
        try:
            with self._file:
                self._pump()
                if self._abandoned:
                    self._sync()
                    return
                for name, values in self._extra_metadata.items():
                    self._writer.add_metadata(name, dict(values))
                self._writer.finish()
                self._sync()
            os.replace(self._part, self._path)
        except Exception as exc:
            _LOG.exception("flight log: writing failed; %s is left for recovery", self._part)
            self._failure = exc

    def _pump(self) -> None:
        """Write queued messages until closed (or the main thread is gone), flushing on time."""
        items, take = self._items, self._items.popleft
        main = threading.main_thread()
        channels: dict[str, int] = {}
        schema_ids: dict[str, int] = {}
        unflushed = False
        next_flush = time.monotonic() + self._flush_period_s
        while True:
            batch = [take() for _ in range(min(len(items), _BATCH))]
            if not batch:
                if (self._stop.is_set() and not items) or not main.is_alive():
                    return
                time.sleep(_IDLE_S)
            for item in batch or [_NOTHING]:
                if item is None:
                    return
                if item is not _NOTHING:
                    topic, log_time_ns, message = item
                    reason = self._write(topic, log_time_ns, message, channels, schema_ids)
                    if reason is None:
                        unflushed = True
                    else:
                        self._rejected.note(topic, reason)
                now = time.monotonic()
                if now >= next_flush:
                    if unflushed:
                        self._sync()
                        unflushed = False
                    next_flush = now + self._flush_period_s

    def _write(
        self,
        topic: str,
        log_time_ns: int,
        message: Mapping[str, Any],
        channels: dict[str, int],
        schema_ids: dict[str, int],
    ) -> str | None:
        """Encode and add one message; the reason it cannot be written, or ``None``."""
        channel_id = channels.get(topic)
        if channel_id is None:
            schema_name = self._topics.get(topic)
            if schema_name is None:
                return "unknown topic"
            schema_id = schema_ids.get(schema_name)
            if schema_id is None:
                schema_id = self._writer.register_schema(
                    schema_name, "jsonschema", self._schema_data[schema_name]
                )
                schema_ids[schema_name] = schema_id
            channel_id = self._writer.register_channel(topic, "json", schema_id)
            channels[topic] = channel_id
        try:
            check_log_time(log_time_ns)
            data = encode_json(message)
        except UnwritableError as exc:
            return str(exc)
        self._writer.add_message(channel_id, log_time_ns, data, log_time_ns)
        self._messages += 1
        return None

    def _sync(self) -> None:
        """Write out the chunk in progress and make the file durable."""
        self._writer.flush()
        os.fsync(self._file.fileno())
