"""Decoding: a bag's batch of JointStates at once (one layout check and strided views per layout), one JointState at
a time for a live subscription (`JointStateReader`, the last layout kept), and Float64MultiArray for reading back."""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.cdr.layout import (
    CDR_LE,
    ENCAPSULATION_SIZE,
    STAMP,
    CdrError,
    Cursor,
    Dimension,
    JointStateLayout,
    Slot,
    parse_layout,
)

# A layout is found once per distinct layout; a batch with more than this many is decoded message by message,
# so that a bag of all-different messages costs the per-message price, never a quadratic one.
MAX_BULK_LAYOUTS = 8

Array = NDArray[np.float64]
Index = NDArray[np.int64]
Rows = NDArray[np.uint8]

_STAMP = struct.Struct("<iI")
_F8 = np.dtype("<f8")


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


def _doubles(rows: Rows, slot: Slot, order: str) -> Array:
    if slot.count == 0:
        return np.zeros((rows.shape[0], 0))
    # A copy of the byte columns first: rows are not 8-aligned, and the caller keeps the numbers past the batch.
    return np.ascontiguousarray(rows[:, slot.offset : slot.stop]).view(order + "f8").astype(np.float64, copy=False)


def stamps_ns(rows: Rows, order: str = "<") -> NDArray[np.int64]:
    """header.stamp of each row as int64 nanoseconds."""
    stamp = np.ascontiguousarray(rows[:, STAMP])
    sec = stamp[:, :4].copy().view(order + "i4")[:, 0].astype(np.int64)
    nsec = stamp[:, 4:].copy().view(order + "u4")[:, 0].astype(np.int64)
    return sec * 1_000_000_000 + nsec


def _group(rows: Rows, index: Index, layout: JointStateLayout) -> JointStateGroup:
    return JointStateGroup(
        layout,
        index,
        stamps_ns(rows, layout.order),
        _doubles(rows, layout.position, layout.order),
        _doubles(rows, layout.velocity, layout.order),
        _doubles(rows, layout.effort, layout.order),
    )


def _matching(rows: Rows, template: Rows, layout: JointStateLayout) -> NDArray[np.bool_]:
    """Rows whose layout bytes equal the template's (compared a 32-bit word at a time where the size allows)."""
    mask = np.zeros(rows.shape[1], dtype=np.uint8)
    for start, stop in layout.fixed:
        mask[start:stop] = 0xFF
    template = np.ascontiguousarray(template)
    if rows.shape[1] % 4 == 0 and rows.flags.c_contiguous:
        rows, template, mask = rows.view("<u4"), template.view("<u4"), mask.view("<u4")
    from robot_dynamics.rowwise import rows_match  # here: importing this module needs no numba

    return rows_match(rows, template, mask, np.flatnonzero(mask))


def _decode_one_by_one(
    datas: Sequence[bytes], index: Index, groups: list[JointStateGroup], errors: dict[int, str]
) -> None:
    """The slow path: each message parsed on its own, messages of a layout still decoded together."""
    by_layout: dict[JointStateLayout, list[int]] = {}
    for i in index.tolist():
        try:
            by_layout.setdefault(parse_layout(datas[i]), []).append(i)
        except CdrError as exc:
            errors[i] = str(exc)
    for layout, members in by_layout.items():
        rows = np.frombuffer(b"".join(datas[i][: layout.size] for i in members), np.uint8).reshape(
            len(members), layout.size
        )
        groups.append(_group(rows, np.array(members, dtype=np.int64), layout))


def _decode_same_size(
    datas: Sequence[bytes], index: Index, size: int, groups: list[JointStateGroup], errors: dict[int, str]
) -> None:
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
    """One decoded JointState.

    A NamedTuple, not a dataclass: it is made per message at 1 kHz, in a third of the time.
    """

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
    return JointStateValues(
        int(g.stamp_ns[0]), layout.frame_id, layout.names, g.position[0], g.velocity[0], g.effort[0]
    )


class JointStateReader:
    """Serialized JointStates one at a time, for a live subscription: the layout of the last message is kept.

    A message with that layout costs a size check, a byte comparison and three array views, no message object
    (the README's benchmarks compare it with rclpy's deserializer); another layout is parsed (and kept) instead.
    The arrays returned are read-only views of `raw` (copies for big-endian CDR), valid as long as it is.
    """

    def __init__(self) -> None:
        self._layout: JointStateLayout | None = None
        self._prefix = b""  # the bytes from the frame_id to the position count: layout, and usually padding too
        self._counts: tuple[bytes, ...] = ()  # the velocity and effort counts, which come after the prefix
        self._fixed: tuple[tuple[int, int, bytes], ...] = ()
        self._encapsulation = CDR_LE
        self._stamp = _STAMP
        self._f8 = _F8

    @property
    def layout(self) -> JointStateLayout | None:
        """The layout of the last message read."""
        return self._layout

    def read(self, raw: bytes) -> JointStateValues:
        """The message's values; CdrError if `raw` is not a plain CDR JointState."""
        layout = self._layout
        if layout is None or len(raw) != layout.size or not self._same_layout(raw, layout):
            layout = self._learn_layout(raw)
        sec, nanosec = self._stamp.unpack_from(raw, STAMP.start)
        p, v, e, f8 = layout.position, layout.velocity, layout.effort, self._f8
        arrays = [np.frombuffer(raw, f8, s.count, s.offset) for s in (p, v, e)]
        if f8 is not _F8:  # big-endian: native copies, so that nothing downstream sees a foreign dtype
            arrays = [a.astype(np.float64) for a in arrays]
        return JointStateValues(sec * 1_000_000_000 + nanosec, layout.frame_id, layout.names, *arrays)

    def _same_layout(self, raw: bytes, layout: JointStateLayout) -> bool:
        v, e = layout.velocity.count_at, layout.effort.count_at
        if raw[STAMP.stop : layout.position.count_at + 4] == self._prefix and raw[:2] == self._encapsulation:
            return raw[v : v + 4] == self._counts[0] and raw[e : e + 4] == self._counts[1]
        # Padding bytes may differ (Fast DDS leaves them as they were): compare exactly the layout's bytes.
        return all(raw[a:b] == expected for a, b, expected in self._fixed)

    def _learn_layout(self, raw: bytes) -> JointStateLayout:
        layout = parse_layout(raw)
        self._layout = layout
        self._prefix = raw[STAMP.stop : layout.position.count_at + 4]
        self._counts = tuple(raw[s.count_at : s.count_at + 4] for s in (layout.velocity, layout.effort))
        self._fixed = tuple((a, b, raw[a:b]) for a, b in layout.fixed)
        self._encapsulation = bytes(raw[:2])
        self._stamp = _STAMP if layout.order == "<" else struct.Struct(">iI")
        self._f8 = _F8 if layout.order == "<" else np.dtype(">f8")
        return layout


def decode_float64_multiarray(raw: bytes | memoryview) -> tuple[list[Dimension], int, Array]:
    """(dims, data_offset, data) of one serialized Float64MultiArray (CdrError if it is not one)."""
    if len(raw) < ENCAPSULATION_SIZE + 8 or bytes(raw[:2]) != CDR_LE:
        raise CdrError("not a little-endian CDR Float64MultiArray")
    cur = Cursor(raw)
    dims = []
    for k in range(cur.count("layout.dim", 13)):
        label = cur.string(f"layout.dim[{k}].label")
        dims.append(Dimension(label, cur.uint32("size"), cur.uint32("stride")))
    offset = cur.uint32("layout.data_offset")
    slot = cur.doubles("data")
    return dims, offset, np.frombuffer(bytes(raw[slot.offset : slot.stop]), "<f8").astype(float)
