"""Pure conversions between the station's SI values and the Crazyflie's wire and log values.

Nothing here touches cflib or a thread: yaw → quaternion for the full-state setpoint, clamping a
setpoint into the packet's int16 millimetre range, decoding the supervisor's ``supervisor.info``
bitfield, converting the controller's thrust command to newtons, and the test that the Kalman
filter has settled on the mocap after a reset.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields

from drivers.settling import Settling

THRUST_COMMAND_FULL_SCALE = 65535.0
"""The firmware's 16-bit thrust command at which the motors give their maximum thrust."""

WIRE_LIMIT = 32.767
"""Largest magnitude the full-state packet carries (int16 in milli-units: m, m/s, m/s², rad/s)."""


def yaw_quaternion(yaw_rad: float) -> tuple[float, float, float, float]:
    """The level attitude with heading ``yaw_rad`` about world z, as (x, y, z, w)."""
    half = 0.5 * yaw_rad
    return (0.0, 0.0, math.sin(half), math.cos(half))


def clamp_wire(values: Sequence[float]) -> tuple[float, ...]:
    """Values clipped to ±:data:`WIRE_LIMIT` so cflib's int16 packing cannot overflow."""
    return tuple(min(WIRE_LIMIT, max(-WIRE_LIMIT, float(v))) for v in values)


@dataclass(frozen=True, slots=True)
class SupervisorInfo:
    """The firmware supervisor's state bits (``supervisor.info``; bit 0 first)."""

    can_arm: bool = False
    is_armed: bool = False
    auto_armed: bool = False
    can_fly: bool = False
    is_flying: bool = False
    is_tumbled: bool = False
    is_locked: bool = False
    is_crashed: bool = False
    hl_active: bool = False
    hl_trajectory_finished: bool = False
    hl_disabled: bool = False
    deck_fault: bool = False

    @classmethod
    def decode(cls, bits: int) -> SupervisorInfo:
        """Decode the bitfield; bits above 11 are ignored."""
        if bits < 0:
            raise ValueError(f"supervisor.info is unsigned, got {bits}")
        names = [f.name for f in fields(cls)]
        return cls(**{name: bool((bits >> i) & 1) for i, name in enumerate(names)})


def newtons_per_thrust_unit(mass_thrust: float | None, max_thrust_n: float) -> float:
    """How many newtons one unit of ``controller.cmd_thrust`` stands for.

    The Mellinger controller commands ``ctrlMel.massThrust`` units per newton, so with that
    parameter known the conversion is its inverse; without it (or with a non-positive or
    non-finite value) the 16-bit command is taken as linear up to the profile's maximum thrust.
    """
    if mass_thrust is not None and math.isfinite(mass_thrust) and mass_thrust > 0:
        return 1.0 / mass_thrust
    return max_thrust_n / THRUST_COMMAND_FULL_SCALE


def thrust_newtons(command: float, newtons_per_unit: float) -> float:
    """Collective thrust (N) of a thrust command; negative commands give 0, non-finite nan."""
    if not math.isfinite(command):
        return math.nan
    return max(0.0, command) * newtons_per_unit


class EstimatorSettling(Settling):
    """Whether the onboard Kalman filter has settled on the mocap since its last reset.

    Settled: the largest of its position variances (``kalman.varPX/Y/Z``) stayed below
    ``threshold_m2`` for ``samples`` log samples in a row (:class:`drivers.settling.Settling`).
    cflib's examples wait the same way (variances steady below 1e-3 m²) before take-off.

    Args:
        clock: monotonic time source (s).
        threshold_m2: the largest position variance accepted (m²).
        samples: consecutive samples below it.
        ignore_s: how long samples after a reset are not trusted (s).
    """

    def __init__(
        self,
        clock: Callable[[], float],
        threshold_m2: float = 1e-3,
        samples: int = 5,
        ignore_s: float = 0.15,
    ) -> None:
        super().__init__(clock, samples, ignore_s)
        self.threshold_m2 = threshold_m2

    def feed(self, variances_m2: Sequence[float]) -> None:
        """A log sample of the position variances arrived."""
        low = bool(variances_m2) and all(v < self.threshold_m2 for v in variances_m2)
        self.feed_result(low)  # (a nan is not below anything)
