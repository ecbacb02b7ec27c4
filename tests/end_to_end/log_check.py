"""What the end-to-end flights check of their flight log."""

from __future__ import annotations

import re
from typing import Any


def assert_logged_every_tick(stdout: str, metrics: dict[str, Any]) -> None:
    """The flight's closing line says nothing was dropped, and the log holds at least four
    messages a tick (each tick writes ``/tf``, ``/station/tick`` and each quad's state and
    setpoint): no report was lost on the way, packed in the station and encoded in the log
    process."""
    found = re.search(r"\((\d+) messages, (\d+) dropped\)", stdout)
    assert found, stdout[-3000:]
    messages, dropped = int(found[1]), int(found[2])
    assert dropped == 0, found[0]
    assert messages >= 4 * metrics["ticks"], (messages, metrics["ticks"])
