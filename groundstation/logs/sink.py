"""The station's flight log: ticks and transitions in, MCAP messages out, off the tick.

The station's subscribers hand each tick report to :class:`LogSink`, which turns it into
messages with the telemetry encoder and hands them to the :class:`~.pipe.LogPipe`: encoded
there and sent to the log's own process, which compresses and writes them (~0.1 ms a tick on
the station's side, measured in docs/simulation.md). The tick never waits on disk; what
overflows is counted and reported at the end.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Mapping

from groundstation.logs.messages import Message, TelemetryEncoder
from groundstation.logs.pipe import LogPipe
from groundstation.logs.writer import LogStats
from groundstation.metrics import FlightMetrics
from groundstation.state_machine import Transition
from groundstation.station import TickReport

_LOG = logging.getLogger(__name__)


class LogSink:
    """Subscribes to a station and records its flight.

    Args:
        pipe: the open log.
        encoder: turns reports into messages.
    """

    def __init__(self, pipe: LogPipe, encoder: TelemetryEncoder) -> None:
        self._pipe = pipe
        self._encoder = encoder
        self.failed = 0
        """Reports not recorded because encoding them raised (a bug, said once)."""

    @property
    def log_process_id(self) -> int:
        """The id of the process writing the file."""
        return self._pipe.process_id

    @property
    def pending(self) -> int:
        """Bytes waiting for room in the pipe (a backlog, not a leak: the buffer is bounded,
        and a flight in real time keeps it empty)."""
        return self._pipe.pending

    def flush(self) -> None:
        """Send the pending bytes as far as the pipe takes them now (never blocks)."""
        self._pipe.flush()

    def on_tick(self, report: TickReport) -> None:
        """Station tick subscriber: record the report (never blocks)."""
        self._record(
            lambda: self._encoder.tick(report, report.box, report.contact, report.in_contact)
        )

    def on_transition(self, transition: Transition) -> None:
        """Station transition subscriber: record it (never blocks)."""
        self._record(lambda: self._encoder.transition(transition))

    def _record(self, encode: Callable[[], list[Message]]) -> None:
        """Send what ``encode`` makes; if it raises (a bug), say so once: the flight goes on."""
        try:
            messages = encode()
        except Exception:
            if not self.failed:
                _LOG.exception("flight log: a report could not be encoded (the flight goes on)")
            self.failed += 1
            return
        self._pipe.submit(messages)

    def close(
        self, metrics: FlightMetrics | None, extra: Mapping[str, Mapping[str, str]] = {}
    ) -> LogStats:
        """Send the metrics, finish the file (idempotent on the pipe's side)."""
        metadata = dict(extra)
        if metrics is not None:
            metadata["metrics"] = {"json": json.dumps(metrics.to_json_dict(), allow_nan=False)}
        return self._pipe.close(metadata)
