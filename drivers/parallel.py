"""Closing every vehicle of a fleet at once: each close may wait on a slow link."""

from __future__ import annotations

import threading
from collections.abc import Iterable
from typing import Protocol


class Closable(Protocol):
    name: str

    def close(self) -> None: ...


def close_all(vehicles: Iterable[Closable], prefix: str) -> None:
    """Close the vehicles' links in parallel (threads ``PREFIX-NAME-close``) and wait."""
    threads = [threading.Thread(target=v.close, name=f"{prefix}-{v.name}-close") for v in vehicles]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
