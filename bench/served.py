"""A `sim.serve.LabHost` served on a thread of its own, for the link benchmarks."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Callable

from sim.serve import LabHost


def serve_in_thread(host: LabHost) -> Callable[[], None]:
    """Start serving ``host`` (its endpoints bound before this returns); returns the stop."""
    stop = asyncio.Event()
    ready = threading.Event()
    loop = asyncio.new_event_loop()

    def serve() -> None:
        async def main() -> None:
            try:
                await host.start()
                ready.set()
                await host.run(stop)
            finally:
                host.close()  # on the loop, so the sockets really close
                await asyncio.sleep(0)

        loop.run_until_complete(main())

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    ready.wait(30.0)

    def stopper() -> None:
        loop.call_soon_threadsafe(stop.set)
        thread.join(30.0)
        loop.close()

    return stopper
