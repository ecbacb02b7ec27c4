"""What the garbage collector walks: the station freezes its heap while flying, the console
script at exit (:mod:`groundstation.station`, :func:`groundstation.cli.run`)."""

from __future__ import annotations

import gc


def is_walked(tracked: object) -> bool:
    """Whether a collection walks ``tracked`` (a frozen object is not walked)."""
    return any(candidate is tracked for candidate in gc.get_objects())
