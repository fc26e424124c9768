"""Encoding the output messages: one template per layout (zero padding, as rosbags writes), filled with the
stamps and numbers of one message (`MessageTemplate.one`, the node) or of N at once (`Encoded`, the bag tools)."""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.cdr.layout import CDR_LE, ENCAPSULATION_SIZE, STAMP, U32, Dimension, Slot

Array = NDArray[np.float64]
Rows = NDArray[np.uint8]

_TIME = struct.Struct("<iI")  # builtin_interfaces/Time: int32 sec, uint32 nanosec


class _Builder:
    """Writes CDR fields with zero padding, as rosbags' serializer does; positions as in `layout.Cursor`."""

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
        self.buf += U32.pack(value)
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


@dataclass(frozen=True)
class MessageTemplate:
    """One message layout: its bytes with the stamp and the numbers zero, and where they go.

    Every output message of a topic with one frame_id has the same layout, so a message is the template with its
    stamp and float64 fields written in: `one` for the node (a message per input), `many` for the bag tools.
    """

    data: bytes
    stamp: bool  # whether the message starts with a header stamp
    fields: dict[str, Slot]  # float64[] field → where it is

    def one(self, stamp_ns: int, values: dict[str, Array]) -> bytes:
        """The message with this stamp (ignored without one) and these numbers (each its field's length)."""
        buf = bytearray(self.data)
        if self.stamp:
            sec, nanosec = divmod(stamp_ns, 1_000_000_000)
            _TIME.pack_into(buf, STAMP.start, sec, nanosec)
        for name, slot in self.fields.items():
            block = np.ascontiguousarray(values[name], dtype="<f8").tobytes()
            if len(block) != 8 * slot.count:
                raise ValueError(f"{name} has {len(block) // 8} values, the layout needs {slot.count}")
            buf[slot.offset : slot.stop] = block
        return bytes(buf)

    def many(self, stamps: Rows | NDArray[np.int64] | None, values: dict[str, Array]) -> Encoded:
        """N messages: a stamp per row (int64 ns, or a `stamp_column` shared by several topics) and (N, count)
        numbers per field."""
        columns = []
        n = -1
        if self.stamp:
            assert stamps is not None
            column = stamps if getattr(stamps, "dtype", None) == np.uint8 else stamp_column(stamps)  # type: ignore[arg-type]
            columns.append((STAMP.start, column))
            n = column.shape[0]
        for name, slot in self.fields.items():
            v = np.ascontiguousarray(values[name], dtype="<f8")
            v = v.reshape(v.shape[0], -1)
            n = v.shape[0] if n < 0 else n
            if v.shape != (n, slot.count):
                raise ValueError(f"{name} has shape {v.shape}, the layout needs {(n, slot.count)}")
            if slot.count:
                columns.append((slot.offset, v.view(np.uint8).reshape(n, 8 * slot.count)))
        return Encoded(self.data, tuple(columns), max(n, 0))


def jointstate_template(
    frame_id: str, names: Sequence[str], position: int = 0, velocity: int = 0, effort: int = 0
) -> MessageTemplate:
    """A JointState with these names and array lengths."""
    b = _Builder()
    b.buf += bytes(8)  # stamp
    b.string(frame_id)
    b.uint32(len(names))
    for name in names:
        b.string(name)
    slots = {"position": b.doubles(position), "velocity": b.doubles(velocity), "effort": b.doubles(effort)}
    return MessageTemplate(bytes(b.buf), True, {k: v for k, v in slots.items() if v.count})


def float64_multiarray_template(dims: Sequence[Dimension], count: int, data_offset: int = 0) -> MessageTemplate:
    """A Float64MultiArray with this layout and `count` numbers."""
    b = _Builder()
    b.uint32(len(dims))
    for d in dims:
        b.string(d.label)
        b.uint32(d.size)
        b.uint32(d.stride)
    b.uint32(data_offset)
    slot = b.doubles(count)
    return MessageTemplate(bytes(b.buf), False, {"data": slot} if count else {})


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


def jointstates(
    stamp_ns: NDArray[np.int64] | Rows,
    names: Sequence[str],
    *,
    position: Array | None = None,
    velocity: Array | None = None,
    effort: Array | None = None,
    frame_id: str = "",
) -> Encoded:
    """N JointStates with one frame_id and name list (an array given as None is empty in every message)."""
    arrays = {"position": position, "velocity": velocity, "effort": effort}
    counts = {k: 0 if a is None else int(np.shape(a)[1]) for k, a in arrays.items()}
    template = jointstate_template(frame_id, names, **counts)
    return template.many(stamp_ns, {k: a for k, a in arrays.items() if a is not None})


def float64_multiarrays(data: Array, dims: Sequence[Dimension] = (), data_offset: int = 0) -> Encoded:
    """N Float64MultiArrays, data row i in message i."""
    data = np.asarray(data, dtype=float)
    data = data.reshape(data.shape[0], -1)
    encoded = float64_multiarray_template(dims, data.shape[1], data_offset).many(None, {"data": data})
    return Encoded(encoded.template, encoded.columns, data.shape[0])
