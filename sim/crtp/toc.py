"""The emulated Crazyflie's tables of contents: log variables and parameters.

Each TOC is a list of ``group.name`` entries with a type byte, served by index over the TOC
channel (port 5 or 2, channel 0) with the v2 commands cflib uses from protocol 4 on
(reference §B3 rows 4-5 and 7-8):

* ``GET_INFO_V2`` (3) → ``[3, count u16, crc u32]``, plus ``[max blocks, max ops]`` for log.
* ``GET_ITEM_V2`` (2) ``[2, idLo, idHi]`` → ``[2, idLo, idHi, type, group\\0, name\\0]``, or
  the command byte alone for an index out of range (firmware ``crtp_parameters.md``).

Type codes differ between the two TOCs (reference §B3 row 5 for log, row 8 for param). The
param type byte may carry ``0x40`` (read-only); ``0x10`` (extended) is never set, since cflib
would then wait for extended-type replies. Every name ends in a NUL: cflib's log TOC parser
drops the last character otherwise.

CRC: the firmware chains a CRC-32 over its entries; any stable hash that changes with the
content works. cflib's TOC cache files are named by CRC only, so a log and a param TOC with the
same CRC would load each other's cache (reference §A7). The CRC here is a CRC-32 over the
TOC's kind (``log`` or ``param``) and then every entry, so equal content under the two kinds
still hashes differently; :func:`check_distinct_crcs` guards the pair actually served.
"""

from __future__ import annotations

import enum
import struct
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from sim.crtp.packets import MAX_PAYLOAD

__all__ = [
    "LOG_MAX_BLOCKS",
    "LOG_MAX_OPS",
    "LOG_TOC_ENTRIES",
    "PARAM_TOC_ENTRIES",
    "LogType",
    "ParamType",
    "Toc",
    "TocEntry",
    "check_distinct_crcs",
]

CMD_GET_ITEM_V2 = 2
CMD_GET_INFO_V2 = 3

LOG_MAX_BLOCKS = 16
"""Log blocks the firmware holds at once (``Log.MAX_BLOCKS``)."""

LOG_MAX_OPS = 128
"""Log variables over all blocks (``Log.MAX_VARIABLES``)."""

PARAM_READ_ONLY = 0x40
"""Param type-byte flag: read-only."""


class LogType(enum.IntEnum):
    """Log TOC type codes (cflib ``LogTocElement.types``)."""

    UINT8 = 1
    UINT16 = 2
    UINT32 = 3
    INT8 = 4
    INT16 = 5
    INT32 = 6
    FLOAT = 7
    FP16 = 8


class ParamType(enum.IntEnum):
    """Param TOC type codes, low nibble of the type byte (cflib ``ParamTocElement.types``)."""

    INT8 = 0x00
    INT16 = 0x01
    INT32 = 0x02
    INT64 = 0x03
    FP16 = 0x05
    FLOAT = 0x06
    DOUBLE = 0x07
    UINT8 = 0x08
    UINT16 = 0x09
    UINT32 = 0x0A
    UINT64 = 0x0B


LOG_FORMATS: dict[LogType, struct.Struct] = {
    LogType.UINT8: struct.Struct("<B"),
    LogType.UINT16: struct.Struct("<H"),
    LogType.UINT32: struct.Struct("<I"),
    LogType.INT8: struct.Struct("<b"),
    LogType.INT16: struct.Struct("<h"),
    LogType.INT32: struct.Struct("<i"),
    LogType.FLOAT: struct.Struct("<f"),
    LogType.FP16: struct.Struct("<e"),
}
"""Little-endian layout of each log type."""

PARAM_FORMATS: dict[ParamType, struct.Struct] = {
    ParamType.INT8: struct.Struct("<b"),
    ParamType.INT16: struct.Struct("<h"),
    ParamType.INT32: struct.Struct("<i"),
    ParamType.INT64: struct.Struct("<q"),
    ParamType.FP16: struct.Struct("<e"),
    ParamType.FLOAT: struct.Struct("<f"),
    ParamType.DOUBLE: struct.Struct("<d"),
    ParamType.UINT8: struct.Struct("<B"),
    ParamType.UINT16: struct.Struct("<H"),
    ParamType.UINT32: struct.Struct("<I"),
    ParamType.UINT64: struct.Struct("<Q"),
}
"""Little-endian layout of each param type."""


@dataclass(frozen=True, slots=True)
class TocEntry:
    """One TOC entry.

    Attributes:
        group, name: the ``group.name`` cflib addresses it by (ASCII, no dots or NULs).
        type_code: a :class:`LogType` or :class:`ParamType`.
        read_only: params only: the firmware refuses writes (type byte ``| 0x40``).
        default: params only: the value at boot (``None``: supplied when the store is built).
        doc: unit, frame and meaning.
    """

    group: str
    name: str
    type_code: int
    read_only: bool = False
    default: float | None = 0
    doc: str = ""

    @property
    def full_name(self) -> str:
        """``group.name``."""
        return f"{self.group}.{self.name}"


def _log(group: str, name: str, type_code: LogType, doc: str) -> TocEntry:
    return TocEntry(group, name, type_code, doc=doc)


def _param(
    group: str,
    name: str,
    type_code: ParamType,
    default: float | None,
    doc: str,
    *,
    read_only: bool = False,
) -> TocEntry:
    return TocEntry(group, name, type_code, read_only=read_only, default=default, doc=doc)


_F, _U8, _U16, _I8, _I16 = LogType.FLOAT, LogType.UINT8, LogType.UINT16, LogType.INT8, LogType.INT16

LOG_TOC_ENTRIES: tuple[TocEntry, ...] = (
    _log("stateEstimate", "x", _F, "estimated position x, world frame (m)"),
    _log("stateEstimate", "y", _F, "estimated position y, world frame (m)"),
    _log("stateEstimate", "z", _F, "estimated position z, world frame (m)"),
    _log("stateEstimate", "vx", _F, "estimated velocity x, world frame (m/s)"),
    _log("stateEstimate", "vy", _F, "estimated velocity y, world frame (m/s)"),
    _log("stateEstimate", "vz", _F, "estimated velocity z, world frame (m/s)"),
    _log("stateEstimate", "roll", _F, "roll, ZYX Euler (deg)"),
    _log("stateEstimate", "pitch", _F, "−(right-handed ZYX pitch): legacy sign, nose up > 0 (deg)"),
    _log("stateEstimate", "yaw", _F, "yaw about world z from world x (deg)"),
    _log("stateEstimate", "qx", _F, "attitude quaternion x, body to world"),
    _log("stateEstimate", "qy", _F, "attitude quaternion y, body to world"),
    _log("stateEstimate", "qz", _F, "attitude quaternion z, body to world"),
    _log("stateEstimate", "qw", _F, "attitude quaternion w, body to world"),
    _log("stateEstimateZ", "x", _I16, "estimated position x, world frame (mm)"),
    _log("stateEstimateZ", "y", _I16, "estimated position y, world frame (mm)"),
    _log("stateEstimateZ", "z", _I16, "estimated position z, world frame (mm)"),
    _log("kalman", "varPX", _F, "position variance x (m²), modelled by sim.crtp.estimator"),
    _log("kalman", "varPY", _F, "position variance y (m²)"),
    _log("kalman", "varPZ", _F, "position variance z (m²)"),
    _log("pm", "vbat", _F, "battery voltage (V)"),
    _log("pm", "vbatMV", _U16, "battery voltage (mV)"),
    _log("pm", "state", _I8, "power state: 0 battery, 1 charging, 2 charged, 3 low, 4 shutdown"),
    _log("pm", "batteryLevel", _U8, "charge estimate from the voltage (%)"),
    _log("supervisor", "info", _U16, "supervisor bitfield (reference §A8)"),
    _log("controller", "cmd_thrust", _F, "collective thrust (N) × ctrlMel.massThrust"),
    _log("radio", "rssi", _U8, "uplink RSSI magnitude (-dBm); constant in the sim"),
)
"""The log variables every emulated Crazyflie serves, in TOC order."""

_PU8, _PU16, _PU32, _PF = ParamType.UINT8, ParamType.UINT16, ParamType.UINT32, ParamType.FLOAT

PARAM_TOC_ENTRIES: tuple[TocEntry, ...] = (
    _param("stabilizer", "controller", _PU8, 0, "0 auto (PID), 1 PID, 2 Mellinger, ...; stored"),
    _param("stabilizer", "estimator", _PU8, 0, "0 auto, 1 complementary, 2 Kalman; stored"),
    _param("stabilizer", "stop", _PU8, 0, "nonzero: emergency stop (locks)"),
    _param("commander", "enHighLevel", _PU8, 0, "deprecated no-op; stored"),
    _param("hlCommander", "groupmask", _PU8, 0, "high-level commander group mask"),
    _param("kalman", "resetEstimation", _PU8, 0, "1 resets the estimator; reads back 0 after"),
    _param("locSrv", "extPosStdDev", _PF, 0.01, "extpos measurement std dev (m); stored"),
    _param("locSrv", "extQuatStdDev", _PF, 4.5e-3, "extpose quaternion std dev; stored"),
    _param("ctrlMel", "mass", _PF, None, "vehicle mass for the Mellinger controller (kg)"),
    _param("ctrlMel", "massThrust", _PF, 132000.0, "thrust units per newton"),
    _param("firmware", "revision0", _PU32, 0x5EED0001, "build revision", read_only=True),
    _param("firmware", "modified", _PU8, 0, "build has local changes", read_only=True),
    _param("system", "selftestPassed", _PU8, 1, "power-on self test passed", read_only=True),
    _param("cpu", "flash", _PU16, 1024, "flash size (kB)", read_only=True),
)
"""The parameters every emulated Crazyflie serves, in TOC order."""


class Toc:
    """A log or param TOC served by index.

    Args:
        kind: ``"log"`` or ``"param"``: the type-code family, the info reply and the CRC salt.
        entries: the entries in index order.

    Raises:
        ValueError: on duplicate names or an entry whose item reply exceeds 30 bytes.
    """

    def __init__(self, kind: Literal["log", "param"], entries: Sequence[TocEntry]) -> None:
        self.kind = kind
        self.entries: tuple[TocEntry, ...] = tuple(entries)
        self._index = {entry.full_name: i for i, entry in enumerate(self.entries)}
        if len(self._index) != len(self.entries):
            raise ValueError(f"duplicate names in the {kind} TOC")
        self._items = tuple(self._item(i, entry) for i, entry in enumerate(self.entries))
        crc = zlib.crc32(kind.encode())
        for item in self._items:
            crc = zlib.crc32(item[3:], crc)
        self.crc: int = crc
        """CRC-32 of the kind and every entry's type and names (u32)."""

    def _item(self, index: int, entry: TocEntry) -> bytes:
        type_byte = entry.type_code
        if self.kind == "log":
            LogType(type_byte)
        else:
            ParamType(type_byte)
            if entry.read_only:
                type_byte |= PARAM_READ_ONLY
        names = f"{entry.group}\0{entry.name}\0".encode("ascii")
        item = struct.pack("<BHB", CMD_GET_ITEM_V2, index, type_byte) + names
        if len(item) > MAX_PAYLOAD:
            raise ValueError(f"TOC entry {entry.full_name} does not fit a CRTP packet")
        return item

    def __len__(self) -> int:
        return len(self.entries)

    def index_of(self, full_name: str) -> int:
        """Index of ``group.name``.

        Raises:
            KeyError: if not in the TOC.
        """
        return self._index[full_name]

    def get(self, index: int) -> TocEntry | None:
        """The entry at ``index``, or None when out of range."""
        return self.entries[index] if 0 <= index < len(self.entries) else None

    def info_v2(self) -> bytes:
        """Reply payload to ``GET_INFO_V2``."""
        info = struct.pack("<BHI", CMD_GET_INFO_V2, len(self.entries), self.crc)
        if self.kind == "log":
            info += bytes((LOG_MAX_BLOCKS, LOG_MAX_OPS))
        return info

    def item_v2(self, index: int) -> bytes:
        """Reply payload to ``GET_ITEM_V2`` for ``index`` (command byte only if out of range)."""
        if 0 <= index < len(self._items):
            return self._items[index]
        return bytes((CMD_GET_ITEM_V2,))


def check_distinct_crcs(log_toc: Toc, param_toc: Toc) -> None:
    """Refuse a log/param TOC pair whose CRCs collide (reference §A7).

    Raises:
        ValueError: if the two CRCs are equal.
    """
    if log_toc.crc == param_toc.crc:
        raise ValueError(f"log and param TOC CRCs collide (0x{log_toc.crc:08X})")
