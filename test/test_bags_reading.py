"""BagReader's bulk paths (bags/bulk_reading.py, mcap_chunks.py) read what rosbags' reader reads, in its order, with
its errors.

Every bag here is written by rosbags' own Writer, and every expectation is rosbags' own Reader on the same file.
"""

from __future__ import annotations

import re
import struct
from pathlib import Path
from typing import Any

import pytest
from bagutil import typestore

from robot_dynamics.bags.bagfile import BagError, BagReader
from robot_dynamics.bags.bulk_reading import Columns

T0 = 1_700_000_000_000_000_000
TOPICS = ["/a", "/b", "/c"]
SIZE = 700  # bytes of each message: a few thousand of them fill several of rosbags' 1 MiB chunks


def write(path: Path, log_ns: list[int], storage: str = "mcap") -> Path:
    """Messages on three topics in turn, each `SIZE` bytes that say which message it is; in this write order."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    store = typestore()
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        connections = [writer.add_connection(t, "std_msgs/msg/String", typestore=store) for t in TOPICS]
        for k, t in enumerate(log_ns):
            writer.write(connections[k % 3], t, k.to_bytes(4, "little") * (SIZE // 4))
    return path


def rosbags_reads(path: Path, topics: list[str], start_ns: int | None = None) -> list[tuple[str, int, bytes]]:
    from rosbags.rosbag2 import Reader

    with Reader(path) as reader:
        connections = [c for c in reader.connections if c.topic in topics]
        return [(c.topic, t, bytes(d)) for c, t, d in reader.messages(connections=connections, start=start_ns)]


def ours(path: Path, topics: list[str], start_ns: int | None = None, size: int = 500) -> tuple[bool, list]:
    with BagReader(path) as reader:
        connections = [c for t in topics for c in reader.connections(t)]
        read = [(c.topic, t, bytes(d)) for chunk in reader.batches(connections, size, start_ns) for c, t, d in chunk]
        return reader.reads_in_bulk(connections), read


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
@pytest.mark.parametrize("topics", [["/a"], ["/b", "/c"], TOPICS], ids=["one", "two", "all"])
@pytest.mark.parametrize("start", [None, 1234], ids=["whole", "from_a_time"])
def test_the_bulk_path_reads_what_rosbags_reads(tmp_path, storage, topics, start):
    n = 6000  # about four mcap chunks; for sqlite3, twelve fetches of 500 rows
    bag = write(tmp_path / "bag", [T0 + 1000 * k for k in range(n)], storage)
    start_ns = None if start is None else T0 + 1000 * start + 1  # inside a chunk, between two messages
    bulk, read = ours(bag, topics, start_ns)
    assert bulk
    expected = rosbags_reads(bag, topics, start_ns)
    assert read == expected
    assert len(expected) == sum(1 for k in range(n) if TOPICS[k % 3] in topics and (start is None or k > start))


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_messages_written_out_of_order_come_in_log_time_order_as_rosbags_orders_ties(tmp_path, storage):
    n = 6000
    # Each block of 20 written backwards, with ties: the chunks still follow one another in time (a chunk closes
    # only after a write, so an early one could straddle a boundary; those bags take rosbags' path, also checked).
    times = [T0 + 1000 * (k - k % 20) + 50 * (19 - k % 20) // 2 for k in range(n)]
    bag = write(tmp_path / "bag", times, storage)
    _, read = ours(bag, TOPICS)
    assert read == rosbags_reads(bag, TOPICS)
    assert [t for _, t, _ in read] == sorted(times)


def test_chunks_that_overlap_in_time_are_left_to_rosbags_merge(tmp_path):
    n = 6000
    times = [T0 + 1000 * k for k in range(n // 2, n)] + [T0 + 1000 * k + 1 for k in range(n // 2)]
    bag = write(tmp_path / "bag", times)
    bulk, read = ours(bag, TOPICS)
    assert not bulk
    assert read == rosbags_reads(bag, TOPICS)
    assert [t for _, t, _ in read] == sorted(times)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_bare_data_file(tmp_path, storage):
    bag = write(tmp_path / "bag", [T0 + 1000 * (k // 3) for k in range(3000)], storage)  # ties, in threes
    (data,) = [p for p in bag.iterdir() if p.suffix in (".mcap", ".db3")]
    bulk, read = ours(data, ["/b", "/a"])
    assert bulk and read == rosbags_reads(data, ["/b", "/a"])


def errors_both_ways(bag: Path) -> list[str]:
    """The BagError of reading /a through the bulk path, then through rosbags' (the count of messages read before
    it left out: the two paths stop at different points of the same chunk)."""
    errors = []
    for bulk in (True, False):
        with BagReader(bag) as reader:
            connections = reader.connections("/a")
            assert reader.reads_in_bulk(connections)
            if not bulk:
                reader._bulk = lambda *_: None  # what a reader without the bulk path does
            with pytest.raises(BagError) as caught:
                for _ in reader.batches(connections, 500):
                    pass
            errors.append(re.sub(r"after \d+ messages were read", "after N messages were read", str(caught.value)))
    return errors


def _message_length(length: int):
    def change(raw: bytearray, _last_chunk: object) -> None:  # a message record in the middle of the file
        at = raw.index(b"\x05" + (22 + SIZE).to_bytes(8, "little"), len(raw) // 2)
        raw[at + 1 : at + 9] = length.to_bytes(8, "little")

    return change


def _last_chunk_near_the_end(raw: bytearray, last: Any) -> None:
    """The summary's record of the last chunk says it starts 20 bytes before the end of the file."""
    key = struct.pack(
        "<QQQQ", last.message_start_time, last.message_end_time, last.chunk_start_offset, last.chunk_length
    )
    at = raw.rindex(key)
    raw[at + 16 : at + 24] = struct.pack("<Q", len(raw) - 20)


DAMAGES = {
    "a_record_past_its_chunk": (_message_length(10**6), "cannot read bag"),
    "a_record_shorter_than_a_message_header": (_message_length(5), "cannot read bag"),
    "a_chunk_index_past_the_data": (_last_chunk_near_the_end, "truncated or damaged record"),
}


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_a_damaged_file_is_the_error_rosbags_reports(tmp_path, damage):
    from rosbags.rosbag2 import Reader

    change, words = DAMAGES[damage]
    bag = write(tmp_path / "bag", [T0 + 1000 * k for k in range(6000)])
    (data,) = bag.glob("*.mcap")
    with Reader(bag) as reader:
        last = reader.storage.storages[0].chunks[-1]
    raw = bytearray(data.read_bytes())
    change(raw, last)
    data.write_bytes(bytes(raw))
    bulk, rosbags = errors_both_ways(bag)
    assert bulk == rosbags
    assert words in bulk


def test_no_connections_are_all_of_them_as_for_rosbags(tmp_path):
    bag = write(tmp_path / "bag", [T0 + 1000 * k for k in range(3000)])
    with BagReader(bag) as reader:
        assert not reader.reads_in_bulk([])
        read = [(c.topic, t, bytes(d)) for chunk in reader.batches([], 500) for c, t, d in chunk]
    assert read == rosbags_reads(bag, TOPICS)


def test_columns_sort_stably_by_log_time():
    found = Columns(["x", "y", "z", "w"], [3, 1, 3, 1], [b"0", b"1", b"2", b"3"]).in_time_order()
    assert (found.connections, found.log_ns, found.datas) == (
        ["y", "w", "x", "z"],
        [1, 1, 3, 3],
        [b"1", b"3", b"0", b"2"],
    )
    ordered = Columns(["x"], [1], [b"0"])
    assert ordered.in_time_order() is ordered
