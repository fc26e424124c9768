"""The mcap bulk path of `BagReader.columns` (bulk_reading.py): a chunk at a time, its records walked with struct,
not one Python generator and one heap step per message as in rosbags' reader.

The order is rosbags' (a merge of the chunks by log time, ties by chunk) only when the chunks follow one another in
time; `plan` checks that from the index and otherwise returns None, and the caller takes rosbags' path.
Decompression and its checks are rosbags' function. A chunk whose records do not walk cleanly is read again by
rosbags' own chunk reader, so a damaged file raises what rosbags raises. It may raise it later: where a chunk ends
at the time the next one starts, rosbags' merge opens the next chunk before it yields the messages at that time,
and this path after, so a damaged next chunk stops rosbags before those messages and this path after them.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from robot_dynamics.bags.bulk_reading import Columns, StorageFile
from robot_dynamics.bags.mcap_bulk import MCAP_MESSAGE_HEADER, MCAP_MESSAGE_OPCODE

RECORD_HEAD = 9  # opcode 1, record length 8
MESSAGE_HEAD = MCAP_MESSAGE_HEADER - RECORD_HEAD  # channel id 2, sequence 4, log time 8, publish time 8
CHUNK_CRC_AT = RECORD_HEAD + 24  # message start, end, uncompressed size: then the uncompressed CRC
CHUNK_DATA_AT = RECORD_HEAD + 40  # ... CRC 4, compression's length 4, compression, compressed size 8, data


_LENGTH = struct.Struct("<Q")
_MESSAGE = struct.Struct("<HIQQ")


@dataclass(frozen=True)
class FilePlan:
    """One mcap file of the bag: the file, and its chunks that hold the wanted channels."""

    file: StorageFile
    chunks: list[Any]


def plan(files: Sequence[StorageFile], start_ns: int | None) -> list[FilePlan] | None:
    """The chunks to read, file by file; None if a file has no chunk index, or chunks that overlap in time (then
    rosbags' merge decides the order)."""
    plans = []
    for file in files:
        if not file.storage.chunks:
            return None
        chunks = [
            c
            for c in file.storage.chunks
            if (start_ns is None or start_ns <= c.message_end_time)
            and any(c.channel_count.get(cid, 0) for cid in file.connections)
        ]
        offsets = [c.chunk_start_offset for c in chunks]
        if offsets != sorted(offsets) or any(
            a.message_end_time > b.message_start_time for a, b in zip(chunks, chunks[1:])
        ):
            return None  # the index lists them out of file order, or they overlap in time
        plans.append(FilePlan(file, chunks))
    return plans


def messages(plans: Sequence[FilePlan], start_ns: int | None) -> Iterator[Columns]:
    """Each chunk's wanted messages, in log-time order, one Columns per chunk."""
    for each in plans:
        storage, connections = each.file.storage, each.file.connections
        for chunk in each.chunks:
            low = chunk.message_start_time if start_ns is None else start_ns
            found = _walk(_chunk_bytes(storage, chunk), connections, low, chunk.message_end_time)
            if found is None:  # damaged: rosbags' own reader raises (or reads it, and then its messages count)
                found = _rosbags_chunk(storage, chunk, connections, low)
            if found.log_ns:
                yield found


def _chunk_bytes(storage: Any, chunk: Any) -> bytes:
    """A chunk's records, read and checked as rosbags' chunk reader does (a short read is its "Truncated record")."""
    from rosbags.rosbag2.storage_mcap import decompress, read_exact

    bio = storage.bio
    bio.seek(chunk.chunk_start_offset + CHUNK_CRC_AT)
    (crc,) = struct.unpack("<I", read_exact(bio, 4))
    bio.seek(chunk.chunk_start_offset + CHUNK_DATA_AT + len(chunk.compression))
    return decompress(read_exact(bio, chunk.compressed_size), chunk.compression, chunk.uncompressed_size, crc)


def _walk(data: bytes, connections: dict[int, Any], low: int, high: int) -> Columns | None:
    """The wanted messages of a chunk's records with low ≤ log time ≤ high, in log-time order; None if the records
    do not tile the chunk."""
    conns: list[Any] = []
    times: list[int] = []
    datas: list[bytes] = []
    at, end = 0, len(data)
    length_of, message_of = _LENGTH.unpack_from, _MESSAGE.unpack_from
    try:
        while at < end:
            (length,) = length_of(data, at + 1)
            body = at + RECORD_HEAD
            at = body + length
            if data[body - RECORD_HEAD] == MCAP_MESSAGE_OPCODE:
                if length < MESSAGE_HEAD or at > end:
                    return None
                channel, _, log_ns, _ = message_of(data, body)
                if channel in connections and low <= log_ns <= high:
                    conns.append(connections[channel])
                    times.append(log_ns)
                    datas.append(data[body + MESSAGE_HEAD : at])
    except struct.error:
        return None
    return Columns(conns, times, datas).in_time_order() if at == end else None


def _rosbags_chunk(storage: Any, chunk: Any, connections: dict[int, Any], low: int) -> Columns:
    from rosbags.rosbag2.storage_mcap import msgsrc

    read = [m for m in msgsrc(chunk, connections, low, chunk.message_end_time + 1, storage.bio) if m.connection]
    return Columns([m.connection for m in read], [m.timestamp for m in read], [m.data for m in read])
