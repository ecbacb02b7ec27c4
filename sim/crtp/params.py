"""Parameter values and the param port's read, write and misc commands (port 2).

Semantics, as the firmware's ``param_logic.c`` (reference §B3 rows 7-9, firmware
``crtp_parameters.md``), with the v2 (16-bit id) layout cflib uses from protocol 4 on:

* **read**, channel 1: ``[idLo, idHi]`` → ``[idLo, idHi, 0, value]``; an unknown id gets
  ``[idLo, idHi, ENOENT]``.
* **write**, channel 2: ``[idLo, idHi, value]`` → the value is stored and echoed as
  ``[idLo, idHi, value]`` (cflib reads the echo as the new value). A write to a read-only
  param is ignored without a reply, as the firmware does (cflib refuses such writes itself);
  an unknown id gets ``[idLo, idHi, ENOENT]``.
* **misc**, channel 3: ``SET_BY_NAME`` (0) ``[0, group\\0, name\\0, type, value]`` →
  ``[0, group\\0, name\\0, status]`` (0, ENOENT unknown, EINVAL wrong type, EACCES
  read-only); ``GET_EXTENDED_TYPE_V2`` (7) → ``[7, idLo, idHi, 0, 0]``;
  ``GET_DEFAULT_VALUE_V2`` (8) → ``[8, idLo, idHi, 0, default]``; the persistent-storage
  commands (3, 4, 5) → ``[cmd, idLo, idHi, ENOENT]`` (nothing is persistent here).

Side effects of a write are the emulator's business: it registers ``on_write``.
"""

from __future__ import annotations

import errno
import math
import struct
from collections.abc import Callable, Mapping

from sim.crtp.packets import MalformedPacketError
from sim.crtp.toc import PARAM_FORMATS, ParamType, Toc, TocEntry

__all__ = ["ParamStore"]

MISC_SET_BY_NAME = 0
MISC_PERSISTENT_STORE = 3
MISC_PERSISTENT_GET_STATE = 4
MISC_PERSISTENT_CLEAR = 5
MISC_GET_EXTENDED_TYPE_V2 = 7
MISC_GET_DEFAULT_VALUE_V2 = 8

_ID = struct.Struct("<H")
_INTEGER_RANGES = {
    ParamType.INT8: (-(2**7), 2**7 - 1),
    ParamType.INT16: (-(2**15), 2**15 - 1),
    ParamType.INT32: (-(2**31), 2**31 - 1),
    ParamType.INT64: (-(2**63), 2**63 - 1),
    ParamType.UINT8: (0, 2**8 - 1),
    ParamType.UINT16: (0, 2**16 - 1),
    ParamType.UINT32: (0, 2**32 - 1),
    ParamType.UINT64: (0, 2**64 - 1),
}

Value = int | float
WriteHook = Callable[[TocEntry, Value], None]


class ParamStore:
    """The values of every parameter in a param TOC.

    Args:
        toc: the param TOC.
        overrides: boot values by ``group.name``, for entries whose default is ``None`` (or
            to replace a default).
        on_write: called with the entry and its new value after every accepted write.

    Raises:
        ValueError: if an entry has neither a default nor an override.
    """

    def __init__(
        self,
        toc: Toc,
        overrides: Mapping[str, Value] | None = None,
        on_write: WriteHook | None = None,
    ) -> None:
        self.toc = toc
        self.on_write = on_write
        overrides = dict(overrides or {})
        self._defaults: list[Value] = []
        for entry in toc.entries:
            value = overrides.pop(entry.full_name, entry.default)
            if value is None:
                raise ValueError(f"param {entry.full_name} needs a value")
            self._defaults.append(_coerce(entry, value))
        if overrides:
            raise ValueError(f"unknown params: {sorted(overrides)}")
        self._values: list[Value] = list(self._defaults)

    # --- values ---------------------------------------------------------------------------

    def value(self, full_name: str) -> Value:
        """The current value of ``group.name``.

        Raises:
            KeyError: if not a parameter.
        """
        return self._values[self.toc.index_of(full_name)]

    def reset(self) -> None:
        """Every value back to its boot value (a reboot)."""
        self._values = list(self._defaults)

    def set(self, full_name: str, value: Value) -> None:
        """Change a value from the firmware side (no reply, no write hook)."""
        index = self.toc.index_of(full_name)
        self._values[index] = _coerce(self.toc.entries[index], value)

    def _encoded(self, index: int) -> bytes:
        entry = self.toc.entries[index]
        return PARAM_FORMATS[ParamType(entry.type_code)].pack(self._values[index])

    def _store(self, index: int, raw: bytes) -> Value:
        entry = self.toc.entries[index]
        layout = PARAM_FORMATS[ParamType(entry.type_code)]
        if len(raw) < layout.size:
            raise MalformedPacketError("truncated")
        (value,) = layout.unpack_from(raw)
        self._values[index] = value
        if self.on_write is not None:
            self.on_write(entry, value)
        return value

    # --- channel 1: read ------------------------------------------------------------------

    def read(self, payload: bytes) -> bytes:
        """Reply payload to a read request ``[idLo, idHi]``.

        Raises:
            MalformedPacketError: if the id is truncated.
        """
        index = _id_of(payload)
        if self.toc.get(index) is None:
            return _ID.pack(index) + bytes((errno.ENOENT,))
        return _ID.pack(index) + b"\0" + self._encoded(index)

    # --- channel 2: write -----------------------------------------------------------------

    def write(self, payload: bytes) -> bytes | None:
        """Apply a write ``[idLo, idHi, value]``; the reply payload, or None for no reply.

        Raises:
            MalformedPacketError: if the id or the value is truncated.
        """
        index = _id_of(payload)
        entry = self.toc.get(index)
        if entry is None:
            return _ID.pack(index) + bytes((errno.ENOENT,))
        if entry.read_only:
            return None
        self._store(index, payload[2:])
        return _ID.pack(index) + self._encoded(index)

    # --- channel 3: misc ------------------------------------------------------------------

    def misc(self, payload: bytes) -> bytes | None:
        """Reply payload to a misc command, or None for commands without a reply.

        Raises:
            MalformedPacketError: on a truncated or unknown command.
        """
        if not payload:
            raise MalformedPacketError("truncated")
        command = payload[0]
        if command == MISC_SET_BY_NAME:
            return self._set_by_name(payload)
        index = _id_of(payload, 1)
        head = bytes((command,)) + _ID.pack(index)
        if self.toc.get(index) is None:
            return head + bytes((errno.ENOENT,))
        if command == MISC_GET_EXTENDED_TYPE_V2:
            return head + b"\0\0"
        if command == MISC_GET_DEFAULT_VALUE_V2:
            entry = self.toc.entries[index]
            layout = PARAM_FORMATS[ParamType(entry.type_code)]
            return head + b"\0" + layout.pack(self._defaults[index])
        if command in (MISC_PERSISTENT_STORE, MISC_PERSISTENT_GET_STATE, MISC_PERSISTENT_CLEAR):
            return head + bytes((errno.ENOENT,))
        raise MalformedPacketError("unknown_param_misc_command")

    def _set_by_name(self, payload: bytes) -> bytes:
        parts = payload[1:].split(b"\0", 2)
        if len(parts) < 3 or not parts[2]:
            raise MalformedPacketError("truncated")
        group, name, rest = parts
        echo = bytes((MISC_SET_BY_NAME,)) + group + b"\0" + name + b"\0"
        try:
            index = self.toc.index_of(f"{group.decode('ascii')}.{name.decode('ascii')}")
        except (KeyError, UnicodeDecodeError):
            return echo + bytes((errno.ENOENT,))
        entry = self.toc.entries[index]
        if rest[0] & 0x0F != entry.type_code:
            return echo + bytes((errno.EINVAL,))
        if entry.read_only:
            return echo + bytes((errno.EACCES,))
        self._store(index, rest[1:])
        return echo + b"\0"


def _id_of(payload: bytes, offset: int = 0) -> int:
    if len(payload) < offset + 2:
        raise MalformedPacketError("truncated")
    return _ID.unpack_from(payload, offset)[0]


def _coerce(entry: TocEntry, value: Value) -> Value:
    """``value`` as the entry's type stores it (round-tripped through its encoding)."""
    kind = ParamType(entry.type_code)
    if kind in _INTEGER_RANGES:
        low, high = _INTEGER_RANGES[kind]
        if not isinstance(value, int) and not (isinstance(value, float) and value.is_integer()):
            raise ValueError(f"{entry.full_name} takes an integer, not {value!r}")
        if not low <= int(value) <= high:
            raise ValueError(f"{entry.full_name} = {value} out of range")
        return int(value)
    if not math.isfinite(float(value)):
        raise ValueError(f"{entry.full_name} must be finite")
    return PARAM_FORMATS[kind].unpack(PARAM_FORMATS[kind].pack(float(value)))[0]
