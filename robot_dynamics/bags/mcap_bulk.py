"""The mcap bulk path of `BagWriter.write_block`: whole records and chunks built with numpy, with the chunk
boundaries, message indexes and statistics exactly as rosbags' McapWriter makes them (a test checks the two files
byte for byte). It fills rosbags' writer state, so bagfile.py uses it only with the rosbags versions it was
checked against (BULK_TESTED_ROSBAGS); any other version takes rosbags' own per-message path."""

from __future__ import annotations

import struct
from collections import defaultdict
from collections.abc import Sequence
from io import BytesIO
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from robot_dynamics.cdr.encode import Encoded

MCAP_CHUNK_LIMIT = 2**20  # rosbags' McapWriter closes a chunk once it grows past this (storage_mcap.py)
MCAP_MESSAGE_OPCODE = 0x05
MCAP_MESSAGE_HEADER = 31  # opcode 1, record length 8, channel id 2, sequence 4, log time 8, publish time 8

Rows = NDArray[np.uint8]


def encoded_batch(messages: Encoded | Rows) -> Encoded:
    from robot_dynamics.cdr.encode import Encoded  # here: replay and record need no numba

    if isinstance(messages, Encoded):
        return messages
    rows = np.ascontiguousarray(messages, dtype=np.uint8)
    return Encoded(bytes(rows.shape[1]), ((0, rows),), rows.shape[0])


class McapRecords:
    """The mcap message records of a block, in write order, in one buffer reused from block to block.

    Everything but the timestamps, the stamps and the numbers is the same in every block of a run (record
    headers, channel ids, message templates), so it is written into the buffer once; each block then writes
    only its columns, and the block's records are one contiguous slice of the buffer.
    """

    def __init__(self, cids: Sequence[int], batches: Sequence[Encoded], capacity: int) -> None:
        self.key = (tuple(cids), tuple(b.template for b in batches))
        self.record_sizes = [MCAP_MESSAGE_HEADER + b.size for b in batches]
        self.capacity = capacity
        self.buffer = np.empty((capacity, sum(self.record_sizes)), dtype=np.uint8)
        self.at: list[int] = []
        at = 0
        for cid, b, size in zip(cids, batches, self.record_sizes):
            head = struct.pack("<BQHI", MCAP_MESSAGE_OPCODE, size - 9, cid, 0)  # the length excludes opcode and itself
            self.buffer[:, at : at + 15] = np.frombuffer(head, np.uint8)
            self.buffer[:, at + MCAP_MESSAGE_HEADER : at + size] = np.frombuffer(b.template, np.uint8)
            self.at.append(at)
            at += size

    def fits(self, cids: Sequence[int], batches: Sequence[Encoded], n: int) -> bool:
        return n <= self.capacity and self.key == (tuple(cids), tuple(b.template for b in batches))

    def fill(self, timestamps: NDArray[np.int64], batches: Sequence[Encoded]) -> Rows:
        """The block's records as a flat byte array (a view of the buffer, valid until the next fill)."""
        n = len(timestamps)
        block = self.buffer[:n]
        times = np.repeat(timestamps.astype("<u8"), 2).view(np.uint8).reshape(n, 16)  # log time, publish time:
        for at, b in zip(self.at, batches):  # rosbags writes the log time for both
            block[:, at + 15 : at + 31] = times
            b.fill(block[:, at + MCAP_MESSAGE_HEADER : at + MCAP_MESSAGE_HEADER + b.size], template=False)
        return block.reshape(-1)

    def sizes(self, n: int) -> NDArray[np.int64]:
        """Each record's size, in write order."""
        return np.tile(np.array(self.record_sizes, dtype=np.int64), n)


def mcap_block(
    writer: Any, cids: Sequence[int], timestamps: NDArray[np.int64], flat: Rows, sizes: NDArray[np.int64]
) -> None:
    """McapWriter.write for every message of the block, without a Python call per message.

    rosbags appends each record to the pending chunk and closes the chunk as soon as it is larger than
    MCAP_CHUNK_LIMIT; the same boundaries are found here with a search over the records' cumulative sizes, and a
    chunk that closes is written straight from the block (no copy through the pending chunk's buffer).
    """
    storage = writer.storage
    view = memoryview(flat)
    ends = np.cumsum(sizes)
    starts = ends - sizes
    record_ts = np.repeat(timestamps, len(cids))
    first, total = 0, len(sizes)
    while first < total:
        pending = storage.chunk.bio.tell()
        # Record r closes the chunk when pending + (ends[r] - starts[first]) > limit.
        last = max(int(np.searchsorted(ends, MCAP_CHUNK_LIMIT - pending + starts[first], side="right")), first)
        stop = min(last + 1, total)
        part = slice(first, stop)
        offsets = pending + starts[part] - starts[first]
        data = view[starts[first] : ends[stop - 1]]
        entries = _index_entries(cids, first, record_ts[part], offsets)
        if last < total:
            _mcap_write_chunk(storage, data, entries, record_ts[part])
        else:
            _mcap_append(storage, data, entries, record_ts[part])
        first = stop
    for cid in cids:
        storage.channel_stats[cid] += len(timestamps)
    storage.message_start_time = min(storage.message_start_time, int(timestamps.min()))
    storage.message_end_time = max(storage.message_end_time, int(timestamps.max()))
    count_block(writer, cids, timestamps)


def _index_entries(
    cids: Sequence[int], first: int, ts: NDArray[np.int64], offsets: NDArray[np.int64]
) -> list[tuple[int, tuple[Any, Any]]]:
    """(channel, (timestamps, offsets)) of the records first, first+1, …: record r is on channel cids[r % K].

    Channels come in order of first appearance — the order in which McapWriter's defaultdict meets them, which
    decides the order of the message indexes in the file.
    """
    k = len(cids)
    return [(cids[(first + d) % k], (ts[d::k], offsets[d::k])) for d in range(min(k, len(ts)))]


def _mcap_append(storage: Any, data: memoryview, entries: list[tuple[int, Any]], ts: NDArray[np.int64]) -> None:
    """Records into the pending chunk, with their index entries, as McapWriter.write keeps them."""
    chunk = storage.chunk
    chunk.bio.write(data)
    chunk.message_start_time = min(chunk.message_start_time, int(ts.min()))
    chunk.message_end_time = max(chunk.message_end_time, int(ts.max()))
    for cid, entry in entries:
        chunk.msgs[cid].append(entry)


def _mcap_write_chunk(storage: Any, data: memoryview, entries: list[tuple[int, Any]], ts: NDArray[np.int64]) -> None:
    """The pending chunk plus `data`, closed: McapWriter.close_chunk's bytes, written without building them twice."""
    from rosbags.rosbag2.storage_mcap import PendingChunk, write_string, write_uint16, write_uint32, write_uint64

    chunk = storage.chunk
    start = min(chunk.message_start_time, int(ts.min()))
    end = max(chunk.message_end_time, int(ts.max()))
    index: dict[int, list[Any]] = {cid: list(entries) for cid, entries in chunk.msgs.items()}
    for cid, entry in entries:
        index.setdefault(cid, []).append(entry)
    pending = chunk.bio.getbuffer()
    size = len(pending) + len(data)
    if storage.compression:
        parts: list[Any] = [storage.compressor(bytes(pending) + bytes(data))]
    else:
        parts = [pending, data]
    compressed = sum(len(p) for p in parts)
    compression = storage.compression.encode()
    bio = storage.bio
    chunk_start = bio.tell()
    head = (
        struct.pack("<QQQI", start, end, size, 0)
        + struct.pack("<I", len(compression))
        + compression
        + struct.pack("<Q", compressed)
    )
    bio.write(struct.pack("<BQ", 0x06, len(head) + compressed))
    bio.write(head)
    for p in parts:
        bio.write(p)
    parts.clear()
    pending.release()  # end the export of the pending buffer before that BytesIO is dropped
    chunk_end = bio.tell()
    positions: list[tuple[int, int]] = []
    for cid, entries in index.items():
        positions.append((cid, bio.tell()))
        table = _index_table(entries)
        bio.write(struct.pack("<BQHI", 0x07, 6 + len(table), cid, len(table)))
        bio.write(table)
    rec = BytesIO()
    write_uint64(rec, start)
    write_uint64(rec, end)
    write_uint64(rec, chunk_start)
    write_uint64(rec, chunk_end - chunk_start)
    write_uint32(rec, len(positions) * 10)
    for cid, position in positions:
        write_uint16(rec, cid)
        write_uint64(rec, position)
    write_uint64(rec, bio.tell() - chunk_end)
    write_string(rec, storage.compression)
    write_uint64(rec, compressed)
    write_uint64(rec, size)
    storage.chunks.append(rec)
    storage.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))


def _index_table(entries: list[Any]) -> bytes:
    """A message index's (timestamp, offset) pairs as uint64s, from McapWriter's tuples and this module's arrays."""
    parts = []
    for entry in entries:
        ts, offsets = entry
        if isinstance(ts, np.ndarray):
            parts.append(np.column_stack((ts, offsets)).astype("<u8").tobytes())
        else:
            parts.append(struct.pack("<QQ", ts, offsets))
    return b"".join(parts)


def flush_pending_index(storage: Any) -> None:
    """Turn this module's array entries in the pending chunk back into McapWriter's (timestamp, offset) tuples,
    so that rosbags' own close_chunk (called by Writer.close) can write them."""
    for cid, entries in storage.chunk.msgs.items():
        flat: list[tuple[int, int]] = []
        for entry in entries:
            ts, offsets = entry
            if isinstance(ts, np.ndarray):
                flat.extend(zip(ts.tolist(), offsets.tolist()))
            else:
                flat.append((ts, offsets))
        storage.chunk.msgs[cid] = flat


def count_block(writer: Any, cids: Sequence[int], timestamps: NDArray[np.int64]) -> None:
    """What rosbags' Writer.write keeps per message: counts per connection, first and last timestamp (both bulk
    paths keep them the same way)."""
    for cid in cids:
        writer.counts[cid] += len(timestamps)
    writer.min_timestamp = min(writer.min_timestamp, int(timestamps.min()))
    writer.max_timestamp = max(writer.max_timestamp, int(timestamps.max()))
