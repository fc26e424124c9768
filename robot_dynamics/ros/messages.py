"""rclpy message adapters: message classes for the output table, rclpy's deserializer as arrays (the reference for
the node's CDR reader), and JointState ↔ arrays for the tools and tests that publish states or read outputs back."""

from __future__ import annotations

import array
import re
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header
from trajectory_msgs.msg import JointTrajectory

from robot_dynamics.cdr import CdrError
from robot_dynamics.cdr.decode import JointStateValues
from robot_dynamics.feedforward.checks import NS, quoted
from robot_dynamics.feedforward.outputs import FLOAT64_MULTI_ARRAY, JOINT_STATE, JOINT_TRAJECTORY

Vector = NDArray[np.float64]
MESSAGE_CLASSES = {JOINT_STATE: JointState, FLOAT64_MULTI_ARRAY: Float64MultiArray, JOINT_TRAJECTORY: JointTrajectory}


def deserialized_values(raw: bytes) -> JointStateValues:
    """A serialized JointState through rclpy's own deserializer, as arrays (the reference the node's CDR reader is
    tested and benchmarked against); CdrError if rclpy cannot read it."""
    from rclpy.serialization import deserialize_message

    try:
        msg = deserialize_message(raw, JointState)
    except Exception as exc:
        raise CdrError(rcl_message(str(exc)) or type(exc).__name__) from None
    stamp = msg.header.stamp
    return JointStateValues(
        int(stamp.sec) * NS + int(stamp.nanosec),
        str(msg.header.frame_id),
        tuple(msg.name),
        _floats(msg.position),
        _floats(msg.velocity),
        _floats(msg.effort),
    )


def _floats(values: Any) -> Vector:
    """A float64 view of an rclpy array('d') (no copy)."""
    if isinstance(values, array.array) and values.typecode == "d":
        return np.frombuffer(values, dtype=np.float64) if len(values) else np.zeros(0)
    return np.asarray(values, dtype=np.float64)


def rcl_message(text: str) -> str:
    """rcl's error text in one line, without its ', at src/file.c:123' trail of C and C++ source locations."""
    return re.sub(r",? at \S+\.(?:c|cc|cpp):\d+", "", " ".join(text.split()))


def float_array(values: Vector) -> array.array:
    """numpy → array('d'): rclpy's fast path for float64[] fields (a list is checked element by element)."""
    return array.array("d", np.ascontiguousarray(values, dtype=np.float64).tobytes())


def joint_state_from_arrays(
    names: Sequence[str],
    position: Sequence[float] | Vector,
    velocity: Sequence[float] | Vector,
    effort: Sequence[float] | Vector = (),
    stamp_ns: int = 0,
    frame_id: str = "",
) -> JointState:
    """A sensor_msgs/JointState, e.g. a desired state with effort = q̈ (acceleration_source 'message')."""
    from builtin_interfaces.msg import Time

    msg = JointState()
    sec, nanosec = divmod(int(stamp_ns), NS)
    msg.header = Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=frame_id)
    msg.name = list(names)
    msg.position = float_array(np.asarray(position, dtype=float))
    msg.velocity = float_array(np.asarray(velocity, dtype=float))
    msg.effort = float_array(np.asarray(effort, dtype=float))
    return msg


def joint_state_arrays(msg: Any, names: Sequence[str]) -> tuple[Vector, Vector, Vector]:
    """(position, velocity, effort) of the named joints, in that order; empty fields give empty arrays.

    Raises ValueError naming a missing joint or a wrong-length field: for reading outputs back (tests, bag tools).
    """
    where = {name: i for i, name in enumerate(msg.name)}
    missing = [n for n in names if n not in where]
    if missing:
        raise ValueError(f"joint(s) {quoted(missing)} not in the message")
    idx = np.array([where[n] for n in names], dtype=np.intp)
    out = []
    for field_name in ("position", "velocity", "effort"):
        values = np.asarray(getattr(msg, field_name), dtype=float)
        if len(values) == 0:
            out.append(np.zeros(0))
        elif len(values) != len(msg.name):
            raise ValueError(f"{field_name} has {len(values)} values for {len(msg.name)} names")
        else:
            out.append(values[idx])
    return out[0], out[1], out[2]
