"""The simulated PX4's parameters, as PARAM_REQUEST_READ / PARAM_SET / PARAM_VALUE see them.

PX4 sends integer parameters *bytewise*: the int32's four little-endian bytes travel as the
float field's bytes (EKF2_EV_CTRL = 15 arrives as the float 2.1e-44), and a PARAM_SET of an
integer is read the same way. Real parameters are plain floats. Names are at most 16
characters (the wire field). Only the parameters the emulation uses, or the station reads, are
here; their defaults are PX4's (``commander_params.c``, ``params_external_vision.yaml``)
except where ``LAB_DEFAULTS`` sets a motion-capture lab up (vision position and yaw fused,
vision as the height reference).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass

__all__ = ["LAB_DEFAULTS", "PARAMETERS", "ParamStore", "ParamValue", "from_wire", "to_wire"]

INT32 = 6  # MAV_PARAM_TYPE_INT32
REAL32 = 9  # MAV_PARAM_TYPE_REAL32

_INT = struct.Struct("<i")
_FLOAT = struct.Struct("<f")

PARAMETERS: Mapping[str, tuple[int, float]] = {
    "COM_OF_LOSS_T": (REAL32, 1.0),
    "COM_OBL_RC_ACT": (INT32, 0),
    "COM_FAIL_ACT_T": (REAL32, 5.0),
    "COM_DISARM_LAND": (REAL32, 2.0),
    "COM_DISARM_PRFLT": (REAL32, 10.0),
    "COM_DL_LOSS_T": (INT32, 10),
    "NAV_DLL_ACT": (INT32, 0),
    "MPC_LAND_SPEED": (REAL32, 0.7),
    "EKF2_EV_CTRL": (INT32, 0),
    "EKF2_HGT_REF": (INT32, 1),
    "EKF2_EV_DELAY": (REAL32, 0.0),
    "MAV_SYS_ID": (INT32, 1),
}
"""Name → (MAV_PARAM_TYPE, PX4's default)."""

LAB_DEFAULTS: Mapping[str, float] = {"EKF2_EV_CTRL": 11, "EKF2_HGT_REF": 3}
"""A mocap lab's setup: external vision for horizontal and vertical position and yaw
(bits 0, 1, 3), and as the height reference."""


def to_wire(kind: int, value: float) -> float:
    """The float PARAM_VALUE carries for ``value`` (bytewise for INT32)."""
    if kind == INT32:
        return _FLOAT.unpack(_INT.pack(int(value)))[0]
    return float(value)


def from_wire(kind: int, wire: float) -> float:
    """The value a PARAM_SET's float means (bytewise for INT32)."""
    if kind == INT32:
        return float(_INT.unpack(_FLOAT.pack(wire))[0])
    return float(wire)


@dataclass(frozen=True, slots=True)
class ParamValue:
    """One PARAM_VALUE: name, the float on the wire, its type, the count and its index."""

    name: str
    wire_value: float
    kind: int
    count: int
    index: int


class ParamStore:
    """The parameters of one vehicle.

    Args:
        overrides: values that differ from PX4's defaults (name → value); unknown names raise.
    """

    def __init__(self, overrides: Mapping[str, float] | None = None) -> None:
        self._names = list(PARAMETERS)
        self._values = {name: float(default) for name, (_, default) in PARAMETERS.items()}
        for name, value in (overrides or {}).items():
            if name not in self._values:
                raise KeyError(f"no parameter {name}")
            self._values[name] = float(value)

    def value(self, name: str) -> float:
        """A parameter's value (integers as whole floats)."""
        return self._values[name]

    def read(self, name: str = "", index: int = -1) -> ParamValue | None:
        """The PARAM_VALUE for a name (or, when ``index`` >= 0, an index); None if unknown."""
        if index >= 0:
            if index >= len(self._names):
                return None
            name = self._names[index]
        if name not in self._values:
            return None
        kind = PARAMETERS[name][0]
        value = to_wire(kind, self._values[name])
        return ParamValue(name, value, kind, len(self._names), self._names.index(name))

    def all(self) -> list[ParamValue]:
        """Every parameter, for PARAM_REQUEST_LIST."""
        return [value for name in self._names if (value := self.read(name)) is not None]

    def write(self, name: str, wire_value: float) -> ParamValue | None:
        """Set from a PARAM_SET's float; the PARAM_VALUE to answer, None if unknown or not
        a finite number."""
        if name not in self._values:
            return None
        value = from_wire(PARAMETERS[name][0], wire_value)
        if not math.isfinite(value):
            return None
        self._values[name] = value
        return self.read(name)
