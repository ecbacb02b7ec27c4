"""Tests for groundstation.logs.chunk_index: packed chunk indexes give back what was put in."""

from __future__ import annotations

import tracemalloc

from mcap.records import ChunkIndex
from mcap.writer import Writer

from groundstation.logs.chunk_index import PackedChunkIndexes, pack_chunk_indexes


def _index(k: int, compression: str = "zstd", offsets: dict[int, int] | None = None) -> ChunkIndex:
    return ChunkIndex(
        message_start_time=1_700_000_000_000_000_000 + k,
        message_end_time=2**64 - 1 - k,
        chunk_start_offset=10_000 + k,
        chunk_length=200 + k,
        message_index_offsets=offsets or {},
        message_index_length=k,
        compression=compression,
        compressed_size=100 + k,
        uncompressed_size=2**40 + k,
    )


def test_every_index_comes_back_equal_and_in_order() -> None:
    put = [_index(k, "zstd" if k % 3 else "") for k in range(50)]
    put.insert(7, _index(99, offsets={1: 5, 2: 9}))  # one with message indexes: kept as it is
    packed = PackedChunkIndexes()
    for index in put:
        packed.append(index)
    assert len(packed) == len(put)
    assert list(packed) == put


def test_a_packed_index_costs_a_sixth_of_an_unpacked_one() -> None:
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        objects = [_index(k) for k in range(2000)]
        unpacked = tracemalloc.get_traced_memory()[0] - before
        before = tracemalloc.get_traced_memory()[0]
        packed = PackedChunkIndexes()
        for index in objects:
            packed.append(index)
        packed_bytes = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert packed_bytes / 2000 < 80
    assert unpacked / packed_bytes > 5


def test_only_a_fresh_writer_is_packed(tmp_path) -> None:  # type: ignore[no-untyped-def]
    with (tmp_path / "a.mcap").open("wb") as file:
        writer = Writer(file)
        assert pack_chunk_indexes(writer)
        assert not pack_chunk_indexes(writer), "already packed: left alone"
