"""The contract of a mocap source: frames, each of which triggers one station tick."""

from __future__ import annotations

from abc import ABC, abstractmethod

from groundstation.types import MocapFrame


class MocapSource(ABC):
    """Frames of cf1, cf2 and the box, in order.

    The source is the station's clock: frames are stamped on it (``MocapFrame.time_s``), in
    sim time for the simulated lab, wall time for a real one.
    """

    missed_frames: int = 0
    """Frames that came while the station was still busy with an earlier one."""

    @abstractmethod
    async def next_frame(self) -> MocapFrame:
        """Wait for the next frame."""

    @abstractmethod
    async def close(self) -> None:
        """Stop; idempotent."""
