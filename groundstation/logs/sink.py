"""The station's flight log: ticks and transitions in, MCAP messages out, off the tick.

The station's subscribers hand each tick report to :class:`LogSink` (a put into a bounded
queue: a few microseconds). A thread of its own turns them into messages with the telemetry
encoder and hands those to the file writer, which encodes and writes in its own thread. The
tick never waits on disk; what overflows is counted and reported at the end.
"""

from __future__ import annotations

import json
import queue
import threading
from collections.abc import Mapping

from groundstation.logs.messages import TelemetryEncoder
from groundstation.logs.writer import FlightLogWriter, LogStats
from groundstation.metrics import FlightMetrics
from groundstation.state_machine import Transition
from groundstation.station import TickReport

_STOP = object()


class LogSink:
    """Subscribes to a station and records its flight.

    Args:
        writer: the open MCAP writer.
        encoder: turns reports into messages.
        queue_size: reports waiting to be encoded before new ones are dropped.
    """

    def __init__(
        self, writer: FlightLogWriter, encoder: TelemetryEncoder, queue_size: int = 20_000
    ) -> None:
        self._writer = writer
        self._encoder = encoder
        self._queue: queue.Queue[object] = queue.Queue(maxsize=queue_size)
        self.dropped = 0
        self._thread = threading.Thread(target=self._run, name="log-encoder", daemon=True)
        self._thread.start()

    @property
    def pending(self) -> int:
        """Reports waiting to be encoded plus messages waiting to be written (a backlog, not
        a leak: the queues are bounded, and a flight in real time keeps them near empty)."""
        return self._queue.qsize() + self._writer.pending

    def on_tick(self, report: TickReport) -> None:
        """Station tick subscriber: queue the report (never blocks)."""
        self._put(report)

    def on_transition(self, transition: Transition) -> None:
        """Station transition subscriber: queue it (never blocks)."""
        self._put(transition)

    def _put(self, item: object) -> None:
        try:
            self._queue.put_nowait(item)
        except queue.Full:
            self.dropped += 1

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is _STOP:
                return
            if isinstance(item, Transition):
                messages = self._encoder.transition(item)
            else:
                messages = self._encoder.tick(item, item.box, item.contact, item.in_contact)
            for topic, log_time_ns, message in messages:
                self._writer.submit(topic, log_time_ns, message)

    def close(
        self, metrics: FlightMetrics | None, extra: Mapping[str, Mapping[str, str]] = {}
    ) -> LogStats:
        """Drain, write the metrics, finish the file (idempotent on the writer's side)."""
        self._queue.put(_STOP)
        self._thread.join()
        metadata = dict(extra)
        if metrics is not None:
            metadata["metrics"] = {"json": json.dumps(metrics.to_json_dict(), allow_nan=False)}
        return self._writer.close(metadata)
