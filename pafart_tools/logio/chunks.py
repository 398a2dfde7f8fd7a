"""Fast message iteration over an indexed MCAP: mcap's summary and Chunk records, then a tight
``struct`` loop over the chunk's records.

mcap's reader builds a Python object for every record of every chunk; a log has five messages
per scan, so reading only the scans that way costs most of its time in records it throws away.
Here the chunk is decompressed once (CRC checked) and only message headers are unpacked.
"""

from __future__ import annotations

import itertools
import struct
import zlib
from collections.abc import Iterable, Iterator
from typing import BinaryIO

__all__ = ["chunks_in_order", "iter_chunk_messages"]

_MESSAGE = 0x05
_RECORD = struct.Struct("<BQ")
_MESSAGE_HEADER = struct.Struct("<HIQQ")


def chunks_in_order(summary) -> list | None:
    """Chunk indexes sorted by time, or None when chunks overlap in time (then use mcap)."""
    chunks = sorted(summary.chunk_indexes, key=lambda c: (c.message_start_time,
                                                          c.chunk_start_offset))
    for a, b in itertools.pairwise(chunks):
        if b.message_start_time < a.message_end_time:
            return None
    return chunks


def _decompress(chunk) -> bytes:
    if chunk.compression == "zstd":
        import zstandard

        data = zstandard.decompress(chunk.data, chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        import lz4.frame

        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise ValueError(f"unsupported chunk compression {chunk.compression!r}")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError("chunk CRC mismatch")
    return data


def iter_chunk_messages(
    stream: BinaryIO,
    chunk_indexes: Iterable,
    channel_ids: set[int],
    start_ns: int | None,
    stop_ns: int | None,
) -> Iterator[tuple[int, int, memoryview]]:
    """(channel id, log time, payload) of the wanted channels, chunk by chunk in file order."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk

    lo = -1 if start_ns is None else start_ns
    hi = 1 << 64 if stop_ns is None else stop_ns
    unpack_record, unpack_header = _RECORD.unpack_from, _MESSAGE_HEADER.unpack_from
    for index in chunk_indexes:
        if index.message_end_time < lo or index.message_start_time >= hi:
            continue
        if not channel_ids.intersection(index.message_index_offsets or channel_ids):
            continue
        stream.seek(index.chunk_start_offset + 1 + 8)
        data = _decompress(Chunk.read(ReadDataStream(stream)))
        view = memoryview(data)
        offset, end = 0, len(data)
        while offset < end:
            opcode, length = unpack_record(data, offset)
            body = offset + 9
            if opcode == _MESSAGE:
                channel, _, log_time, _ = unpack_header(data, body)
                if channel in channel_ids and lo <= log_time < hi:
                    yield channel, log_time, view[body + 22 : body + length]
            offset = body + length
