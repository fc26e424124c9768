"""What is wrong with a bag that cannot be read, said in the user's terms rather than in rosbags' or Python's.

rosbags reports a bad bag with its own words (`Invalid bag metadata: 'NoneType' object is not subscriptable.`), and
corrupt bytes surface as whatever its parser trips over (`unpack requires a buffer of 22 bytes`). `explain` turns
either into a sentence about the bag: which part is bad (metadata.yaml, or the data file, on opening or part-way
through the messages) and what is wrong with it. rosbags' own wording is matched for the version pinned in
requirements.txt; anything unrecognised gets the sentence for its part of the bag, without the library's text.
`metadata_problem` reads metadata.yaml first with the package's own YAML reader, so that its encoding, syntax and
depth are named exactly.
"""

from __future__ import annotations

import re
from pathlib import Path

from robot_dynamics.errors import ModelError
from robot_dynamics.sources.checks import short_name

METADATA = "metadata.yaml"
DATA_SUFFIXES = (".mcap", ".db3")

# (pattern in rosbags' message, sentence): the sentence may use the pattern's groups, and {file} (the data file).
_METADATA_WORDS: list[tuple[str, str]] = [
    (
        r"Rosbag2 version (?P<v>\S+) not supported",
        "its metadata.yaml says format version {v}; up to 9 (Jazzy) can be read",
    ),
    (r"A metadata key is missing KeyError\('(?P<k>[^']*)'\)", "its metadata.yaml has no '{k}' field"),
    (r"Invalid bag metadata", "its metadata.yaml is not rosbag2 metadata: a field is missing or of the wrong kind"),
    (r"Some database files are missing", "the data file(s) its metadata.yaml lists are missing: {missing}"),
    (
        r"Storage plugin '(?P<s>.*)' not supported",
        "its metadata.yaml names the storage '{s}'; mcap and sqlite3 can be read",
    ),
    (
        r"Compression format (?P<f>.*) is not supported",
        "its metadata.yaml names the compression {f}; only zstd can be read",
    ),
    (
        r"Serialization format \{'(?P<f>.*)'\} is not supported",
        "its messages are serialized as {f}; only cdr can be read",
    ),
    (r"Could not (read|load YAML from) ", "its metadata.yaml cannot be read"),
    (r"Unrecognized storage format", "it is neither a bag directory nor a .mcap or .db3 file"),
]
_DATA_WORDS: list[tuple[str, str]] = [
    (r"seems to be empty", "its data file {file} is empty"),
    (
        r"File end magic is invalid|Invalid MCAP footer|Invalid MCAP summary",
        "its data file {file} is truncated or damaged at the end (no valid mcap footer: a recording cut off?)",
    ),
    (r"File magic is invalid|Unexpected record", "its data file {file} is not an mcap file"),
    (r"Profile is not ros2", "its data file {file} is an mcap file, but not a ROS 2 one"),
    (r"or database missing tables", "its data file {file} is not a rosbag2 sqlite3 database (tables are missing)"),
    (r"file is not a database", "its data file {file} is not an sqlite3 database"),
    (r"database disk image is malformed|malformed", "its data file {file} is a damaged sqlite3 database"),
    (r"[Dd]ecompress|[Zz]std|compression", "its data file {file} cannot be decompressed"),
    (r"Truncated record|Chunk size mismatch|record length", "its data file {file} has a truncated or damaged record"),
    (r"Chunk checksum mismatch", "its data file {file} is damaged (a chunk's checksum does not match)"),
]


def explain(exc: BaseException, bag: Path, *, after: int | None = None) -> str:
    """One sentence for an error rosbags (or the code under it) raised while reading `bag`: on opening, or part-way
    through the messages when `after` (the number of messages read before it) is given."""
    text = " ".join(str(exc).split())
    files = _data_files(bag, text)
    where = (
        f" (after {after} messages were read)" if after else " (part-way through its messages)" if after == 0 else ""
    )
    if after is None:
        problem = metadata_problem(bag) if bag.is_dir() else None
        if problem is not None:
            return problem
        for pattern, sentence in _METADATA_WORDS:
            found = re.search(pattern, text)
            if found:
                return _fill(sentence, found, files, _missing(text))
    for pattern, sentence in _DATA_WORDS:
        found = re.search(pattern, text)
        if found:
            return _fill(sentence, found, files) + where
    storage = "mcap" if any(f.endswith(".mcap") for f in files) else "sqlite3" if files else "bag"
    if after is None:
        return f"its data file {_list(files)} is damaged: its {storage} data does not parse"
    part = f"after {after} messages were read" if after else "part-way through its messages"
    return f"its data file {_list(files)} is damaged: its {storage} data stops parsing {part}"


def metadata_problem(bag: Path) -> str | None:
    """What is wrong with a bag directory's metadata.yaml as YAML (encoding, syntax, depth, not a mapping), or None."""
    from robot_dynamics.sources.yaml_file import load_yaml

    try:
        data = load_yaml(bag / METADATA)
    except ModelError as exc:
        return f"its metadata.yaml is not usable: {exc.detail}"
    if not isinstance(data, dict) or not isinstance(data.get("rosbag2_bagfile_information"), dict):
        return "its metadata.yaml is not rosbag2 metadata (no rosbag2_bagfile_information mapping)"
    return None


def _fill(sentence: str, found: re.Match[str], files: list[str], missing: str = "?") -> str:
    values = {k: short_name(v) for k, v in found.groupdict().items() if v is not None}
    return sentence.format(file=_list(files), missing=missing, **values)


def _data_files(bag: Path, text: str) -> list[str]:
    """The data files the message names, else those of the bag (a bare file is its own data file)."""
    named = re.findall(r"([^\s'\"\[\]]+(?:\.mcap|\.db3))", text)
    if named:
        return sorted({Path(n).name for n in named})
    if bag.is_dir():
        try:
            return sorted(p.name for p in bag.iterdir() if p.suffix in DATA_SUFFIXES)
        except OSError:
            return []
    return [bag.name]


def _missing(text: str) -> str:
    names = re.findall(r"'([^']+)'", text)
    return ", ".join(short_name(Path(n).name) for n in names) or "?"


def _list(names: list[str]) -> str:
    if not names:
        return "(none found)"
    shown = ", ".join(short_name(n) for n in names[:3])
    return shown + (f" and {len(names) - 3} more" if len(names) > 3 else "")


__all__ = ["METADATA", "explain", "metadata_problem"]
