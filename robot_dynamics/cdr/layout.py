"""The layout of a serialized JointState: where its stamp, names and arrays are, parsed with every bound checked."""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

U32 = struct.Struct("<I")

ENCAPSULATION_SIZE = 4
CDR_LE = b"\x00\x01"  # representation identifier of little-endian plain CDR (what this package writes)
CDR_BE = b"\x00\x00"  # big-endian plain CDR: read too, as any DDS reader must
BYTE_ORDER = {CDR_LE: "<", CDR_BE: ">"}
STAMP = slice(4, 12)  # header.stamp: int32 sec, uint32 nanosec


class CdrError(ValueError):
    """Bytes that are not the expected message in plain CDR; the message says what is wrong."""


@dataclass(frozen=True)
class Dimension:
    """std_msgs/MultiArrayDimension."""

    label: str
    size: int
    stride: int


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
    order: str  # struct/numpy byte order: '<' or '>'
    fixed: tuple[tuple[int, int], ...] = field(repr=False)

    @property
    def end(self) -> int:
        """Where the last field ends; bytes after it are a tail that Fast DDS may add."""
        return max(self.effort.stop, self.effort.count_at + 4)


class Cursor:
    """Reads CDR fields from `raw`, checking every bound; positions are absolute, alignment is CDR-relative."""

    def __init__(self, raw: bytes | memoryview, pos: int = ENCAPSULATION_SIZE, order: str = "<") -> None:
        self.raw = raw
        self.pos = pos
        self._u32 = U32 if order == "<" else struct.Struct(">I")

    def align(self, size: int) -> None:
        origin = self.pos - ENCAPSULATION_SIZE
        self.pos = ENCAPSULATION_SIZE + ((origin + size - 1) & -size)

    def need(self, size: int, what: str) -> None:
        if self.pos + size > len(self.raw):
            raise CdrError(f"truncated: {what} at byte {self.pos} needs {size} bytes, the message has {len(self.raw)}")

    def uint32(self, what: str) -> int:
        self.align(4)
        self.need(4, what)
        (value,) = self._u32.unpack_from(self.raw, self.pos)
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
        # An inner NUL ends the string and bytes that are not UTF-8 become U+FFFD, as rclpy reads them.
        return data[:-1].split(b"\0", 1)[0].decode("utf-8", errors="replace")

    def count(self, what: str, item_size: int) -> int:
        n = self.uint32(f"{what} count")
        # Checked before anything is allocated: a corrupt count must not ask for gigabytes.
        if n * item_size > len(self.raw) - self.pos:
            raise CdrError(
                f"truncated: {what} claims {n} elements, the message has {len(self.raw) - self.pos} bytes left"
            )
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


def check_encapsulation(raw: bytes | memoryview) -> str:
    """The byte order of plain CDR ('<' or '>'); CdrError for anything else (XCDR2, parameter lists, garbage)."""
    if len(raw) < ENCAPSULATION_SIZE + 8:
        raise CdrError(f"truncated: {len(raw)} bytes is shorter than the encapsulation header and a stamp")
    order = BYTE_ORDER.get(bytes(raw[:2]))
    if order is None:
        raise CdrError(f"encapsulation {bytes(raw[:2]).hex()} is not plain CDR (0000 or 0001, as ROS 2 Jazzy writes)")
    return order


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
    order = check_encapsulation(raw)
    cur = Cursor(raw, STAMP.stop, order)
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
    return JointStateLayout(len(raw), frame_id, tuple(names), *slots, order, fixed=_merged(fixed))
