"""rosbag2 bags through rosbags: a reader whose every failure is one readable BagError, and a writer with a bulk path.

Reading: `BagReader` opens a bag directory (or a bare .mcap/.db3 file), lists its topics, and iterates the raw CDR
of chosen connections. A missing, truncated or corrupt bag — whether that shows when opening or halfway through
the messages — becomes a BagError (a ModelError, so the command line prints one line and exits 2) that says in the
user's terms which part of the bag is bad and how (bag_errors.py), never the library's own text.

Writing: `BagWriter` is rosbags' Writer (bag format version 9, Jazzy's; sqlite3 or mcap) plus `write_block`, which
writes many messages of several topics interleaved — message i of every topic, then message i+1 — from batches of
CDR (`robot_dynamics.cdr.encode.Encoded`, or (N, size) byte arrays). rosbags' `Writer.write` is Python per
message; the bulk paths write the same bytes for a fraction of its cost:
- mcap: whole records and chunks built with numpy, chunk boundaries, message indexes and statistics exactly as
  rosbags' McapWriter makes them (a test checks the two files byte for byte);
- sqlite3: one executemany for the block, the same rows as one execute each.
Both touch rosbags' writer internals, so they are used only with the rosbags versions they were checked against;
any other version (or compression) takes the plain per-message path, which is slower and otherwise the same.
"""

from __future__ import annotations

import struct
from collections import defaultdict
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from importlib.metadata import version
from itertools import islice
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.bags.bag_errors import METADATA, explain, metadata_problem
from robot_dynamics.bags.bulk_reading import Columns, read_columns
from robot_dynamics.bags.mcap_bulk import McapRecords, count_block, encoded_batch, flush_pending_index, mcap_block
from robot_dynamics.errors import ModelError
from robot_dynamics.text import one_line

if TYPE_CHECKING:
    from robot_dynamics.cdr.encode import Encoded

STORAGES = ("mcap", "sqlite3")
BAG_VERSION = 9  # rosbag2's metadata version in Jazzy
BULK_TESTED_ROSBAGS = ("0.11.9",)  # the versions whose reader and writer internals the bulk paths were checked against

Rows = NDArray[np.uint8]


class BagError(ModelError):
    """A bag that cannot be read or written as asked; the message names the bag and what is wrong."""


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag."""

    name: str
    msgtype: str
    count: int

    def __str__(self) -> str:
        return f"{self.name} ({self.msgtype}, {self.count} messages)"


def _reader_errors() -> tuple[type[BaseException], ...]:
    """What rosbags and the libraries under it raise for a bad bag (not for a bug in this module)."""
    import apsw
    from rosbags.rosbag2 import ReaderError

    # Corrupt bytes surface as whatever the parsing step trips over: a bad length overflows a seek, a bad opcode
    # indexes past an end, lz4 raises RuntimeError. Caught only around rosbags' own reading calls.
    errors: list[type[BaseException]] = [
        ReaderError,
        apsw.Error,
        struct.error,
        OSError,
        EOFError,
        ValueError,
        KeyError,
        TypeError,
        IndexError,
        ArithmeticError,
        RuntimeError,
        MemoryError,
    ]
    try:
        from backports import zstd

        errors.append(zstd.ZstdError)
    except (ImportError, AttributeError):  # pragma: no cover - other Python versions
        pass
    return tuple(errors)


# ---------------------------------------------------------------------------------------------- reading
class BagReader:
    """A rosbag2 bag opened for reading; use as a context manager."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._reader: Any = None

    def __enter__(self) -> BagReader:
        self.open()
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def open(self) -> None:
        from rosbags.rosbag2 import Reader

        path = self.path
        if not path.exists():
            raise BagError(f"no such bag: {path}")
        if path.is_dir() and not (path / METADATA).is_file():
            raise BagError(
                f"{path} is not a rosbag2 bag: it has no metadata.yaml (a recording that was killed? "
                "`ros2 bag reindex` rebuilds it)"
            )
        problem = metadata_problem(path) if path.is_dir() else None
        if problem is not None:
            raise BagError(f"cannot read bag {path}: {problem}")
        try:
            reader = Reader(path)
            reader.open()
        except _reader_errors() as exc:
            raise BagError(f"cannot read bag {path}: {explain(exc, path)}") from None
        self._reader = reader

    def close(self) -> None:
        reader, self._reader = self._reader, None
        if reader is not None:
            try:
                reader.close()
            except _reader_errors():  # closing a half-broken bag must not hide the error that stopped us
                pass

    @property
    def reader(self) -> Any:
        if self._reader is None:
            raise BagError(f"bag {self.path} is not open")
        return self._reader

    @property
    def storage(self) -> str:
        """'mcap' or 'sqlite3'."""
        from rosbags.rosbag2.storage_mcap import McapReader

        storage = self.reader.storage
        inner = getattr(storage, "storages", [storage])
        return "mcap" if inner and isinstance(inner[0], McapReader) else "sqlite3"

    @property
    def start_ns(self) -> int:
        return int(self.reader.start_time)

    @property
    def end_ns(self) -> int:
        return int(self.reader.end_time)

    def topics(self) -> list[TopicInfo]:
        """Every topic with its type and message count, sorted by name."""
        counts: dict[tuple[str, str], int] = defaultdict(int)
        for c in self.reader.connections:
            counts[(c.topic, c.msgtype)] += c.msgcount
        return [TopicInfo(name, msgtype, n) for (name, msgtype), n in sorted(counts.items())]

    def connections(self, topic: str, msgtype: str | None = None) -> list[Any]:
        """The connections of `topic`; BagError listing the bag's topics if it is not there or of another type."""
        found = [c for c in self.reader.connections if c.topic == topic]
        if not found:
            listing = "; ".join(str(t) for t in self.topics()) or "none"
            raise BagError(f"topic {topic} is not in {self.path}; its topics: {listing}")
        if msgtype is not None:
            wrong = sorted({c.msgtype for c in found if c.msgtype != msgtype})
            if wrong:
                raise BagError(f"topic {topic} in {self.path} is {', '.join(wrong)}, not {msgtype}")
        return found

    def messages(self, connections: Sequence[Any], start_ns: int | None = None) -> Iterator[tuple[Any, int, bytes]]:
        """(connection, log time ns, raw CDR) in log-time order; a bag that breaks part-way raises BagError."""
        for chunk in self.batches(connections, 256, start_ns):
            yield from chunk

    def batches(
        self, connections: Sequence[Any], size: int, start_ns: int | None = None
    ) -> Iterator[list[tuple[Any, int, bytes]]]:
        """The same messages in lists of up to `size` (one Python layer less per message than `messages`)."""
        for found in self.columns(connections, size, start_ns):
            yield list(zip(found.connections, found.log_ns, found.datas))

    def columns(self, connections: Sequence[Any], size: int, start_ns: int | None = None) -> Iterator[Columns]:
        """The same messages as columns of up to `size` messages (no tuple per message)."""
        errors = _reader_errors()
        found_in = self._bulk(connections, start_ns, size)
        if found_in is None:
            iterator = self.reader.messages(connections=list(connections), start=start_ns)
            found_in = (Columns(*map(list, zip(*chunk))) for chunk in iter(lambda: list(islice(iterator, size)), []))
        check_rows = self.storage == "sqlite3"  # a column holds whatever was written into the database
        read = 0
        while True:
            try:
                found = next(found_in, None)
            except errors as exc:
                raise BagError(f"cannot read bag {self.path}: {explain(exc, self.path, after=read)}") from None
            if found is None:
                return
            if check_rows:
                _check_rows(found, self.path, read)
            for at in range(0, len(found.log_ns), size):
                part = found if len(found.log_ns) <= size else found.part(at, at + size)
                read += len(part.log_ns)
                yield part

    def reads_in_bulk(self, connections: Sequence[Any]) -> bool:
        """Whether `columns` reads these connections through a bulk path (bulk_reading.py) rather than rosbags'."""
        return self._bulk(connections, None, 1) is not None

    def _bulk(self, connections: Sequence[Any], start_ns: int | None, size: int) -> Iterator[Columns] | None:
        if version("rosbags") not in BULK_TESTED_ROSBAGS:
            return None
        return read_columns(self.reader, connections, start_ns, size)


def _check_rows(found: Columns, path: Path, before: int) -> None:
    """Every row an integer timestamp and bytes: sqlite3 hands back any type a damaged or hand-edited row holds."""
    for k, (timestamp, data) in enumerate(zip(found.log_ns, found.datas)):
        if type(timestamp) is not int:
            problem = f"a timestamp that is {type(timestamp).__name__}, not an integer"
        elif not isinstance(data, (bytes, memoryview)):
            problem = f"data that is {type(data).__name__}, not bytes"
        else:
            continue
        raise BagError(
            f"cannot read bag {path}: message {before + k + 1} in its sqlite3 database has {problem} "
            "(a damaged or edited row)"
        )


# ---------------------------------------------------------------------------------------------- QoS
_NS = 1_000_000_000


def qos_profile(*, depth: int = 10, reliability: str = "reliable", durability: str = "volatile") -> Any:
    """A keep-last offered QoS profile for a bag's metadata (rosbags' Qos); durations left at the default."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    zero = QosTime(0, 0)
    return Qos(
        QosHistory.KEEP_LAST,
        depth,
        QosReliability[reliability.upper()],
        QosDurability[durability.upper()],
        zero,
        zero,
        QosLiveliness.AUTOMATIC,
        zero,
        False,
    )


def qos_from_rclpy(profile: Any) -> Any:
    """rclpy's QoSProfile (e.g. a publisher's, from the graph) → rosbags' Qos. The enums share their values."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    def duration(d: Any) -> Any:
        ns = int(d.nanoseconds)
        return QosTime(ns // _NS, ns % _NS)

    return Qos(
        QosHistory(int(profile.history)),
        int(profile.depth),
        QosReliability(int(profile.reliability)),
        QosDurability(int(profile.durability)),
        duration(profile.deadline),
        duration(profile.lifespan),
        QosLiveliness(int(profile.liveliness)),
        duration(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )


# ---------------------------------------------------------------------------------------------- writing
def typestore() -> Any:
    """rosbags' message definitions of ROS 2 Jazzy (what the bag's message_definitions table records)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


class BagWriter:
    """A new rosbag2 bag (version 9) in `storage` format; use as a context manager (an exception aborts it)."""

    def __init__(self, path: str | Path, storage: str = "mcap", *, bulk: bool = True) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

        if storage not in STORAGES:
            raise BagError(f"storage must be one of {', '.join(STORAGES)}, got {storage!r}")
        self.path = Path(path)
        self.storage_name = storage
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        try:
            self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=plugin)
            self._writer.open()
        except (WriterError, OSError) as exc:
            raise BagError(f"cannot create bag {self.path}: {one_line(exc)}") from None
        self._types: Any = None
        self._records: McapRecords | None = None  # the mcap record buffer, reused while the layouts stay
        self.bulk = _bulk_path(self._writer) if bulk else "per-message"
        self.count = 0

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *_rest: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def add_topic(
        self, topic: str, msgtype: str, *, qos: Sequence[Any] = (), msgdef: str | None = None, rihs01: str | None = None
    ) -> Any:
        """A connection for `topic`; the definition comes from the Jazzy typestore unless msgdef/rihs01 are given."""
        if msgdef is None or rihs01 is None:
            if self._types is None:
                self._types = typestore()
            if msgtype not in self._types.fielddefs:
                raise BagError(f"no message definition for {msgtype} (topic {topic})")
            return self._writer.add_connection(topic, msgtype, typestore=self._types, offered_qos_profiles=list(qos))
        return self._writer.add_connection(topic, msgtype, msgdef=msgdef, rihs01=rihs01, offered_qos_profiles=list(qos))

    def write(self, connection: Any, timestamp_ns: int, data: bytes | memoryview) -> None:
        """One message."""
        if self.bulk == "mcap-bulk":
            flush_pending_index(self._writer.storage)
        self._writer.write(connection, int(timestamp_ns), data)
        self.count += 1

    def write_block(
        self, connections: Sequence[Any], timestamps_ns: NDArray[np.int64], messages: Sequence[Encoded | Rows]
    ) -> None:
        """N messages on each connection, interleaved: for i in 0..N-1, message i of messages[k] on connections[k],
        all at timestamps_ns[i]. Each messages[k] is an `Encoded` batch or an (N, size) array of CDR rows."""
        timestamps = np.asarray(timestamps_ns, dtype=np.int64)
        n = len(timestamps)
        if n == 0:
            return
        batches = [encoded_batch(m) for m in messages]
        if len(connections) != len(batches) or any(b.count != n for b in batches):
            raise ValueError("write_block: one batch of N messages per connection, N = len(timestamps)")
        if timestamps.min() < 0:
            raise BagError("a bag timestamp cannot be negative")
        cids = [c.id for c in connections]
        if self.bulk == "mcap-bulk":
            if self._records is None or not self._records.fits(cids, batches, n):
                self._records = McapRecords(cids, batches, n)
            mcap_block(self._writer, cids, timestamps, self._records.fill(timestamps, batches), self._records.sizes(n))
        elif self.bulk == "sqlite3-bulk":
            _sqlite_block(self._writer, cids, timestamps, [b.rows() for b in batches])
        else:
            _plain_block(self._writer, connections, timestamps, [b.rows() for b in batches])
        self.count += n * len(connections)

    def close(self) -> None:
        """Finish the bag: indexes, statistics, metadata.yaml. It is readable only after this."""
        if self.bulk == "mcap-bulk":
            flush_pending_index(self._writer.storage)
        self._writer.close()

    def abort(self) -> None:
        """Stop without finishing (the caller removes the files)."""
        self._writer.abort()


def _bulk_path(writer: Any) -> str:
    """Which write_block path fits this writer: 'mcap-bulk', 'sqlite3-bulk' or 'per-message'."""
    from rosbags.rosbag2.enums import CompressionMode
    from rosbags.rosbag2.storage_mcap import McapWriter
    from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer

    if version("rosbags") not in BULK_TESTED_ROSBAGS or writer.compression_mode != CompressionMode.NONE:
        return "per-message"
    if type(writer.storage) is McapWriter:
        return "mcap-bulk"
    if type(writer.storage) is Sqlite3Writer:
        return "sqlite3-bulk"
    return "per-message"


def _split(rows: Rows) -> list[bytes]:
    size = rows.shape[1]
    flat = np.ascontiguousarray(rows).tobytes()
    return [flat[i : i + size] for i in range(0, len(flat), size)]


def _plain_block(writer: Any, connections: Sequence[Any], timestamps: NDArray[np.int64], rows: Sequence[Rows]) -> None:
    datas = [_split(r) for r in rows]
    for i, t in enumerate(timestamps.tolist()):
        for connection, data in zip(connections, datas):
            writer.write(connection, t, data[i])


def _sqlite_block(writer: Any, cids: Sequence[int], timestamps: NDArray[np.int64], rows: Sequence[Rows]) -> None:
    datas = [_split(r) for r in rows]
    ts = timestamps.tolist()
    k = range(len(cids))
    writer.storage.cursor.executemany(
        "INSERT INTO messages (topic_id, timestamp, data) VALUES(?, ?, ?)",
        ((cids[j], ts[i], datas[j][i]) for i in range(len(ts)) for j in k),
    )
    count_block(writer, cids, timestamps)


__all__ = ["BagError", "BagReader", "BagWriter", "STORAGES", "TopicInfo", "qos_from_rclpy", "qos_profile", "typestore"]
