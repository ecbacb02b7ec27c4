"""Settings for the whole test session: a heap whose full collections do not stall timed tests.

Many tests run a server in a thread of the test process (the simulated lab's NatNet server, the
CRTP emulator) and time what a client sees on the wall clock: frames 8.3 ms apart, a stream called
lost after 50 ms of silence. By the middle of the suite the process holds some 350 000 objects,
and one full (generation 2) collection of them holds the GIL for 0.2-0.6 s on a loaded 2-core
machine: the server stops publishing, and a client correctly reports a stall that the code under
test did not cause. The station freezes the heap while it flies for the same reason
(:meth:`groundstation.station.Station.run`), and the suite does the same: before each test,
the garbage of the tests before it is collected and what survives is frozen
(``gc.freeze``: the collector no longer walks it), so a collection during the test walks only
what the test itself made. That costs a few milliseconds, as little is left unfrozen, except
after a flight flown in this process (the station unfreezes the heap once it has flown).
"""

from __future__ import annotations

import gc

import pytest


@pytest.fixture(autouse=True)
def _small_heap() -> None:
    gc.collect()
    gc.freeze()
