"""BagReader's bulk paths: a topic's messages as columns, a chunk (mcap, mcap_chunks.py) or a batch of rows
(sqlite3) at a time, instead of rosbags' generators one message at a time.

The messages, their order and their errors are rosbags' own: each path reads what rosbags' reader reads, the way
it reads it (the same SQL query; the same chunks and checks). They read rosbags' reader state, as the bulk writer
fills its writer state, so they are used only with the rosbags versions they were checked against
(bagfile.BULK_TESTED_ROSBAGS); anything else gets rosbags' own path.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from itertools import islice
from typing import Any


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


@dataclass(frozen=True)
class StorageFile:
    """One data file of the bag with the wanted connections: its id of each → the bag's connection to yield."""

    storage: Any
    connections: dict[int, Any]


def read_columns(reader: Any, connections: Sequence[Any], start_ns: int | None, size: int) -> Iterator[Columns] | None:
    """The messages of `connections` from `start_ns` on, in rosbags' order; None where no bulk path applies (and
    for no connections, which rosbags takes for all of them)."""
    if not connections:
        return None
    from rosbags.rosbag2.storage_mcap import McapReader
    from rosbags.rosbag2.storage_sqlite3 import Sqlite3Reader

    from robot_dynamics.bags import mcap_chunks

    files = storage_files(reader, connections)
    if files is None:
        return None
    if all(isinstance(f.storage, McapReader) for f in files):
        plans = mcap_chunks.plan(files, start_ns)
        return None if plans is None else mcap_chunks.messages(plans, start_ns)
    if all(isinstance(f.storage, Sqlite3Reader) for f in files):
        return _sqlite_rows(files, start_ns, size)
    return None


def storage_files(reader: Any, connections: Sequence[Any]) -> list[StorageFile] | None:
    """The bag's data files that hold a wanted connection, in rosbags' reading order (one after the other); None
    for a bag of compressed messages."""
    storages = getattr(reader.storage, "storages", None)
    if storages is None:  # a bare .mcap or .db3 file: its own connections
        return [StorageFile(reader.storage, {c.id: c for c in connections})]
    if reader.compression_mode == "message":
        return None
    files = [StorageFile(s, _connection_map(s, connections)) for s in storages]
    return [f for f in files if f.connections]


def _connection_map(storage: Any, connections: Sequence[Any]) -> dict[int, Any]:
    """A file's connection ids → the bag's connections, matched as rosbags' rosbag2 reader matches them."""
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


def _sqlite_rows(files: Sequence[StorageFile], start_ns: int | None, size: int) -> Iterator[Columns]:
    """rosbags' query, its rows taken `size` at a time."""
    for file in files:
        ids = tuple(file.connections)
        query = (
            "SELECT topics.id,messages.timestamp,messages.data FROM messages JOIN topics ON "
            f"messages.topic_id=topics.id WHERE topics.id IN ({','.join('?' * len(ids))})"
        )
        args: list[Any] = list(ids)
        if start_ns is not None:
            query += " AND messages.timestamp >= ?"
            args.append(start_ns)
        cursor = file.storage.dbconn.execute(query + " ORDER BY timestamp", args)
        while rows := list(islice(cursor, size)):
            ids_of, log_ns, datas = zip(*rows)
            yield Columns([file.connections[i] for i in ids_of], list(log_ns), list(datas))
