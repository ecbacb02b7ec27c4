"""Log blocks: the logging port's control channel and the periodic data packets (port 5).

Control, channel 1 (cflib ``crazyflie/log.py``, firmware ``log.c``; reference §B7); every reply
is ``[command, block id, status]`` on channel 1:

| cmd | name | request | status |
|---|---|---|---|
| 6 | CREATE_BLOCK_V2 | ``[6, id, (fetch type, idLo, idHi)*]`` | 0, EEXIST, ENOMEM, E2BIG, ENOENT |
| 7 | APPEND_BLOCK_V2 | ``[7, id, (fetch type, idLo, idHi)*]`` | 0, ENOENT, ENOMEM, E2BIG |
| 2 | DELETE_BLOCK | ``[2, id]`` | 0, ENOENT |
| 3 | START_BLOCK | ``[3, id, period in 10 ms]`` | 0, ENOENT |
| 4 | STOP_BLOCK | ``[4, id]`` | 0, ENOENT |
| 5 | RESET | ``[5]`` | 0 (every block deleted) |

The element byte is ``storage << 4 | fetch``; as the firmware's v2 path, only the low nibble
(the type to send the value as) is used and the variable's own TOC type is its storage. The
v1 create/append commands (0, 1) get ENOEXEC. A start with period 0 sends the block once.

Data, channel 2: ``[id, t0, t1, t2, values...]`` with a 24-bit millisecond timestamp and each
value encoded as its fetch type (≤ 26 bytes of values). A started block is sent when its period
has elapsed; :meth:`LogBlocks.due` is polled at the host's frame rate, so a block is sent at
most once per poll and a period shorter than the poll interval is sent at the poll rate.
"""

from __future__ import annotations

import errno
import math
import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from sim.crtp.packets import MalformedPacketError
from sim.crtp.toc import LOG_FORMATS, LOG_MAX_BLOCKS, LOG_MAX_OPS, LogType, Toc

__all__ = ["LogBlock", "LogBlocks", "encode_value"]

CMD_CREATE_BLOCK = 0
CMD_APPEND_BLOCK = 1
CMD_DELETE_BLOCK = 2
CMD_START_BLOCK = 3
CMD_STOP_BLOCK = 4
CMD_RESET = 5
CMD_CREATE_BLOCK_V2 = 6
CMD_APPEND_BLOCK_V2 = 7

LOG_MAX_LEN = 26
"""Value bytes in one data packet (30 minus id and timestamp)."""

PERIOD_UNIT_S = 0.010
"""The START period's unit (s)."""

_OP = struct.Struct("<BH")
_INTEGER_RANGES = {
    LogType.UINT8: (0, 2**8 - 1),
    LogType.UINT16: (0, 2**16 - 1),
    LogType.UINT32: (0, 2**32 - 1),
    LogType.INT8: (-(2**7), 2**7 - 1),
    LogType.INT16: (-(2**15), 2**15 - 1),
    LogType.INT32: (-(2**31), 2**31 - 1),
}
_FP16_MAX = 65504.0


@dataclass(slots=True)
class LogBlock:
    """One block the client created.

    Attributes:
        block_id: the client's id (0..255).
        ops: (TOC index, fetch type) per variable, in packet order.
        address: where the data goes: the client that created the block.
        period_s: sending period while started (s); None while stopped.
        next_due_s: clock time the next packet is due (s).
        once: a period-0 start: send once, then stop.
    """

    block_id: int
    ops: list[tuple[int, LogType]] = field(default_factory=list)
    address: object = None
    period_s: float | None = None
    next_due_s: float = 0.0
    once: bool = False

    @property
    def size(self) -> int:
        """Value bytes per data packet."""
        return sum(LOG_FORMATS[fetch].size for _, fetch in self.ops)


class LogBlocks:
    """The firmware's log-block table for one link.

    Args:
        toc: the log TOC the ids refer to.
    """

    def __init__(self, toc: Toc) -> None:
        self.toc = toc
        self.blocks: dict[int, LogBlock] = {}

    @property
    def op_count(self) -> int:
        """Variables over every block."""
        return sum(len(block.ops) for block in self.blocks.values())

    def reset(self) -> None:
        """Delete every block."""
        self.blocks.clear()

    def control(self, payload: bytes, address: object, now_s: float) -> bytes:
        """Handle a control-channel request; return the reply payload.

        Raises:
            MalformedPacketError: on a truncated request or an unknown command.
        """
        if not payload:
            raise MalformedPacketError("truncated")
        command = payload[0]
        if command == CMD_RESET:
            self.reset()
            return bytes((CMD_RESET, 0, 0))
        if len(payload) < 2:
            raise MalformedPacketError("truncated")
        block_id = payload[1]
        if command in (CMD_CREATE_BLOCK_V2, CMD_APPEND_BLOCK_V2):
            status = self._add(command, block_id, payload[2:], address)
        elif command in (CMD_CREATE_BLOCK, CMD_APPEND_BLOCK):
            status = errno.ENOEXEC
        elif command == CMD_DELETE_BLOCK:
            status = 0 if self.blocks.pop(block_id, None) is not None else errno.ENOENT
        elif command == CMD_START_BLOCK:
            if len(payload) < 3:
                raise MalformedPacketError("truncated")
            status = self._start(block_id, payload[2], address, now_s)
        elif command == CMD_STOP_BLOCK:
            block = self.blocks.get(block_id)
            if block is None:
                status = errno.ENOENT
            else:
                block.period_s, block.once = None, False
                status = 0
        else:
            raise MalformedPacketError("unknown_log_command")
        return bytes((command, block_id, status))

    def _add(self, command: int, block_id: int, elements: bytes, address: object) -> int:
        if len(elements) % _OP.size:
            raise MalformedPacketError("truncated")
        creating = command == CMD_CREATE_BLOCK_V2
        block = self.blocks.get(block_id)
        if creating and block is not None:
            return errno.EEXIST
        if not creating and block is None:
            return errno.ENOENT
        if creating and len(self.blocks) >= LOG_MAX_BLOCKS:
            return errno.ENOMEM
        ops: list[tuple[int, LogType]] = []
        for offset in range(0, len(elements), _OP.size):
            type_byte, index = _OP.unpack_from(elements, offset)
            try:
                fetch = LogType(type_byte & 0x0F)
            except ValueError:
                return errno.ENOEXEC
            if self.toc.get(index) is None:
                return errno.ENOENT
            ops.append((index, fetch))
        if self.op_count + len(ops) > LOG_MAX_OPS:
            return errno.ENOMEM
        current = block.ops if block is not None else []
        if sum(LOG_FORMATS[fetch].size for _, fetch in current + ops) > LOG_MAX_LEN:
            return errno.E2BIG
        if block is None:
            block = self.blocks[block_id] = LogBlock(block_id, address=address)
        block.ops.extend(ops)
        return 0

    def _start(self, block_id: int, period: int, address: object, now_s: float) -> int:
        block = self.blocks.get(block_id)
        if block is None:
            return errno.ENOENT
        block.address = address
        if period == 0:
            block.period_s, block.once, block.next_due_s = 0.0, True, now_s
        else:
            block.period_s, block.once = period * PERIOD_UNIT_S, False
            block.next_due_s = now_s + block.period_s
        return 0

    def due(self, now_s: float) -> list[LogBlock]:
        """The started blocks whose packet is due at ``now_s``; advances their schedules."""
        due = []
        for block in self.blocks.values():
            period = block.period_s
            if period is None or now_s < block.next_due_s - 1e-9:
                continue
            due.append(block)
            if block.once:
                block.period_s, block.once = None, False
                continue
            block.next_due_s += period
            if block.next_due_s <= now_s:  # fell behind by more than a period: resynchronise
                block.next_due_s = now_s + period
        return due

    def data_packet(
        self, block: LogBlock, values: Mapping[str, float] | Callable[[str], float], t_ms: int
    ) -> bytes:
        """Channel-2 payload for ``block``: id, 24-bit timestamp (ms) and the values.

        Args:
            values: current value of each log variable by ``group.name`` (or a lookup).
        """
        lookup = values if callable(values) else values.__getitem__
        out = bytearray((block.block_id,))
        out += (t_ms & 0xFFFFFF).to_bytes(3, "little")
        for index, fetch in block.ops:
            out += encode_value(fetch, lookup(self.toc.entries[index].full_name))
        return bytes(out)


def encode_value(fetch: LogType, value: float) -> bytes:
    """``value`` encoded as ``fetch``: integers truncated toward zero and clamped to range,
    FP16 clamped to ±65504, non-finite values as 0 for integer types."""
    if fetch in _INTEGER_RANGES:
        low, high = _INTEGER_RANGES[fetch]
        number = int(value) if math.isfinite(value) else 0
        return LOG_FORMATS[fetch].pack(min(max(number, low), high))
    if fetch is LogType.FP16 and math.isfinite(value):
        value = min(max(value, -_FP16_MAX), _FP16_MAX)
    return LOG_FORMATS[fetch].pack(value)
