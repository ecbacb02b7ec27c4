"""The station's flight log: ticks and transitions in, MCAP messages out, off the tick.

The station's subscribers hand each tick report and transition to :class:`LogSink`, which
packs it as it is (msgpack, ~6 µs a tick) and hands it to the :class:`~.pipe.LogPipe`. The
log's own process unpacks it and turns it into messages with the telemetry encoder
(:class:`TelemetryTranslator`), then compresses and writes them: the encoder and the JSON, ~35
µs a tick, run there, on the other core, not in the tick. The tick never waits on disk; what
overflows is counted and reported at the end.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import msgspec
import numpy as np

from groundstation.logs.messages import Message, TelemetryEncoder
from groundstation.logs.pipe import LogPipe
from groundstation.logs.writer import LogStats
from groundstation.metrics import FlightMetrics
from groundstation.reports import TickReport, Transition

_LOG = logging.getLogger(__name__)

_TICK, _TRANSITION = b"T", b"N"
"""The first byte of a packed report: what follows."""


def _plain(value: object) -> object:
    """msgpack's hook for what it does not know: numpy arrays as lists, numpy scalars (a
    driver's ``np.float64``) as Python numbers."""
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    raise NotImplementedError(f"cannot pack {type(value).__name__}")


def _array(kind: type, value: Any) -> object:
    """msgpack's hook back: lists of floats as read-only arrays, as the station made them."""
    if kind is np.ndarray:
        array = np.array(value, dtype=float)
        array.setflags(write=False)
        return array
    raise NotImplementedError(f"cannot unpack {kind}")


_PACK = msgspec.msgpack.Encoder(enc_hook=_plain).encode


class TelemetryTranslator:
    """The telemetry encoder on the log process's side of the pipe.

    Pickled with the pipe's ``OPEN`` (the encoder holds what it drew from the mission and
    the plan); its decoders are made where it is used.

    Args:
        encoder: the flight's encoder, not used anywhere else.
    """

    def __init__(self, encoder: TelemetryEncoder) -> None:
        self._encoder = encoder
        self._ticks = msgspec.msgpack.Decoder(TickReport, dec_hook=_array)
        self._transitions = msgspec.msgpack.Decoder(Transition, dec_hook=_array)

    def __getstate__(self) -> TelemetryEncoder:
        return self._encoder

    def __setstate__(self, encoder: TelemetryEncoder) -> None:
        self.__init__(encoder)  # type: ignore[misc]

    def messages(self, payload: bytes) -> list[Message]:
        """The messages of a packed tick report or transition."""
        kind, body = payload[:1], memoryview(payload)[1:]
        if kind == _TICK:
            report = self._ticks.decode(body)
            return self._encoder.tick(report, report.box, report.contact, report.in_contact)
        if kind == _TRANSITION:
            return self._encoder.transition(self._transitions.decode(body))
        raise ValueError(f"unknown report kind {kind!r}")


class LogSink:
    """Subscribes to a station and records its flight.

    Args:
        pipe: the open log, made with a :class:`TelemetryTranslator`.
    """

    def __init__(self, pipe: LogPipe) -> None:
        self._pipe = pipe
        self._unpackable = 0

    @property
    def failed(self) -> int:
        """Reports not recorded because packing or encoding them raised (a bug, said once);
        the log process's count is known once closed."""
        return self._unpackable + self._pipe.failed

    @property
    def path(self) -> Path:
        """Where the finished log goes."""
        return self._pipe.path

    @property
    def log_process_id(self) -> int:
        """The id of the process writing the file."""
        return self._pipe.process_id

    @property
    def pending(self) -> int:
        """Bytes waiting for room in the pipe (a backlog, not a leak: the buffer is bounded,
        and a flight in real time keeps it empty)."""
        return self._pipe.pending

    def wait_ready(self, timeout_s: float) -> bool:
        """Wait until the log process is writing, at most ``timeout_s``; whether it is."""
        return self._pipe.wait_ready(timeout_s)

    def flush(self) -> None:
        """Send the pending bytes as far as the pipe takes them now (never blocks)."""
        self._pipe.flush()

    def on_tick(self, report: TickReport) -> None:
        """Station tick subscriber: record the report (never blocks)."""
        self._send(_TICK, report)

    def on_transition(self, transition: Transition) -> None:
        """Station transition subscriber: record it (never blocks)."""
        self._send(_TRANSITION, transition)

    def _send(self, kind: bytes, report: TickReport | Transition) -> None:
        """Pack and send; if packing raises (a bug), say so once: the flight goes on."""
        try:
            payload = kind + _PACK(report)
        except Exception:
            if not self._unpackable:
                _LOG.exception("flight log: a report could not be packed (the flight goes on)")
            self._unpackable += 1
            return
        self._pipe.submit_report(payload)

    def close(
        self, metrics: FlightMetrics | None, extra: Mapping[str, Mapping[str, str]] = {}
    ) -> LogStats:
        """Send the metrics, finish the file (idempotent on the pipe's side)."""
        metadata = dict(extra)
        if metrics is not None:
            metadata["metrics"] = {"json": json.dumps(metrics.to_json_dict(), allow_nan=False)}
        return self._pipe.close(metadata)
