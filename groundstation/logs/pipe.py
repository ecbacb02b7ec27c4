"""The flight log written by a process of its own, fed through a pipe from the station.

Threads of the station's process that encode and write the log share its GIL with the control
loop: at full speed they cost the semicircle drag 18 % of its wall time, the hover 32 %, far
more than their CPU time, because the loop waits for the GIL each time it lets go of it
(docs/simulation.md). So the station's side, :class:`LogPipe`, only appends the station's
packed reports to a buffer that goes into a non-blocking pipe every few ticks. A process
started for the flight (:func:`run_log_process`, from the station's own package, so that it
runs this very code whatever the current directory holds) reads the pipe, turns the
reports into messages with the translator it was given, and runs the
:class:`~.writer.FlightLogWriter`, with its own GIL, on the other core; the writer checks each
message (topic, log time, JSON) and counts and says what it cannot write.

On the pipe, frames of a kind (1 byte), a length (4 bytes, little-endian) and a payload:

- ``OPEN``, first: the writer's arguments and the :class:`Translator` (pickled; both ends
  run this code);
- ``REPORT``: something the translator turns into messages in the log process (the station's
  tick reports and transitions, packed as they are: ~6 µs a tick, against ~35 µs for the
  telemetry encoder and the JSON in the station);
- ``CLOSE``: the closing metadata (pickled); the process finishes the file and prints its
  :class:`~.writer.LogStats` as one JSON line on its stdout.

Its stdout says :data:`READY` first, once ``OPEN`` is taken (its imports done and the file's
header written): a flight against a clock waits for that (:meth:`LogPipe.wait_ready`), so
that the process's start-up does not take the CPU from the flight's first frames.

The ``.part`` file is created by the station (an unwritable path fails there, at once) and
handed to the process. If the pipe ends without ``CLOSE`` — the station was killed — the
process writes everything that reached the pipe, makes it durable and leaves the ``.part``
file for ``catenary log recover``: a SIGKILL loses only what was still in the station's buffer
(under 64 kB or 0.1 s of messages, against a second for a writer in the station's process).
The process runs in a session of its own, so a Ctrl-C at the terminal or a signal to the
station's process group does not stop it before it has written what it got.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import logging
import math
import os
import pickle
import select
import struct
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, BinaryIO, NoReturn, Protocol

from groundstation.logs.writer import Attachment, FlightLogWriter, LogStats, check_topics

OPEN, REPORT, CLOSE = b"O", b"R", b"C"
_FRAME = struct.Struct("<cI")
_SEND_BYTES = 65536
"""Bytes gathered before a send: each write wakes the log process on the other core, which
costs the station more than the copy (at 8 kB, 15 % of its own time in a profile of the
drag)."""
_SEND_PERIOD_S = 0.1
"""The buffer goes into the pipe once it holds this much, or this long after the last send:
a system call every few ticks rather than every tick."""
_START = """
import importlib.util, sys
folder = sys.argv[1]
spec = importlib.util.spec_from_file_location(
    "groundstation", folder + "/__init__.py", submodule_search_locations=[folder]
)
package = sys.modules["groundstation"] = importlib.util.module_from_spec(spec)
spec.loader.exec_module(package)
from groundstation.logs.pipe import run_log_process
run_log_process(sys.argv[2:])
"""
"""The log process's program: the station's own ``groundstation`` package, from the folder
the station imported it from, then :func:`run_log_process`. ``python -m`` would look in the
current directory first, and a checkout of another version there would write the log with
code that does not speak this one's pipe."""
_PACKAGE = Path(__file__).resolve().parent.parent
"""The folder of the ``groundstation`` package this code belongs to."""
READY = b"ready\n"
"""What the log process writes on its stdout once it has taken ``OPEN``."""
_PIPE_BYTES = 1 << 20
"""Pipe capacity asked for (Linux's default is 64 kB: a few hundred ticks of the station)."""
_CLOSE_TIMEOUT_S = 120.0
"""Longest wait for the process to finish the file once closed (it writes ~10⁵ messages/s)."""

Message = tuple[str, int, Mapping[str, Any]]
"""``(topic, log time in ns, JSON object)``."""

_LOG = logging.getLogger(__name__)


class Translator(Protocol):
    """Turns a ``REPORT`` payload into messages, in the log process (pickled with ``OPEN``)."""

    def messages(self, payload: bytes) -> Iterable[Message]: ...


class LogPipe:
    """The station's end: packed reports sent to the log process, never blocking.

    Args:
        path: the finished log's path (written as ``path + ".part"`` until closed).
        schemas, topics, metadata, attachments: as for :class:`~.writer.FlightLogWriter`.
        translator: what turns :meth:`submit_report`'s payloads into messages, if any.
        buffer_bytes: packed reports kept while the pipe is full before new ones are dropped.

    Raises:
        ValueError: a topic names a schema that is not in ``schemas``.
        OSError: the ``.part`` file cannot be created, or the process cannot be started.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        schemas: Mapping[str, dict[str, Any]],
        topics: Mapping[str, str],
        metadata: Mapping[str, Mapping[str, str]],
        attachments: Sequence[Attachment],
        translator: Translator | None = None,
        buffer_bytes: int = 32 << 20,
    ) -> None:
        check_topics(schemas, topics)
        self._buffer = bytearray()
        self._buffer_bytes = buffer_bytes
        self._dropped = 0
        self._failed = 0
        self._sent_s = -math.inf
        self._stats: LogStats | None = None
        self._ready = False
        self.path = Path(path)
        """The finished log's path."""
        part = Path(f"{path}.part")
        read_end, self._fd = os.pipe()
        try:
            with part.open("wb") as file:
                resize = getattr(fcntl, "F_SETPIPE_SZ", None)  # Linux only
                with contextlib.suppress(OSError):  # a smaller pipe: more buffering here
                    if resize is not None:
                        fcntl.fcntl(self._fd, resize, _PIPE_BYTES)
                program = [sys.executable, "-c", _START, str(_PACKAGE)]
                self._process = subprocess.Popen(
                    [*program, str(read_end), str(file.fileno())],
                    pass_fds=(read_end, file.fileno()),
                    stdin=subprocess.DEVNULL,
                    stdout=subprocess.PIPE,
                    start_new_session=True,
                )
        except BaseException:
            os.close(self._fd)
            part.unlink(missing_ok=True)
            raise
        finally:
            os.close(read_end)
        os.set_blocking(self._fd, False)
        options = {
            "path": str(path),
            "schemas": dict(schemas),
            "topics": dict(topics),
            "metadata": {name: dict(values) for name, values in metadata.items()},
            "attachments": list(attachments),
            "translator": translator,
        }
        self._frame(OPEN, pickle.dumps(options))
        self._send()

    @property
    def process_id(self) -> int:
        """The log process's id."""
        return self._process.pid

    @property
    def pending(self) -> int:
        """Bytes encoded and not yet in the pipe."""
        return len(self._buffer)

    @property
    def dropped(self) -> int:
        """Reports dropped so far: the pipe and the buffer were full, or the process died."""
        return self._dropped

    @property
    def failed(self) -> int:
        """Reports the translator could not turn into messages (a bug, said once by the log
        process); known once closed."""
        return self._failed

    def wait_ready(self, timeout_s: float) -> bool:
        """Wait until the process has taken ``OPEN`` and is writing, at most ``timeout_s``;
        whether it is. A process that died says so when closed, not here."""
        if self._ready:
            return True
        stdout = self._process.stdout
        assert stdout is not None
        if select.select([stdout], [], [], timeout_s)[0]:
            # The raw descriptor, not the buffered file: close() reads the rest from it.
            self._ready = os.read(stdout.fileno(), len(READY)) == READY
        return self._ready

    def submit_report(self, payload: bytes) -> None:
        """Send ``payload`` for the translator to turn into messages in the log process;
        never blocks. A report that does not fit the buffer is dropped and counted as one."""
        if self._fd < 0 or len(self._buffer) + len(payload) > self._buffer_bytes:
            self._dropped += 1
            return
        self._frame(REPORT, payload)
        now = time.monotonic()
        if len(self._buffer) >= _SEND_BYTES or now - self._sent_s >= _SEND_PERIOD_S:
            self._sent_s = now
            self._send()

    def flush(self) -> None:
        """Put as much of the buffer into the pipe as it takes now (never blocks): the buffer
        goes otherwise only with a later tick's messages."""
        if self._fd >= 0:
            self._sent_s = time.monotonic()
            self._send()

    def close(self, extra_metadata: Mapping[str, Mapping[str, str]] = {}) -> LogStats:
        """Send what is left and ``extra_metadata``; wait for the process to finish the file.

        Calling it again returns the same stats.

        Raises:
            OSError: the process failed; the ``.part`` file is left for recovery.
        """
        if self._stats is not None:
            return self._stats
        if self._fd >= 0:
            self._frame(CLOSE, pickle.dumps({k: dict(v) for k, v in extra_metadata.items()}))
            os.set_blocking(self._fd, True)
            try:
                while self._buffer:
                    self._write_some()
            except BrokenPipeError:
                self._buffer.clear()
            os.close(self._fd)
            self._fd = -1
        try:
            out, _ = self._process.communicate(timeout=_CLOSE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self._process.kill()
            out, _ = self._process.communicate()
        out = out.removeprefix(READY)  # unless wait_ready read it
        try:
            written = json.loads(out)
        except ValueError:
            raise OSError(
                f"the flight log's process failed (exit {self._process.returncode}); "
                "its .part file is left for `catenary log recover`"
            ) from None
        # Dropped: messages the writer refused on closing, and reports (ticks) that never
        # reached the pipe.
        self._stats = LogStats(
            path=Path(written["path"]),
            messages=written["messages"],
            dropped=written["dropped"] + self._dropped,
            rejected=written["rejected"],
            bytes=written["bytes"],
        )
        self._failed = written["failed"]
        return self._stats

    def _frame(self, kind: bytes, payload: bytes | bytearray) -> None:
        self._buffer += _FRAME.pack(kind, len(payload))
        self._buffer += payload

    def _send(self) -> None:
        """Put as much of the buffer into the pipe as it takes now."""
        try:
            while self._buffer:
                self._write_some()
        except BlockingIOError:
            pass
        except BrokenPipeError:  # the process died: what follows is dropped
            os.close(self._fd)
            self._fd = -1
            self._buffer.clear()

    def _write_some(self) -> None:
        written = os.write(self._fd, self._buffer)
        del self._buffer[:written]


# --- the log process -------------------------------------------------------------------------


def _read_exactly(stream: BinaryIO, size: int) -> bytes | None:
    """``size`` bytes, or None if the pipe ended first."""
    data = stream.read(size)
    return data if data is not None and len(data) == size else None


def _frames(stream: BinaryIO) -> Iterator[tuple[bytes, bytes]]:
    """The pipe's frames until it ends (a torn last frame is the end)."""
    while True:
        header = _read_exactly(stream, _FRAME.size)
        if header is None:
            return
        kind, size = _FRAME.unpack(header)
        payload = _read_exactly(stream, size)
        if payload is None:
            return
        yield kind, payload


def _write(writer: FlightLogWriter, messages: Iterable[Message]) -> None:
    """Hand messages to the writer, waiting for room in its queue first (a refused submit
    would count as dropped): the pipe and the station's buffer hold the rest meanwhile, so
    nothing is dropped here."""
    for topic, log_time_ns, message in messages:
        while writer.full:
            time.sleep(0.002)
        writer.submit(topic, log_time_ns, message)


class _Reports:
    """``REPORT`` payloads through the translator; one that fails is counted, said once."""

    def __init__(self, translator: Translator | None) -> None:
        self._translator = translator
        self.failed = 0

    def messages(self, payload: bytes) -> Iterable[Message]:
        try:
            if self._translator is None:
                raise ValueError("a report, but no translator was given")
            return list(self._translator.messages(payload))
        except Exception:
            if not self.failed:
                _LOG.exception("flight log: a report could not be encoded (the flight goes on)")
            self.failed += 1
            return ()


def serve(
    stream: BinaryIO, file: BinaryIO, ready: Callable[[], None] = lambda: None
) -> tuple[LogStats, int] | None:
    """Write the log the pipe ``stream`` carries into the opened ``.part`` ``file``; the
    stats and the reports that failed. ``ready`` is called once ``OPEN`` is taken."""
    frames = _frames(stream)
    first = next(frames, None)
    if first is None or first[0] != OPEN:
        file.close()
        return None
    options = pickle.loads(first[1])
    writer = FlightLogWriter(
        options["path"],
        schemas=options["schemas"],
        topics=options["topics"],
        metadata=options["metadata"],
        attachments=options["attachments"],
        file=file,
    )
    reports = _Reports(options["translator"])
    ready()
    for kind, payload in frames:
        if kind == REPORT:
            _write(writer, reports.messages(payload))
        elif kind == CLOSE:
            return writer.close(pickle.loads(payload)), reports.failed
    return writer.abandon(), reports.failed


def _say_ready() -> None:
    with contextlib.suppress(BrokenPipeError):  # the station is gone; write what came
        os.write(sys.stdout.fileno(), READY)


def run_log_process(argv: Sequence[str]) -> NoReturn:
    """The log process, given ``READ_FD FILE_FD``: serve one flight's log, then leave."""
    code = _serve_descriptors(int(argv[0]), int(argv[1]))
    # The file is written, synced and renamed, and the stats are sent: leave without the
    # interpreter's teardown (~30 ms of freeing modules), which the station would wait for.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _serve_descriptors(read_fd: int, file_fd: int) -> int:
    """Serve the log from the pipe's read end into the ``.part`` file; the exit code."""
    with os.fdopen(read_fd, "rb") as stream:
        served = serve(stream, os.fdopen(file_fd, "wb"), _say_ready)
    if served is None:
        return 1
    stats, failed = served
    written = {
        "path": str(stats.path),
        "messages": stats.messages,
        "dropped": stats.dropped,
        "rejected": stats.rejected,
        "bytes": stats.bytes,
        "failed": failed,
    }
    with contextlib.suppress(BrokenPipeError):  # the station is gone; the file is written
        print(json.dumps(written), flush=True)
    return 0
