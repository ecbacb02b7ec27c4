"""Values of the log variables, computed from the simulated vehicle's state.

:func:`sample` maps every entry of :data:`sim.crtp.toc.LOG_TOC_ENTRIES` to its current value;
units and frames are in the TOC's docs. Conventions as the firmware's: Euler angles ZYX in
degrees with the legacy inverted pitch (``stateEstimate.pitch`` is minus the right-handed
pitch about body y, so nose up is positive; reference §B3 "Useful TOC"), thrust in firmware
units (N × ``ctrlMel.massThrust``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol

__all__ = ["Battery", "VehicleState", "sample"]

RSSI = 35
"""Reported uplink RSSI magnitude (-dBm)."""


class VehicleState(Protocol):
    """What the emulator reads of the quad (e.g. :class:`sim.lab.VehicleTruth`).

    Attributes:
        position: centre of mass, world frame (m).
        velocity: world frame (m/s).
        quaternion_xyzw: attitude, body to world.
        thrust_n: collective thrust now (N).
    """

    @property
    def position(self) -> Iterable[float]: ...

    @property
    def velocity(self) -> Iterable[float]: ...

    @property
    def quaternion_xyzw(self) -> Iterable[float]: ...

    @property
    def thrust_n(self) -> float: ...


@dataclass(frozen=True, slots=True)
class Battery:
    """A battery that drains linearly from ``full_v`` to ``empty_v`` over ``drain_s``.

    Attributes:
        full_v, empty_v: voltage at the start and after ``drain_s`` (V).
        drain_s: seconds from full to empty; ``math.inf`` for a constant ``full_v``.
    """

    full_v: float = 3.9
    empty_v: float = 3.6
    drain_s: float = 600.0

    def voltage(self, elapsed_s: float) -> float:
        """Voltage after ``elapsed_s`` of operation (V)."""
        if not math.isfinite(self.drain_s) or self.drain_s <= 0.0:
            return self.full_v
        fraction = min(max(elapsed_s / self.drain_s, 0.0), 1.0)
        return self.full_v + (self.empty_v - self.full_v) * fraction


def euler_zyx_deg(q: Sequence[float]) -> tuple[float, float, float]:
    """Roll, pitch, yaw (deg) of a unit quaternion (x, y, z, w), ZYX convention."""
    x, y, z, w = (float(c) for c in q)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(min(max(2.0 * (w * y - x * z), -1.0), 1.0))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return math.degrees(roll), math.degrees(pitch), math.degrees(yaw)


def sample(
    state: VehicleState,
    *,
    vbat_v: float,
    supervisor_info: int,
    mass_thrust: float,
    position_variance_m2: tuple[float, float, float],
) -> dict[str, float]:
    """Every log variable's value now, by ``group.name``.

    Args:
        state: the quad's state.
        vbat_v: battery voltage (V).
        supervisor_info: the supervisor bitfield.
        mass_thrust: thrust units per newton (``ctrlMel.massThrust``).
        position_variance_m2: the Kalman filter's x, y, z position variance (m²).
    """
    x, y, z = (float(c) for c in state.position)
    vx, vy, vz = (float(c) for c in state.velocity)
    qx, qy, qz, qw = (float(c) for c in state.quaternion_xyzw)
    roll, pitch, yaw = euler_zyx_deg((qx, qy, qz, qw))
    level = min(max((vbat_v - 3.0) / (4.2 - 3.0), 0.0), 1.0) * 100.0
    return {
        "stateEstimate.x": x,
        "stateEstimate.y": y,
        "stateEstimate.z": z,
        "stateEstimate.vx": vx,
        "stateEstimate.vy": vy,
        "stateEstimate.vz": vz,
        "stateEstimate.roll": roll,
        "stateEstimate.pitch": -pitch,
        "stateEstimate.yaw": yaw,
        "stateEstimate.qx": qx,
        "stateEstimate.qy": qy,
        "stateEstimate.qz": qz,
        "stateEstimate.qw": qw,
        "stateEstimateZ.x": round(x * 1000.0),
        "stateEstimateZ.y": round(y * 1000.0),
        "stateEstimateZ.z": round(z * 1000.0),
        "kalman.varPX": position_variance_m2[0],
        "kalman.varPY": position_variance_m2[1],
        "kalman.varPZ": position_variance_m2[2],
        "pm.vbat": vbat_v,
        "pm.vbatMV": round(vbat_v * 1000.0),
        "pm.state": 0,
        "pm.batteryLevel": round(level),
        "supervisor.info": supervisor_info,
        "controller.cmd_thrust": float(state.thrust_n) * mass_thrust,
        "radio.rssi": RSSI,
    }
