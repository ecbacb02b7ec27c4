"""The fleet driver contract: what the station needs of any pair of vehicles.

Every method the station calls on the tick is non-blocking: a driver whose sends block (cflib's
radio, a serial port) hands them to a worker thread with a latest-setpoint-wins slot. Link
loss is reported through ``status()`` (``LinkState.LOST``), which the station polls every tick
and answers by landing both vehicles.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping

from groundstation.types import LinkState, MocapFrame, Setpoint, VehicleStatus


class DriverError(Exception):
    """A fleet that cannot be reached or refuses a command; the message is for people."""


class FleetDriver(ABC):
    """The two vehicles cf1 and cf2, as the station commands them."""

    @abstractmethod
    async def connect(self) -> None:
        """Open both links (with a timeout); raise DriverError naming what failed."""

    @abstractmethod
    def reset_estimators(self) -> None:
        """Restart the onboard estimators, to settle on the mocap forwarded from now on.

        The station calls it before arming and waits for ``VehicleStatus.estimator_ready``.
        """

    @abstractmethod
    def arm(self) -> None:
        """Arm both vehicles' motors."""

    @abstractmethod
    def disarm(self) -> None:
        """Disarm both vehicles' motors once they are down (a landed vehicle stays armed
        otherwise: a stray setpoint would spin it up)."""

    @abstractmethod
    def takeoff(self, height_m: float, duration_s: float) -> None:
        """High-level take-off of both vehicles to an absolute height."""

    @abstractmethod
    def land(self, duration_s: float) -> None:
        """Hand both vehicles to their high-level commander and land them; motors stop."""

    @abstractmethod
    def send_setpoints(self, setpoints: Mapping[str, Setpoint]) -> None:
        """Stream one full-state setpoint per vehicle (outranks the high-level commander)."""

    @abstractmethod
    def forward_mocap(self, frame: MocapFrame) -> None:
        """Give the vehicles their mocap poses for their onboard estimators."""

    @abstractmethod
    def emergency_stop(self) -> None:
        """Motors off at once, both vehicles."""

    @abstractmethod
    def status(self) -> dict[str, VehicleStatus]:
        """Latest known status of each vehicle (cheap: no round trip)."""

    @abstractmethod
    async def close(self) -> None:
        """Close the links; idempotent."""


def closed_status() -> VehicleStatus:
    """What a driver reports of a vehicle whose link is not open (before connect, after close)."""
    nan = float("nan")
    return VehicleStatus(
        armed=False, flying=False, battery_v=nan, link_quality=0.0, thrust_n=nan,
        link=LinkState.CLOSED,
    )  # fmt: skip
