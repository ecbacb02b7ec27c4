"""Salvage a flight log cut short by a crash.

A log whose program died (``SIGKILL``, power cut, an interpreter crash) is an MCAP file with no
summary and a torn last record: ``<path>.part``. Everything before the tear is intact, because
the writer closes a chunk and flushes at least once a second. :class:`RecordScan` reads such a
file front to back and stops cleanly at the tear; :func:`recover` copies every schema, channel,
message (with its original log and publish times), metadata record and attachment it finds into
a fresh, indexed MCAP file. It works just as well on a complete file (it then copies it).
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import zstandard
from mcap.exceptions import McapError
from mcap.records import (
    Attachment,
    Channel,
    Header,
    McapRecord,
    Message,
    Metadata,
    Schema,
)
from mcap.stream_reader import StreamReader
from mcap.writer import MCAP0_MAGIC, CompressionType, Writer

READ_ERRORS = (McapError, struct.error, ValueError, zstandard.ZstdError, RuntimeError)
"""What reading a torn or garbled record raises: end of file, short fields, bad lengths, bad
UTF-8, truncated zstd data (``ZstdError``) or lz4 data (``RuntimeError``)."""

_CHUNK_SIZE = 1024 * 1024
"""Uncompressed chunk size of recovered files (bytes)."""


class LogError(Exception):
    """A flight log that cannot be read or recovered; the message is one line, for people."""


@dataclass(frozen=True, slots=True)
class RecoveryReport:
    """What :func:`recover` salvaged.

    Attributes:
        messages: messages copied.
        channels: channels copied.
        schemas: schemas copied.
        tail_error: why reading stopped before the end (e.g. ``"EndOfFile"``), or ``None``
            if the input was a complete MCAP file.
        duration_s: time from the first to the last copied message's log time (s).
    """

    messages: int
    channels: int
    schemas: int
    tail_error: str | None
    duration_s: float


class RecordScan:
    """The records of an MCAP file in file order, up to its end or its first torn record.

    Chunks are decompressed and their schemas, channels and messages yielded one by one. A
    complete file's summary section repeats its schemas and channels (same ids) after the
    messages. Iterate once; then :attr:`tail_error` says why the scan stopped.

    Args:
        path: the MCAP file (complete, or torn by a crash).

    Raises:
        LogError: the file does not exist, cannot be read, or does not start with the MCAP
            magic.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.tail_error: str | None = None
        try:
            with self.path.open("rb") as stream:
                magic = stream.read(len(MCAP0_MAGIC))
        except FileNotFoundError:
            raise LogError(f"{self.path}: no such file") from None
        except OSError as exc:
            raise LogError(f"{self.path}: cannot read ({exc.strerror})") from None
        if magic != MCAP0_MAGIC:
            raise LogError(f"{self.path}: not an MCAP file (bad magic)")

    def __iter__(self) -> Iterator[McapRecord]:
        with self.path.open("rb") as stream:
            records = StreamReader(stream, skip_magic=False).records
            while True:
                try:
                    record = next(records)
                except StopIteration:
                    return
                except READ_ERRORS as exc:
                    text = str(exc)
                    self.tail_error = (
                        f"{type(exc).__name__}: {text}" if text else type(exc).__name__
                    )
                    return
                yield record


def recover(
    broken_path: str | os.PathLike[str], out_path: str | os.PathLike[str]
) -> RecoveryReport:
    """Copy everything readable of a (possibly torn) MCAP file into a new valid one.

    The output is written next to ``out_path`` and renamed into place when complete, so
    ``out_path`` is never left half-written.

    Args:
        broken_path: the torn ``.part`` file (or any MCAP file).
        out_path: the recovered file; replaced if it exists.

    Returns:
        What was copied, and why the input ended early if it did.

    Raises:
        LogError: the input is missing, unreadable, not MCAP or has no complete header, the
            output is the input, or the output cannot be written.
    """
    scan = RecordScan(broken_path)
    out = Path(out_path)
    if out.resolve() == scan.path.resolve() or (out.exists() and out.samefile(scan.path)):
        raise LogError(f"{out}: is the file being recovered; give another output path")
    records = iter(scan)
    header = next(records, None)
    if not isinstance(header, Header):
        raise LogError(f"{scan.path}: no complete MCAP header, nothing to recover")
    partial = out.with_name(f"{out.name}.recovering")
    try:
        with partial.open("wb") as stream:
            report = _copy(
                header,
                records,
                scan,
                Writer(stream, compression=CompressionType.ZSTD, chunk_size=_CHUNK_SIZE),
            )
        os.replace(partial, out)
    except OSError as exc:
        partial.unlink(missing_ok=True)
        raise LogError(f"{out}: cannot write ({exc.strerror})") from None
    return report


def _copy(
    header: Header, records: Iterator[McapRecord], scan: RecordScan, writer: Writer
) -> RecoveryReport:
    """Write ``records`` into ``writer`` with fresh schema and channel ids, then finish."""
    writer.start(profile=header.profile, library=header.library)
    schema_ids: dict[int, int] = {}  # old id → new id
    channel_ids: dict[int, int] = {}
    messages = 0
    first_ns = last_ns = 0
    for record in records:
        if isinstance(record, Message):
            channel_id = channel_ids.get(record.channel_id)
            if channel_id is None:
                continue  # its channel record was lost: the message cannot be interpreted
            writer.add_message(
                channel_id, record.log_time, record.data, record.publish_time, record.sequence
            )
            first_ns = min(first_ns, record.log_time) if messages else record.log_time
            last_ns = max(last_ns, record.log_time)
            messages += 1
        elif isinstance(record, Schema):
            if record.id not in schema_ids:
                schema_ids[record.id] = writer.register_schema(
                    record.name, record.encoding, record.data
                )
        elif isinstance(record, Channel):
            if record.id not in channel_ids:
                channel_ids[record.id] = writer.register_channel(
                    record.topic,
                    record.message_encoding,
                    schema_ids.get(record.schema_id, 0),
                    record.metadata,
                )
        elif isinstance(record, Metadata):
            writer.add_metadata(record.name, record.metadata)
        elif isinstance(record, Attachment):
            writer.add_attachment(
                record.create_time, record.log_time, record.name, record.media_type, record.data
            )
    writer.finish()
    return RecoveryReport(
        messages=messages,
        channels=len(channel_ids),
        schemas=len(schema_ids),
        tail_error=scan.tail_error,
        duration_s=(last_ns - first_ns) / 1e9,
    )
