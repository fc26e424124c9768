"""The mcap bulk path of `BagReader.batches`: a chunk at a time, its records walked with struct, not one Python
generator and one heap step per message as in rosbags' reader.

The messages, their order and their errors are rosbags' own. The order is rosbags' (a merge of the chunks by log
time, ties by chunk) only when the chunks follow one another in time; `plan` checks that from the index and
otherwise returns None, and the caller takes rosbags' path. Decompression and its checks are rosbags' function.
A chunk whose records do not walk cleanly is read again by rosbags' own chunk reader, so a damaged file raises
what rosbags raises. Like the bulk writer, it reads rosbags' reader state, so it is used only with the versions
it was checked against (bagfile.BULK_TESTED_ROSBAGS).
"""

from __future__ import annotations

import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

MESSAGE_OPCODE = 0x05
RECORD_HEAD = 9  # opcode 1, record length 8
MESSAGE_HEAD = 22  # channel id 2, sequence 4, log time 8, publish time 8
CHUNK_CRC_AT = RECORD_HEAD + 24  # message start, end, uncompressed size: then the uncompressed CRC
CHUNK_DATA_AT = RECORD_HEAD + 40  # ... CRC 4, compression's length 4, compression, compressed size 8, data


@dataclass(frozen=True)
class Columns:
    """Messages as three columns: their connections, log times (ns) and raw CDR."""

    connections: list[Any]
    log_ns: list[int]
    datas: list[bytes]

    def part(self, start: int, stop: int) -> Columns:
        return Columns(self.connections[start:stop], self.log_ns[start:stop], self.datas[start:stop])

    def in_time_order(self) -> Columns:
        """Sorted by log time, stably (as rosbags sorts a chunk); itself when it already is."""
        t = self.log_ns
        if all(a <= b for a, b in zip(t, t[1:])):
            return self
        order = sorted(range(len(t)), key=t.__getitem__)
        return Columns([self.connections[k] for k in order], [t[k] for k in order], [self.datas[k] for k in order])


_LENGTH = struct.Struct("<Q")
_MESSAGE = struct.Struct("<HIQQ")


@dataclass(frozen=True)
class FilePlan:
    """One mcap file of the bag: its reader, the chunks that hold the wanted channels, the channels' connections."""

    storage: Any
    chunks: list[Any]
    connections: dict[int, Any]  # channel id in the file → the connection to yield


def plan(reader: Any, connections: Sequence[Any], start_ns: int | None) -> list[FilePlan] | None:
    """What to read, file by file as rosbags reads a bag; None where the bulk path does not apply."""
    from rosbags.rosbag2.storage_mcap import McapReader

    storages = getattr(reader.storage, "storages", None)
    if storages is None:  # a bare .mcap file: its own connections
        storages, mapped = [reader.storage], lambda storage: {c.id: c for c in connections}
    else:
        if getattr(reader, "compression_mode", "") == "message":
            return None
        mapped = lambda storage: _connection_map(storage, connections)  # noqa: E731
    plans = []
    for storage in storages:
        if not isinstance(storage, McapReader) or not storage.chunks:
            return None
        wanted = mapped(storage)
        if not wanted:
            continue
        chunks = [
            c
            for c in storage.chunks
            if (start_ns is None or start_ns <= c.message_end_time)
            and any(c.channel_count.get(cid, 0) for cid in wanted)
        ]
        ordered = sorted(chunks, key=lambda c: c.chunk_start_offset)
        if ordered != chunks or any(a.message_end_time > b.message_start_time for a, b in zip(chunks, chunks[1:])):
            return None  # chunks that overlap in time: rosbags' merge decides the order
        plans.append(FilePlan(storage, chunks, wanted))
    return plans


def _connection_map(storage: Any, connections: Sequence[Any]) -> dict[int, Any]:
    """A file's channel ids → the bag's connections, matched as rosbags' rosbag2 reader matches them."""
    found = {}
    for x in storage.connections:
        for y in connections:
            if (
                y.topic == x.topic
                and y.msgtype == x.msgtype
                and y.ext == x.ext
                and (not x.digest or not y.digest or y.digest == x.digest)
            ):
                found[x.id] = y
                break
    return found


def messages(plans: Sequence[FilePlan], start_ns: int | None) -> Iterator[Columns]:
    """Each chunk's wanted messages, in log-time order, one Columns per chunk."""
    for file in plans:
        for chunk in file.chunks:
            low = chunk.message_start_time if start_ns is None else start_ns
            found = _walk(_chunk_bytes(file.storage, chunk), file.connections, low, chunk.message_end_time)
            if found is None:  # damaged: rosbags' own reader raises (or reads it, and then its messages count)
                found = _rosbags_chunk(file.storage, chunk, file.connections, low)
            if found.log_ns:
                yield found


def _chunk_bytes(storage: Any, chunk: Any) -> bytes:
    from rosbags.rosbag2.storage_mcap import decompress

    bio = storage.bio
    bio.seek(chunk.chunk_start_offset + CHUNK_CRC_AT)
    (crc,) = struct.unpack("<I", bio.read(4))
    bio.seek(chunk.chunk_start_offset + CHUNK_DATA_AT + len(chunk.compression))
    return decompress(bio.read(chunk.compressed_size), chunk.compression, chunk.uncompressed_size, crc)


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
            if data[body - RECORD_HEAD] == MESSAGE_OPCODE:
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
