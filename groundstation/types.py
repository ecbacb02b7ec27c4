"""The small typed values that flow through one tick of the station.

World frame: right-handed, z up, metres, seconds, radians. Quaternions are (x, y, z, w).
Vectors are read-only numpy arrays of shape (3,) (quaternions (4,)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

VEHICLES = ("cf1", "cf2")
Vector3 = tuple[float, float, float]
"""A 3-vector as plain floats, for arithmetic inside one function of the tick."""
BOX = "box"


def vector(values: object, size: int = 3) -> np.ndarray:
    """A read-only float array of ``size`` values (``values`` itself when it already is one
    that owns its data: nothing can change it, so there is nothing to copy)."""
    if is_frozen_vector(values, size):
        return values  # type: ignore[return-value]
    array = np.array(values, dtype=float)
    if array.shape != (size,):
        array = array.reshape(size).copy()  # its own data: a reshaped view has a base
    array.setflags(write=False)
    return array


def is_frozen_vector(values: object, size: int) -> bool:
    """Whether ``values`` is a read-only float64 array of shape (size,) that owns its data."""
    return (
        type(values) is np.ndarray
        and values.dtype == np.float64
        and values.shape == (size,)
        and not values.flags.writeable
        and values.base is None
    )


_ZERO = vector((0.0, 0.0, 0.0))


@dataclass(frozen=True, slots=True, eq=False)
class Pose:
    """A rigid body's pose: position (m) and orientation quaternion (x, y, z, w)."""

    position: np.ndarray
    quaternion_xyzw: np.ndarray

    @property
    def yaw_rad(self) -> float:
        """Heading of the body's x axis about world z (rad)."""
        x, y, z, w = self.quaternion_xyzw.tolist()  # floats: numpy scalars are 5× slower here
        return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))

    def rotation(self) -> np.ndarray:
        """The 3×3 rotation matrix body → world."""
        return np.array(self.rotation_rows())

    def rotation_rows(self) -> tuple[Vector3, Vector3, Vector3]:
        """The rows of :meth:`rotation` as floats, for the tick's arithmetic on a few of them
        (a numpy matrix costs more to build than the whole of such a use)."""
        x, y, z, w = self.quaternion_xyzw.tolist()
        return (
            (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
        )


@dataclass(frozen=True, slots=True, eq=False)
class MocapFrame:
    """Poses of the bodies seen in one motion-capture frame.

    Attributes:
        index: frame counter from the source.
        time_s: capture time on the station's clock (s).
        poses: by body name (cf1, cf2, box); a body not seen is absent.
        received_s: when the station received it (s, same clock).
    """

    index: int
    time_s: float
    poses: dict[str, Pose]
    received_s: float


@dataclass(frozen=True, slots=True, eq=False)
class VehicleState:
    """A quad's estimated state.

    Attributes:
        position: m. velocity: m/s. acceleration: m/s² (filtered). yaw_rad: heading.
        age_s: time since its pose was last seen by mocap.
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    yaw_rad: float
    age_s: float


@dataclass(frozen=True, slots=True, eq=False)
class BoxState:
    """The box's estimated state.

    Attributes:
        position: centre of mass (m). velocity: m/s. yaw_rad: heading of its x axis (rad),
            continuous. tilt_rad: rotation away from resting on a face (rad).
        age_s: time since its pose was last seen by mocap.
    """

    position: np.ndarray
    velocity: np.ndarray
    yaw_rad: float
    yaw_rate_rad_s: float
    tilt_rad: float
    age_s: float


@dataclass(frozen=True, slots=True, eq=False)
class Setpoint:
    """A full-state setpoint (the Crazyflie's; MAVLink's position target carries the same).

    Attributes:
        position: m. velocity: m/s. acceleration: m/s² (gravity excluded).
        yaw_rad, yaw_rate_rad_s: heading and its rate.
    """

    position: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: _ZERO)
    acceleration: np.ndarray = field(default_factory=lambda: _ZERO)
    yaw_rad: float = 0.0
    yaw_rate_rad_s: float = 0.0


class LinkState(Enum):
    """How a vehicle's link is doing."""

    CONNECTED = "connected"
    LOST = "lost"
    CLOSED = "closed"


@dataclass(frozen=True, slots=True)
class VehicleStatus:
    """What a driver reports of a vehicle.

    Attributes:
        armed: motors armed. flying: motors producing thrust.
        battery_v: battery voltage (nan when unknown). link_quality: 0–1.
        thrust_n: collective thrust the vehicle commands now (nan when unknown).
        link: connected / lost / closed. locked: the vehicle refuses to fly until reset.
        estimator_ready: the onboard estimator has settled on the mocap poses forwarded to it
            since :meth:`~drivers.base.FleetDriver.reset_estimators` (always True for a
            vehicle that does not estimate from them).
        mode: the autopilot's flight mode in its own words (``OFFBOARD``); empty when it has
            none to report.
        fault: why the vehicle will not do what the station asked, or left what it was doing
            on its own (a refused arming, a mode it fell back to), in words; the station ends
            the flight on it. Empty while there is none.
    """

    armed: bool
    flying: bool
    battery_v: float
    link_quality: float
    thrust_n: float
    link: LinkState = LinkState.CONNECTED
    locked: bool = False
    estimator_ready: bool = True
    extra: dict[str, float] = field(default_factory=dict)
    mode: str = ""
    fault: str = ""
