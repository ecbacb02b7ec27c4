"""Where a thing has been: beads dropped along its path, kept for the last few seconds.

A trail is a ring of bead slots. Every :data:`BEAD_EVERY_S` of flight time the oldest slot
moves to the thing's drawn position; a bead older than :data:`TRAIL_S` is parked out of
sight. The beads are therefore spaced by time — close where the thing was slow, apart where
it was fast — and each frame changes at most a couple of slots, which is what the browser
is sent (see :mod:`~.skinned`).
"""

from __future__ import annotations

import math

import numpy as np

TRAIL_S = 3.0
BEAD_EVERY_S = 0.1


class BeadTrail:
    """The beads of one thing's trail.

    Attributes:
        slots: how many beads the trail can show.
    """

    slots = math.ceil(TRAIL_S / BEAD_EVERY_S) + 1

    def __init__(self) -> None:
        self._dropped_s = np.full(self.slots, math.nan)
        self._positions = np.zeros((self.slots, 3))
        self._next = 0

    def update(self, time_s: float, position: np.ndarray | None) -> dict[int, np.ndarray | None]:
        """Follow the thing to ``position`` at ``time_s`` (None: not seen, drop nothing).

        Returns:
            The slots that changed: their new position, or None for a bead now parked.
        """
        changed: dict[int, np.ndarray | None] = {}
        latest = np.nanmax(self._dropped_s) if self.showing else math.nan
        if time_s < latest:  # time went back (a replay seek): start again
            changed.update(self.clear())
            latest = math.nan
        for slot in np.flatnonzero(self._dropped_s < time_s - TRAIL_S):
            self._dropped_s[slot] = math.nan
            changed[int(slot)] = None
        if position is not None and not (time_s - latest < BEAD_EVERY_S):
            slot = self._next
            self._next = (slot + 1) % self.slots
            self._dropped_s[slot] = time_s
            self._positions[slot] = position
            changed[slot] = self._positions[slot].copy()
        return changed

    def clear(self) -> dict[int, np.ndarray | None]:
        """Park every bead; returns the slots that were showing (as :meth:`update`)."""
        showing = np.flatnonzero(~np.isnan(self._dropped_s))
        self._dropped_s[:] = math.nan
        self._next = 0
        return {int(slot): None for slot in showing}

    @property
    def showing(self) -> bool:
        return bool(np.any(~np.isnan(self._dropped_s)))

    def beads(self) -> np.ndarray:
        """(N, 3) positions of the beads shown, oldest first."""
        shown = np.flatnonzero(~np.isnan(self._dropped_s))
        order = shown[np.argsort(self._dropped_s[shown])]
        return self._positions[order].copy()
