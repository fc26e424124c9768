"""Corrupt rosbag2 bags, each made from a good one by one change: metadata, mcap records, sqlite pages, bare files.

`CASES` maps a case name to the storage of the good bag it starts from (a directory written by rosbags, 3000
two-link JointStates), the change that damages it, and what the refusal must say; `make(name, folder)` builds it and
returns the path to give a tool. The tests (test_robustness_bags.py) expect each to be refused with one line in the
user's terms.
"""

from __future__ import annotations

import shutil
import sqlite3
from collections.abc import Callable
from pathlib import Path

from bagutil import TWO_LINK_JOINTS, trajectory_states, write_bag

COUNT = 3000  # messages: several mcap chunks, so that damage can be in the middle of the data


def good_bag(folder: Path, storage: str) -> Path:
    """A good bag (cached per folder and storage): copy it before damaging it."""
    path = folder / f"good_{storage}"
    if not path.exists():
        write_bag(path, trajectory_states(TWO_LINK_JOINTS, COUNT), storage)
    return path


def _data_file(bag: Path) -> Path:
    (data,) = [p for p in bag.iterdir() if p.suffix in (".mcap", ".db3")]
    return data


def _metadata(bag: Path) -> Path:
    return bag / "metadata.yaml"


def _edit_metadata(old: str, new: str) -> Callable[[Path], Path]:
    def change(bag: Path) -> Path:
        meta = _metadata(bag)
        text = meta.read_text()
        assert old in text, old
        meta.write_text(text.replace(old, new, 1))
        return bag

    return change


def _write_metadata(data: bytes) -> Callable[[Path], Path]:
    def change(bag: Path) -> Path:
        _metadata(bag).write_bytes(data)
        return bag

    return change


def _bytes(transform: Callable[[bytes], bytes]) -> Callable[[Path], Path]:
    def change(bag: Path) -> Path:
        data = _data_file(bag)
        data.write_bytes(transform(data.read_bytes()))
        return bag

    return change


def _overwrite(at: float, size: int, filler: bytes = b"\xff") -> Callable[[bytes], bytes]:
    def transform(data: bytes) -> bytes:
        start = int(len(data) * at)
        return data[:start] + (filler * size)[: len(data) - start] + data[start + size :]

    return transform


def _random(size: int, seed: int = 0) -> bytes:
    import numpy as np

    return np.random.default_rng(seed).integers(0, 256, size, dtype=np.uint8).tobytes()


def _sql(statement: str) -> Callable[[Path], Path]:
    def change(bag: Path) -> Path:
        db = sqlite3.connect(_data_file(bag))
        db.executescript(statement)
        db.commit()
        db.close()
        return bag

    return change


def _bare(bag: Path) -> Path:
    """The data file alone, outside its directory (rosbags opens a bare .mcap/.db3)."""
    data = _data_file(bag)
    bare = bag.parent / f"{bag.name}_bare{data.suffix}"
    shutil.copy(data, bare)
    return bare


def _then(*changes: Callable[[Path], Path]) -> Callable[[Path], Path]:
    def change(bag: Path) -> Path:
        for c in changes:
            bag = c(bag)
        return bag

    return change


def _remove_data(bag: Path) -> Path:
    _data_file(bag).unlink()
    return bag


def _metadata_folder(bag: Path) -> Path:
    _metadata(bag).unlink()
    _metadata(bag).mkdir()
    return bag


# name → (storage of the good bag, the change, what the refusal must say)
CASES: dict[str, tuple[str, Callable[[Path], Path], str]] = {
    # metadata.yaml
    "metadata_empty": ("mcap", _write_metadata(b""), "its metadata.yaml is not rosbag2 metadata"),
    "metadata_not_yaml": (
        "mcap",
        _write_metadata(b"rosbag2_bagfile_information: [\n"),
        "its metadata.yaml is not usable: not valid YAML at line 2",
    ),
    "metadata_list": ("mcap", _write_metadata(b"- 1\n- 2\n"), "its metadata.yaml is not rosbag2 metadata"),
    "metadata_no_information": ("mcap", _write_metadata(b"something_else: 1\n"), "no rosbag2_bagfile_information"),
    "metadata_not_utf8": ("mcap", _write_metadata(b"rosbag2_bagfile_information:\n  version: \xff\xfe\n"), "not UTF-8"),
    "metadata_nested_deep": (
        "mcap",
        _write_metadata(b"rosbag2_bagfile_information: " + b"[" * 20000 + b"]" * 20000),
        "nested too deeply",
    ),
    "metadata_version_99": ("mcap", _edit_metadata("  version: 9", "  version: 99"), "format version 99"),
    "metadata_version_text": (
        "mcap",
        _edit_metadata("  version: 9", "  version: nine"),
        "a field is missing or of the wrong kind",
    ),
    "metadata_no_version": ("mcap", _edit_metadata("  version: 9\n", "\n"), "has no 'version' field"),
    "metadata_storage_unknown": (
        "mcap",
        _edit_metadata("storage_identifier: mcap", "storage_identifier: tape"),
        "names the storage 'tape'",
    ),
    "metadata_storage_swapped": (
        "mcap",
        _edit_metadata("storage_identifier: mcap", "storage_identifier: sqlite3"),
        "good_mcap.mcap is not an sqlite3 database",
    ),
    "metadata_missing_file": (
        "mcap",
        _edit_metadata("  - good_mcap.mcap", "  - elsewhere.mcap"),
        "lists are missing: elsewhere.mcap",
    ),
    "metadata_files_not_a_list": (
        "mcap",
        _edit_metadata("  relative_file_paths:\n  - good_mcap.mcap", "  relative_file_paths: 5"),
        "a field is missing or of the wrong kind",
    ),
    "metadata_compression_unknown": (
        "mcap",
        _then(
            _edit_metadata("compression_format: ''", "compression_format: rar"),
            _edit_metadata("compression_mode: ''", "compression_mode: file"),
        ),
        "names the compression 'rar'",
    ),
    "metadata_compressed_but_not": (
        "mcap",
        _then(
            _edit_metadata("compression_format: ''", "compression_format: zstd"),
            _edit_metadata("compression_mode: ''", "compression_mode: file"),
        ),
        "cannot be decompressed",
    ),
    "metadata_topics_not_a_list": (
        "mcap",
        _edit_metadata("  topics_with_message_count:\n", "  topics_with_message_count: 7\n  unused:\n"),
        "a field is missing or of the wrong kind",
    ),
    "metadata_serialization_unknown": (
        "mcap",
        _edit_metadata("serialization_format: cdr", "serialization_format: json"),
        "serialized as json",
    ),
    "metadata_folder": ("mcap", _metadata_folder, "it has no metadata.yaml"),
    "metadata_only": ("mcap", _remove_data, "lists are missing: good_mcap.mcap"),
    # mcap bytes
    "mcap_empty": ("mcap", _bytes(lambda d: b""), "good_mcap.mcap is empty"),
    "mcap_magic_only": ("mcap", _bytes(lambda d: d[:8]), "good_mcap.mcap is damaged"),
    "mcap_bad_magic": ("mcap", _bytes(lambda d: b"\x89NOTMCAP" + d[8:]), "is not an mcap file"),
    "mcap_truncated_half": ("mcap", _bytes(lambda d: d[: len(d) // 2]), "truncated or damaged at the end"),
    "mcap_truncated_by_one": ("mcap", _bytes(lambda d: d[:-1]), "truncated or damaged at the end"),
    "mcap_footer_garbage": ("mcap", _bytes(lambda d: d[:-30] + _random(30)), "truncated or damaged at the end"),
    "mcap_chunk_garbage": ("mcap", _bytes(_overwrite(0.5, 64)), "stops parsing part-way"),
    "mcap_random": ("mcap", _bytes(lambda d: _random(len(d))), "is not an mcap file"),
    "mcap_is_sqlite": ("mcap", _bytes(lambda d: b"SQLite format 3\x00" + d[16:]), "is not an mcap file"),
    "mcap_bare_random": ("mcap", _then(_bytes(lambda d: _random(len(d), 1)), _bare), "is not an mcap file"),
    # sqlite3
    "sqlite_empty": ("sqlite3", _bytes(lambda d: b""), "tables are missing"),
    "sqlite_header_garbage": ("sqlite3", _bytes(lambda d: _random(100) + d[100:]), "is not an sqlite3 database"),
    "sqlite_pages_garbage": ("sqlite3", _bytes(_overwrite(0.3, 8192, b"\x13")), "damaged sqlite3 database"),
    "sqlite_truncated_half": ("sqlite3", _bytes(lambda d: d[: len(d) // 2]), "damaged sqlite3 database"),
    "sqlite_no_messages_table": ("sqlite3", _sql("DROP TABLE messages;"), "tables are missing"),
    "sqlite_no_topics_table": ("sqlite3", _sql("DROP TABLE topics;"), "tables are missing"),
    "sqlite_text_data": (
        "sqlite3",
        _sql("UPDATE messages SET data = 'text' WHERE id = 1500;"),
        "data that is str, not bytes",
    ),
    "sqlite_text_timestamps": (
        "sqlite3",
        _sql("UPDATE messages SET timestamp = 'soon' WHERE id % 5 = 0;"),
        "a timestamp that is str, not an integer",
    ),
    "sqlite_bare_random": ("sqlite3", _then(_bytes(lambda d: _random(len(d), 2)), _bare), "is not an sqlite3 database"),
}


def make(name: str, folder: Path) -> Path:
    """The corrupt bag `name`, built in `folder` from a copy of the good bag; the path to give a tool."""
    storage, change, _ = CASES[name]
    good = good_bag(folder, storage)
    bag = folder / name
    shutil.copytree(good, bag)  # the data file keeps its name (good_<storage>.*), as metadata.yaml says it
    return change(bag)


__all__ = ["CASES", "make"]
