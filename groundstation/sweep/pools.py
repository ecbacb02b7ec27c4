"""Where a sweep's flights run: this machine's cores, or a Dask distributed cluster.

Both pools take :class:`~groundstation.sweep.worker.FlightJob` s and hand back futures of
:class:`~groundstation.sweep.worker.FlightOutcome` s as they finish; neither schedules
anything itself. :class:`LocalPool` is a ``concurrent.futures`` thread pool of N slots, each
supervising one ``catenary fly`` process at a time (so N flights fly at once, each in its own
process). :class:`DaskPool` submits the same function to ``dask.distributed.Client(address)``,
whose workers (given ``--nthreads 1``, one flight per worker) run it where they are.

Dask is imported only by :class:`DaskPool`.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor, as_completed
from typing import Any, Protocol

from groundstation.sweep.worker import FlightJob, FlightOutcome, run_flight, stop_all

CONNECT_TIMEOUT_S = 10.0


class PoolError(Exception):
    """The cluster cannot be reached; one line for people."""


class Pool(Protocol):
    """Runs flights and yields their futures as they finish."""

    def submit(self, job: FlightJob) -> Any: ...

    def as_completed(self, futures: Iterable[Any]) -> Iterator[Any]: ...

    def stop(self) -> None:
        """Drop the flights not started, stop the ones flying (as far as the pool can)."""

    def close(self) -> None: ...


def default_workers() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


class LocalPool:
    """``workers`` flights at once on this machine."""

    def __init__(self, workers: int) -> None:
        self._executor = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="slot")

    def submit(self, job: FlightJob) -> Future[FlightOutcome]:
        return self._executor.submit(run_flight, job)

    def as_completed(self, futures: Iterable[Future[FlightOutcome]]) -> Iterator[Any]:
        return as_completed(list(futures))

    def stop(self) -> None:
        self._executor.shutdown(wait=False, cancel_futures=True)
        stop_all()  # the flights flying are killed; their threads then return

    def close(self) -> None:
        self._executor.shutdown(wait=True, cancel_futures=True)


class DaskPool:
    """Flights on the Dask cluster whose scheduler is at ``address`` (``tcp://HOST:PORT``)."""

    def __init__(self, address: str) -> None:
        from distributed import Client

        try:
            self._client = Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise PoolError(f"--cluster {address}: cannot reach the scheduler ({reason})") from None
        self._futures: list[Any] = []
        self._run = uuid.uuid4().hex[:8]

    def submit(self, job: FlightJob) -> Any:
        flight = job.flight
        key = f"flight-{flight.index}-seed{flight.seed}-{self._run}"
        future = self._client.submit(run_flight, job, key=key, pure=False)
        self._futures.append(future)
        return future

    def as_completed(self, futures: Iterable[Any]) -> Iterator[Any]:
        from distributed import as_completed

        return iter(as_completed(list(futures), loop=self._client.loop))

    def stop(self) -> None:
        self._client.cancel(self._futures)

    def close(self) -> None:
        self._client.close()
