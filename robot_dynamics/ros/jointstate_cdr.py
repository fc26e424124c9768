"""sensor_msgs/JointState and std_msgs/Float64MultiArray in CDR, with numpy: in bulk (the bag tools) and one
JointState at a time (`JointStateReader`, the node's raw input). It imports no ROS module.

A generic deserializer costs 20–40 µs per JointState here; but the messages of one bag nearly always share one
layout (the same frame_id and joint names, the same array lengths), so every message has the same size and its
numbers sit at the same byte offsets. `decode_jointstates` parses the layout of one message in Python, checks
that the others share it (one vectorised byte comparison), and reads every stamp and array of the whole batch as
strided views: well under 1 µs per message. Messages with another layout are decoded on their own (each layout
once), and messages that are not valid CDR are reported, not raised, so that one bad message costs one message.

The encoding (XCDR1, as ROS 2 Jazzy's Fast DDS writes it): a 4-byte encapsulation header (0x00 0x01 = little-endian
CDR, then two option bytes), then the fields, each aligned to its own size relative to the end of that header;
a string is a uint32 length that counts its NUL, the bytes, the NUL; a sequence is a uint32 count and its items,
and a float64 sequence aligns to 8 only when it is not empty. Fast DDS leaves padding bytes uninitialised and may
append up to 8 bytes after the last field, so neither padding nor a tail is part of a layout here.
The encoders write what rosbags' serializer writes (zero padding, no tail) — a test checks it byte for byte.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

ENCAPSULATION_SIZE = 4
CDR_LE = b"\x00\x01"  # representation identifier of little-endian plain CDR
STAMP = slice(4, 12)  # header.stamp: int32 sec, uint32 nanosec
# A layout is found once per distinct layout; a batch with more than this many is decoded message by message,
# so that a bag of all-different messages costs the per-message price, never a quadratic one.
MAX_BULK_LAYOUTS = 8

Array = NDArray[np.float64]
Index = NDArray[np.int64]
Rows = NDArray[np.uint8]

_U32 = struct.Struct("<I")
_I32 = struct.Struct("<i")
_STAMP = struct.Struct("<iI")
_F8 = np.dtype("<f8")


class CdrError(ValueError):
    """Bytes that are not the expected message in little-endian CDR; the message says what is wrong."""


class CdrNotRead(CdrError):
    """Bytes that may well be a valid message this module does not read (big-endian or XCDR2, text that is not
    UTF-8), as opposed to bytes that are no message at all: a general deserializer may still take them."""


# ---------------------------------------------------------------------------------------------- layouts
@dataclass(frozen=True)
class Slot:
    """A float64 sequence in a message: where its count is, where its first element is, and how many."""

    count_at: int
    offset: int
    count: int

    @property
    def stop(self) -> int:
        return self.offset + 8 * self.count


@dataclass(frozen=True)
class JointStateLayout:
    """Where everything is in one serialized JointState; every message with this layout differs only in numbers.

    `fixed` are the byte ranges (start, stop) that define the layout: the encapsulation's representation, the
    frame_id, the name count and every name, the array counts — not the stamp, the numbers or any padding.
    """

    size: int
    frame_id: str
    names: tuple[str, ...]
    position: Slot
    velocity: Slot
    effort: Slot
    fixed: tuple[tuple[int, int], ...] = field(repr=False)

    @property
    def end(self) -> int:
        """Where the last field ends; bytes after it are a tail that Fast DDS may add."""
        return max(self.effort.stop, self.effort.count_at + 4)


class _Cursor:
    """Reads CDR fields from `raw`, checking every bound; positions are absolute, alignment is CDR-relative."""

    def __init__(self, raw: bytes | memoryview, pos: int = ENCAPSULATION_SIZE) -> None:
        self.raw = raw
        self.pos = pos

    def align(self, size: int) -> None:
        origin = self.pos - ENCAPSULATION_SIZE
        self.pos = ENCAPSULATION_SIZE + ((origin + size - 1) & -size)

    def need(self, size: int, what: str) -> None:
        if self.pos + size > len(self.raw):
            raise CdrError(f"truncated: {what} at byte {self.pos} needs {size} bytes, the message has {len(self.raw)}")

    def uint32(self, what: str) -> int:
        self.align(4)
        self.need(4, what)
        (value,) = _U32.unpack_from(self.raw, self.pos)
        self.pos += 4
        return value

    def string(self, what: str) -> str:
        length = self.uint32(f"{what} length")
        if length == 0:
            raise CdrError(f"{what}: a CDR string has a length of at least 1 (its NUL)")
        self.need(length, what)
        data = bytes(self.raw[self.pos : self.pos + length])
        if data[-1] != 0:
            raise CdrError(f"{what}: the string is not NUL-terminated")
        self.pos += length
        try:
            return data[:-1].split(b"\0", 1)[0].decode("utf-8")  # an inner NUL ends the string, as in rclpy (C)
        except UnicodeDecodeError as exc:
            raise CdrNotRead(f"{what}: not UTF-8 ({exc.reason})") from None

    def count(self, what: str, item_size: int) -> int:
        n = self.uint32(f"{what} count")
        # Checked before anything is allocated: a corrupt count must not ask for gigabytes.
        if n * item_size > len(self.raw) - self.pos:
            raise CdrError(f"truncated: {what} claims {n} elements, the message has {len(self.raw) - self.pos} bytes left")
        return n

    def doubles(self, what: str) -> Slot:
        self.align(4)
        count_at = self.pos
        n = self.count(what, 8)
        if n:
            self.align(8)
            self.need(8 * n, what)
        slot = Slot(count_at, self.pos, n)
        self.pos += 8 * n
        return slot


def _check_encapsulation(raw: bytes | memoryview) -> None:
    if len(raw) < ENCAPSULATION_SIZE + 8:
        raise CdrError(f"truncated: {len(raw)} bytes is shorter than the encapsulation header and a stamp")
    if bytes(raw[:2]) != CDR_LE:
        raise CdrNotRead(f"not little-endian CDR (encapsulation {bytes(raw[:2]).hex()}); only 0001 is read here")


def _merged(ranges: list[tuple[int, int]]) -> tuple[tuple[int, int], ...]:
    """Adjacent ranges joined, so that a layout check makes as few comparisons as it can."""
    out: list[list[int]] = []
    for start, stop in ranges:
        if out and out[-1][1] == start:
            out[-1][1] = stop
        else:
            out.append([start, stop])
    return tuple((a, b) for a, b in out)


def parse_layout(raw: bytes | memoryview) -> JointStateLayout:
    """The layout of one serialized JointState; CdrError if the bytes are not one."""
    _check_encapsulation(raw)
    cur = _Cursor(raw, STAMP.stop)
    fixed = [(0, 2)]
    start = cur.pos
    frame_id = cur.string("header.frame_id")
    fixed.append((start, cur.pos))
    names = []
    n = cur.count("name", 5)  # the smallest string: length and NUL
    fixed.append((cur.pos - 4, cur.pos))
    for k in range(n):
        cur.align(4)
        start = cur.pos
        names.append(cur.string(f"name[{k}]"))
        fixed.append((start, cur.pos))
    slots = []
    for what in ("position", "velocity", "effort"):
        slot = cur.doubles(what)
        fixed.append((slot.count_at, slot.count_at + 4))
        slots.append(slot)
    return JointStateLayout(len(raw), frame_id, tuple(names), *slots, fixed=_merged(fixed))


# ---------------------------------------------------------------------------------------------- decoding
@dataclass(frozen=True)
class JointStateGroup:
    """Decoded messages that share one layout; row r is message `index[r]` of the batch."""

    layout: JointStateLayout
    index: Index
    stamp_ns: NDArray[np.int64]
    position: Array
    velocity: Array
    effort: Array


@dataclass(frozen=True)
class DecodedBatch:
    """A batch of serialized JointStates: groups by layout, and the messages that could not be decoded, with why."""

    count: int
    groups: list[JointStateGroup]
    errors: dict[int, str]


def _doubles(rows: Rows, slot: Slot) -> Array:
    if slot.count == 0:
        return np.zeros((rows.shape[0], 0))
    # A copy of the byte columns first: rows are not 8-aligned, and the caller keeps the numbers past the batch.
    return np.ascontiguousarray(rows[:, slot.offset : slot.stop]).view("<f8").astype(np.float64, copy=False)


def stamps_ns(rows: Rows) -> NDArray[np.int64]:
    """header.stamp of each row as int64 nanoseconds."""
    stamp = np.ascontiguousarray(rows[:, STAMP])
    sec = stamp[:, :4].copy().view("<i4")[:, 0].astype(np.int64)
    nsec = stamp[:, 4:].copy().view("<u4")[:, 0].astype(np.int64)
    return sec * 1_000_000_000 + nsec


def _group(rows: Rows, index: Index, layout: JointStateLayout) -> JointStateGroup:
    return JointStateGroup(
        layout, index, stamps_ns(rows), _doubles(rows, layout.position), _doubles(rows, layout.velocity),
        _doubles(rows, layout.effort),
    )


@njit(cache=True)
def _rows_match(rows, template, mask, columns):  # pragma: no cover - compiled
    """Row i matches when (rows[i] ^ template) & mask is zero at every column of `columns`."""
    out = np.empty(rows.shape[0], dtype=np.bool_)
    for i in range(rows.shape[0]):
        same = True
        for c in columns:
            if (rows[i, c] ^ template[c]) & mask[c]:
                same = False
                break
        out[i] = same
    return out


def _matching(rows: Rows, template: Rows, layout: JointStateLayout) -> NDArray[np.bool_]:
    """Rows whose layout bytes equal the template's (compared a 32-bit word at a time where the size allows)."""
    mask = np.zeros(rows.shape[1], dtype=np.uint8)
    for start, stop in layout.fixed:
        mask[start:stop] = 0xFF
    template = np.ascontiguousarray(template)
    if rows.shape[1] % 4 == 0 and rows.flags.c_contiguous:
        rows, template, mask = rows.view("<u4"), template.view("<u4"), mask.view("<u4")
    return _rows_match(rows, template, mask, np.flatnonzero(mask))


def _decode_one_by_one(datas: Sequence[bytes], index: Index, groups: list[JointStateGroup], errors: dict[int, str]) -> None:
    """The slow path: each message parsed on its own, messages of a layout still decoded together."""
    by_layout: dict[JointStateLayout, list[int]] = {}
    for i in index.tolist():
        try:
            by_layout.setdefault(parse_layout(datas[i]), []).append(i)
        except CdrError as exc:
            errors[i] = str(exc)
    for layout, members in by_layout.items():
        rows = np.frombuffer(b"".join(datas[i][: layout.size] for i in members), np.uint8).reshape(len(members), layout.size)
        groups.append(_group(rows, np.array(members, dtype=np.int64), layout))


def _decode_same_size(datas: Sequence[bytes], index: Index, size: int, groups: list[JointStateGroup], errors: dict[int, str]) -> None:
    """Messages of one byte size: find their layouts (usually one) and decode each layout's rows at once."""
    joined = b"".join(datas) if len(index) == len(datas) else b"".join([datas[i] for i in index.tolist()])
    rows = np.frombuffer(joined, np.uint8).reshape(len(index), size)
    left = np.arange(len(index))
    for _ in range(MAX_BULK_LAYOUTS):
        if not len(left):
            return
        first = int(left[0])
        try:
            layout = parse_layout(datas[int(index[first])])
        except CdrError as exc:
            errors[int(index[first])] = str(exc)
            left = left[1:]
            continue
        # Indexing copies the rows: skipped in the usual case, where every row is still left and all match.
        whole = len(left) == rows.shape[0]
        same = _matching(rows if whole else rows[left], rows[first], layout)
        if whole and bool(same.all()):
            groups.append(_group(rows, index, layout))
            return
        members = left[same]
        groups.append(_group(rows[members], index[members], layout))
        left = left[~same]
    _decode_one_by_one(datas, index[left], groups, errors)


def decode_jointstates(datas: Sequence[bytes]) -> DecodedBatch:
    """Decode serialized JointStates in bulk; never raises for bad data (see `DecodedBatch.errors`)."""
    count = len(datas)
    groups: list[JointStateGroup] = []
    errors: dict[int, str] = {}
    if not count:
        return DecodedBatch(0, groups, errors)
    sizes = np.fromiter(map(len, datas), dtype=np.int64, count=count)
    first = int(sizes[0])
    if first >= ENCAPSULATION_SIZE + 8 and bool(np.all(sizes == first)):
        _decode_same_size(datas, np.arange(count, dtype=np.int64), first, groups, errors)
    else:
        for size in np.unique(sizes).tolist():
            index = np.flatnonzero(sizes == size).astype(np.int64)
            if size < ENCAPSULATION_SIZE + 8:
                for i in index.tolist():
                    errors[i] = f"truncated: {size} bytes is shorter than the encapsulation header and a stamp"
            else:
                _decode_same_size(datas, index, size, groups, errors)
    return DecodedBatch(count, groups, errors)


class JointStateValues(NamedTuple):
    """One decoded JointState (a NamedTuple, not a dataclass: it is made per message at 1 kHz, in a third of the time)."""

    stamp_ns: int
    frame_id: str
    names: tuple[str, ...]
    position: Array
    velocity: Array
    effort: Array


def decode_jointstate(raw: bytes | memoryview) -> JointStateValues:
    """Decode one serialized JointState (CdrError if it is not one)."""
    layout = parse_layout(raw)
    rows = np.frombuffer(bytes(raw[: layout.size]), np.uint8).reshape(1, layout.size)
    g = _group(rows, np.zeros(1, dtype=np.int64), layout)
    return JointStateValues(int(g.stamp_ns[0]), layout.frame_id, layout.names, g.position[0], g.velocity[0], g.effort[0])


class JointStateReader:
    """Serialized JointStates one at a time, for a live subscription: the layout of the last message is kept.

    A message with that layout costs a size check, a byte comparison and three array views (≈3 µs, against ≈12 µs
    for rclpy's deserialization into a message object); another layout is parsed (and kept) instead. The arrays
    returned are read-only views of `raw`, valid as long as it is.
    """

    def __init__(self) -> None:
        self._layout: JointStateLayout | None = None
        self._prefix = b""  # the bytes from the frame_id to the position count: layout, and usually padding too
        self._counts: tuple[bytes, ...] = ()  # the velocity and effort counts, which come after the prefix
        self._fixed: tuple[tuple[int, int, bytes], ...] = ()

    def read(self, raw: bytes) -> JointStateValues:
        """The message's values; CdrError if `raw` is not a little-endian CDR JointState."""
        layout = self._layout
        if layout is None or len(raw) != layout.size or not self._same_layout(raw, layout):
            layout = self._adopt(raw)
        sec, nanosec = _STAMP.unpack_from(raw, STAMP.start)
        p, v, e = layout.position, layout.velocity, layout.effort
        return JointStateValues(
            sec * 1_000_000_000 + nanosec, layout.frame_id, layout.names,
            np.frombuffer(raw, _F8, p.count, p.offset), np.frombuffer(raw, _F8, v.count, v.offset),
            np.frombuffer(raw, _F8, e.count, e.offset),
        )  # fmt: skip

    def _same_layout(self, raw: bytes, layout: JointStateLayout) -> bool:
        v, e = layout.velocity.count_at, layout.effort.count_at
        if raw[STAMP.stop : layout.position.count_at + 4] == self._prefix and raw[:2] == CDR_LE:
            return raw[v : v + 4] == self._counts[0] and raw[e : e + 4] == self._counts[1]
        # Padding bytes may differ (Fast DDS leaves them as they were): compare exactly the layout's bytes.
        return all(raw[a:b] == expected for a, b, expected in self._fixed)

    def _adopt(self, raw: bytes) -> JointStateLayout:
        layout = parse_layout(raw)
        self._layout = layout
        self._prefix = raw[STAMP.stop : layout.position.count_at + 4]
        self._counts = tuple(raw[s.count_at : s.count_at + 4] for s in (layout.velocity, layout.effort))
        self._fixed = tuple((a, b, raw[a:b]) for a, b in layout.fixed)
        return layout


# ---------------------------------------------------------------------------------------------- encoding
class _Builder:
    """Writes CDR fields with zero padding, as rosbags' serializer does; positions as in `_Cursor`."""

    def __init__(self) -> None:
        self.buf = bytearray(CDR_LE + b"\x00\x00")

    @property
    def pos(self) -> int:
        return len(self.buf)

    def align(self, size: int) -> None:
        origin = self.pos - ENCAPSULATION_SIZE
        self.buf += bytes(((origin + size - 1) & -size) - origin)

    def uint32(self, value: int) -> int:
        self.align(4)
        at = self.pos
        self.buf += _U32.pack(value)
        return at

    def string(self, text: str) -> None:
        data = text.encode("utf-8")
        self.uint32(len(data) + 1)
        self.buf += data + b"\x00"

    def doubles(self, count: int) -> Slot:
        count_at = self.uint32(count)
        if count:
            self.align(8)
        slot = Slot(count_at, self.pos, count)
        self.buf += bytes(8 * count)
        return slot


def jointstate_template(
    frame_id: str, names: Sequence[str], position: int, velocity: int, effort: int
) -> tuple[bytes, JointStateLayout]:
    """A JointState with these names and array lengths, stamp and numbers zero, and its layout."""
    b = _Builder()
    b.buf += bytes(8)  # stamp
    b.string(frame_id)
    b.uint32(len(names))
    for name in names:
        b.string(name)
    b.doubles(position)
    b.doubles(velocity)
    b.doubles(effort)
    raw = bytes(b.buf)
    return raw, parse_layout(raw)


@dataclass(frozen=True)
class Encoded:
    """N serialized messages of one layout, described rather than laid out: the bytes they share (`template`)
    and the byte columns where they differ, each (offset, an (N, width) uint8 array).

    A bag writer lays them out where they go (`fill`); a writer that reuses its buffer from batch to batch needs
    to write the template only once, and then just the columns — the stamps and the numbers.
    """

    template: bytes
    columns: tuple[tuple[int, Rows], ...]
    count: int

    @property
    def size(self) -> int:
        return len(self.template)

    def fill(self, out: Rows, *, template: bool = True) -> None:
        """Write the messages into `out` (N, size), a row per message (with the template unless it is there)."""
        if template:
            out[:] = np.frombuffer(self.template, np.uint8)
        for offset, column in self.columns:
            out[:, offset : offset + column.shape[1]] = column

    def rows(self) -> Rows:
        """The messages as a new (N, size) array."""
        out = np.empty((self.count, self.size), dtype=np.uint8)
        self.fill(out)
        return out


def stamp_column(stamp_ns: NDArray[np.int64]) -> Rows:
    """header.stamp (int32 sec, uint32 nanosec) of N messages as an (N, 8) byte column; one for many topics."""
    stamp_ns = np.asarray(stamp_ns, dtype=np.int64)
    sec, nsec = np.divmod(stamp_ns, 1_000_000_000)  # floor division: a negative time keeps nanosec in [0, 1e9)
    if len(sec) and (sec.min() < -(2**31) or sec.max() >= 2**31):
        raise ValueError("a stamp does not fit builtin_interfaces/Time (int32 seconds)")
    out = np.empty((len(stamp_ns), 2), dtype="<u4")
    out[:, 0] = sec.astype("<i4").view("<u4")
    out[:, 1] = nsec
    return out.view(np.uint8)


def _doubles_column(slot: Slot, values: Array | None, count: int, what: str) -> tuple[int, Rows]:
    v = np.ascontiguousarray(values, dtype="<f8")
    if v.shape != (count, slot.count):
        raise ValueError(f"{what} has shape {v.shape}, the layout needs {(count, slot.count)}")
    return slot.offset, v.view(np.uint8).reshape(count, 8 * slot.count)


def jointstates(
    stamp_ns: NDArray[np.int64] | Rows,
    names: Sequence[str],
    *,
    position: Array | None = None,
    velocity: Array | None = None,
    effort: Array | None = None,
    frame_id: str = "",
) -> Encoded:
    """N JointStates with one frame_id and name list (an array given as None is empty in every message).

    `stamp_ns`: int64 nanoseconds, or a `stamp_column` already made (shared by the topics of one input).
    """
    counts = [0 if a is None else int(np.shape(a)[1]) for a in (position, velocity, effort)]
    template, layout = jointstate_template(frame_id, names, *counts)
    stamps = stamp_ns if getattr(stamp_ns, "dtype", None) == np.uint8 else stamp_column(stamp_ns)  # type: ignore[arg-type]
    n = stamps.shape[0]
    columns = [(STAMP.start, stamps)]
    for slot, values, what in ((layout.position, position, "position"), (layout.velocity, velocity, "velocity"), (layout.effort, effort, "effort")):
        if slot.count:
            columns.append(_doubles_column(slot, values, n, what))
    return Encoded(template, tuple(columns), n)


def encode_jointstates(
    stamp_ns: NDArray[np.int64],
    names: Sequence[str],
    *,
    position: Array | None = None,
    velocity: Array | None = None,
    effort: Array | None = None,
    frame_id: str = "",
) -> Rows:
    """N JointStates as an (N, size) byte array — row i is message i's CDR (see `jointstates`)."""
    return jointstates(stamp_ns, names, position=position, velocity=velocity, effort=effort, frame_id=frame_id).rows()


@dataclass(frozen=True)
class Dimension:
    """std_msgs/MultiArrayDimension."""

    label: str
    size: int
    stride: int


def float64_multiarray_template(dims: Sequence[Dimension], count: int, data_offset: int = 0) -> tuple[bytes, Slot]:
    """A Float64MultiArray with this layout and `count` zero data, and where its data is."""
    b = _Builder()
    b.uint32(len(dims))
    for d in dims:
        b.string(d.label)
        b.uint32(d.size)
        b.uint32(d.stride)
    b.uint32(data_offset)
    slot = b.doubles(count)
    return bytes(b.buf), slot


def float64_multiarrays(data: Array, dims: Sequence[Dimension] = (), data_offset: int = 0) -> Encoded:
    """N Float64MultiArrays, data row i in message i."""
    data = np.asarray(data, dtype=float)
    data = data.reshape(data.shape[0], -1)
    template, slot = float64_multiarray_template(dims, data.shape[1], data_offset)
    columns = (_doubles_column(slot, data, data.shape[0], "data"),) if slot.count else ()
    return Encoded(template, columns, data.shape[0])


def encode_float64_multiarrays(data: Array, dims: Sequence[Dimension] = (), data_offset: int = 0) -> Rows:
    """N Float64MultiArrays as an (N, size) byte array."""
    return float64_multiarrays(data, dims, data_offset).rows()


def decode_float64_multiarray(raw: bytes | memoryview) -> tuple[list[Dimension], int, Array]:
    """(dims, data_offset, data) of one serialized Float64MultiArray (CdrError if it is not one)."""
    if len(raw) < ENCAPSULATION_SIZE + 8 or bytes(raw[:2]) != CDR_LE:
        raise CdrError("not a little-endian CDR Float64MultiArray")
    cur = _Cursor(raw)
    dims = []
    for k in range(cur.count("layout.dim", 13)):
        label = cur.string(f"layout.dim[{k}].label")
        dims.append(Dimension(label, cur.uint32("size"), cur.uint32("stride")))
    offset = cur.uint32("layout.data_offset")
    slot = cur.doubles("data")
    return dims, offset, np.frombuffer(bytes(raw[slot.offset : slot.stop]), "<f8").astype(float)


def split_rows(rows: Rows) -> list[bytes]:
    """Each row of an (N, size) byte array as its own bytes object (what a bag writer takes)."""
    size = rows.shape[1]
    flat = rows.tobytes()
    return [flat[i : i + size] for i in range(0, len(flat), size)]


__all__ = [
    "CdrError",
    "DecodedBatch",
    "Dimension",
    "Encoded",
    "JointStateGroup",
    "JointStateLayout",
    "JointStateValues",
    "Slot",
    "decode_float64_multiarray",
    "decode_jointstate",
    "decode_jointstates",
    "encode_float64_multiarrays",
    "encode_jointstates",
    "float64_multiarray_template",
    "float64_multiarrays",
    "jointstate_template",
    "jointstates",
    "parse_layout",
    "split_rows",
    "stamp_column",
    "stamps_ns",
]
