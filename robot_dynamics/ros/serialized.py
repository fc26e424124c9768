"""The node's output messages as serialized bytes, from templates that rclpy itself serialized once.

Why: at 1 kHz with every term topic on, the node publishes eight messages per input. Handing rclpy a message
object costs ~10-16 µs a publish here (its fields are converted to C one by one); handing it bytes costs ~3 µs
(`Publisher.publish(bytes)` → publish_raw). Every output message of one topic has the same layout — the same
names, frame_id and array lengths — so its bytes differ only where the stamp and the numbers are.

How: `Template.of` serializes a message whose stamp and float64 arrays hold sentinel values with rclpy's own
`serialize_message`, and finds the sentinels' byte offsets. `Template.fill` copies the bytes and writes the new
stamp and numbers there. No CDR encoder of our own, so no encoding rule to get wrong: whatever rclpy's serializer
writes (alignment, padding, encapsulation) is what goes out. A template is made once per topic and frame_id.
test_ros_conversions checks that the bytes deserialize to exactly the messages OutputBuilder builds.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from robot_dynamics.ros.conversions import (
    EFFORT_COMMANDS_TOPIC,
    MASS_MATRIX_TOPIC,
    TERM_TOPICS,
    TORQUES_TOPIC,
    Evaluation,
    mass_matrix_message,
)

_NS = 1_000_000_000
_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time: int32 sec, uint32 nanosec (little-endian CDR)
_SENTINEL_SEC, _SENTINEL_NANOSEC = 0x1357_2468, 0x2468_ACE0


@dataclass(frozen=True)
class Template:
    """A serialized message and where its stamp and float64 arrays sit in it."""

    data: bytes
    stamp_offset: int | None
    blocks: dict[str, tuple[int, int]]  # field → (byte offset, number of float64)

    @classmethod
    def of(cls, msg: object, arrays: dict[str, int], stamped: bool) -> Template:
        """Serialize `msg` with sentinels in its stamp (if `stamped`) and in each float64[] field of `arrays`
        (field name → length), and record where they landed. `msg` is changed (its sentinels stay)."""
        rng = np.random.default_rng(0x5EED)
        sentinels = {}
        for name, count in arrays.items():
            values = rng.uniform(1.0, 2.0, count) * 1e-300  # tiny, random: their bytes occur nowhere else
            setattr(msg, name, values.tolist())
            sentinels[name] = values.astype("<f8").tobytes()
        if stamped:
            stamp = msg.header.stamp  # type: ignore[attr-defined]
            stamp.sec, stamp.nanosec = _SENTINEL_SEC, _SENTINEL_NANOSEC
        data = bytes(serialize_message(msg))
        blocks = {name: (_find_once(data, pattern, name), arrays[name]) for name, pattern in sentinels.items()}
        offset = _find_once(data, _STAMP.pack(_SENTINEL_SEC, _SENTINEL_NANOSEC), "stamp") if stamped else None
        return cls(data, offset, blocks)

    def fill(self, stamp_ns: int | None, arrays: dict[str, NDArray[np.float64]]) -> bytes:
        """The template's bytes with this stamp and these numbers (each array exactly its field's length)."""
        buf = bytearray(self.data)
        if self.stamp_offset is not None and stamp_ns is not None:
            _STAMP.pack_into(buf, self.stamp_offset, *divmod(stamp_ns, _NS))
        for name, values in arrays.items():
            offset, count = self.blocks[name]
            block = np.ascontiguousarray(values, dtype="<f8").tobytes()
            if len(block) != 8 * count:
                raise ValueError(f"{name}: {len(block) // 8} values for a field of {count}")
            buf[offset : offset + 8 * count] = block
        return bytes(buf)


def _find_once(data: bytes, pattern: bytes, what: str) -> int:
    at = data.find(pattern)
    if at < 0 or data.find(pattern, at + 1) >= 0:
        raise RuntimeError(f"cannot locate {what} in the serialized template")  # would be a bug, not bad input
    return at


class SerializedOutputs:
    """Evaluation → {topic: bytes} for every output the node publishes, as OutputBuilder's messages serialized."""

    def __init__(self, joint_names: Sequence[str]) -> None:
        self.joint_names = list(joint_names)
        self._templates: dict[tuple[str, str], Template] = {}

    _MAX_TEMPLATES = 64  # a publisher whose frame_id changes every message must not grow this without bound

    def _joint_state(self, topic: str, frame_id: str, with_state: bool) -> Template:
        key = (topic, frame_id)
        t = self._templates.get(key)
        if t is None:
            if len(self._templates) >= self._MAX_TEMPLATES:
                self._templates.clear()
            msg = JointState()
            msg.name = self.joint_names
            msg.header.frame_id = frame_id
            n = len(self.joint_names)
            fields = {"position": n, "velocity": n, "effort": n} if with_state else {"effort": n}
            t = self._templates[key] = Template.of(msg, fields, stamped=True)
        return t

    def _array(self, topic: str, count: int) -> Template:
        key = (topic, "")
        t = self._templates.get(key)
        if t is None:
            if topic == MASS_MATRIX_TOPIC:
                n = int(round(count**0.5))
                msg = mass_matrix_message(np.zeros((n, n)))
            else:
                msg = Float64MultiArray()
            t = self._templates[key] = Template.of(msg, {"data": count}, stamped=False)
        return t

    def effort_commands(self, ev: Evaluation) -> bytes:
        return self._array(EFFORT_COMMANDS_TOPIC, len(ev.command)).fill(None, {"data": ev.command})

    def torques(self, ev: Evaluation) -> bytes:
        t = self._joint_state(TORQUES_TOPIC, ev.frame_id, with_state=True)
        return t.fill(ev.stamp_ns, {"position": ev.position, "velocity": ev.velocity, "effort": ev.command})

    def term(self, ev: Evaluation, name: str) -> bytes:
        return self._joint_state(TERM_TOPICS[name], ev.frame_id, with_state=False).fill(ev.stamp_ns, {"effort": getattr(ev.terms, name)})

    def mass_matrix(self, D: NDArray[np.float64]) -> bytes:
        return self._array(MASS_MATRIX_TOPIC, D.size).fill(None, {"data": D.reshape(-1)})

    def build(self, ev: Evaluation, mass_matrix: NDArray[np.float64] | None = None) -> dict[str, bytes]:
        """Every output of one evaluation: topic (as the node names it) → serialized message."""
        out = {EFFORT_COMMANDS_TOPIC: self.effort_commands(ev), TORQUES_TOPIC: self.torques(ev)}
        out.update({TERM_TOPICS[name]: self.term(ev, name) for name in ev.published_terms})
        if mass_matrix is not None:
            out[MASS_MATRIX_TOPIC] = self.mass_matrix(mass_matrix)
        return out
