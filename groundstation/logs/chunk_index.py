"""The chunk indexes an MCAP writer holds until the file is finished, packed in 64 bytes each.

mcap's :class:`~mcap.writer.Writer` keeps one :class:`~mcap.records.ChunkIndex` per chunk
(about 425 bytes of Python objects) until :meth:`~mcap.writer.Writer.finish` writes them into
the summary. A flight log closes a chunk every second, so a flight kept ~25 kB more a minute
for as long as it lasted — about half of what a long flight still grew by. Packed into eight
unsigned 64-bit numbers, a chunk costs 64 bytes; the summary written is the same.

The writer's list is private to mcap (``Writer.__chunk_indices``): :func:`pack_chunk_indexes`
swaps it only where it finds it, empty, and the writer works unchanged where it does not.
"""

from __future__ import annotations

from array import array
from collections.abc import Iterator

from mcap.records import ChunkIndex
from mcap.writer import Writer

_FIELDS = (
    "message_start_time",
    "message_end_time",
    "chunk_start_offset",
    "chunk_length",
    "message_index_length",
    "compressed_size",
    "uncompressed_size",
)
_ROW = len(_FIELDS) + 1
"""The fields, then the compression's number in :attr:`PackedChunkIndexes._compressions`."""
_PRIVATE_LIST = "_Writer__chunk_indices"


class PackedChunkIndexes:
    """A list of chunk indexes as the writer uses it (append, iterate), packed.

    An index that points to message indexes (``message_index_offsets``, one per channel) is
    kept as it is: the flight log writes none.
    """

    def __init__(self) -> None:
        self._rows = array("Q")
        self._compressions: list[str] = []
        self._unpacked: dict[int, ChunkIndex] = {}

    def append(self, index: ChunkIndex) -> None:
        if index.message_index_offsets:
            self._unpacked[len(self)] = index
            self._rows.extend([0] * _ROW)
            return
        if index.compression not in self._compressions:
            self._compressions.append(index.compression)
        self._rows.extend([getattr(index, field) for field in _FIELDS])
        self._rows.append(self._compressions.index(index.compression))

    def __len__(self) -> int:
        return len(self._rows) // _ROW

    def __iter__(self) -> Iterator[ChunkIndex]:
        for number in range(len(self)):
            kept = self._unpacked.get(number)
            if kept is not None:
                yield kept
                continue
            row = self._rows[number * _ROW : (number + 1) * _ROW]
            yield ChunkIndex(
                **dict(zip(_FIELDS, row[:-1], strict=True)),
                message_index_offsets={},
                compression=self._compressions[row[-1]],
            )


def pack_chunk_indexes(writer: Writer) -> bool:
    """Have a just-made ``writer`` keep its chunk indexes packed; False if it could not."""
    current = getattr(writer, _PRIVATE_LIST, None)
    if not isinstance(current, list) or current:
        return False
    setattr(writer, _PRIVATE_LIST, PackedChunkIndexes())
    return True
