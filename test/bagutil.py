"""Helpers for the bag tests: input bags written with rosbags (its own serializer, not ours), reading bags back.

Test inputs never go through robot_dynamics' own CDR encoder, so that a mistake there cannot hide in both the
input and the expected output.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
TWO_LINK = ROOT / "config" / "two_link_arm.yaml"
TWO_LINK_JOINTS = ["joint1", "joint2"]
PANDA_JOINTS = [f"panda_joint{k}" for k in range(1, 8)]


def panda_urdf() -> Path:
    for site in sys.path:
        path = (
            Path(site)
            / "cmeel.prefix"
            / "share"
            / "example-robot-data"
            / "robots"
            / "panda_description"
            / "urdf"
            / "panda.urdf"
        )
        if path.is_file():
            return path
    raise FileNotFoundError("panda.urdf of the example-robot-data wheel")


def typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


@dataclass
class State:
    """One JointState to write: names and arrays as the message has them."""

    stamp_ns: int
    names: Sequence[str]
    position: Sequence[float]
    velocity: Sequence[float]
    effort: Sequence[float] = ()
    frame_id: str = ""
    log_ns: int | None = None  # default: the stamp
    raw: bytes | None = None  # write these bytes instead (a corrupt message)


def jointstate_cdr(ts: Any, s: State) -> bytes:
    JS = ts.types["sensor_msgs/msg/JointState"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    sec, nanosec = divmod(int(s.stamp_ns), 1_000_000_000)
    msg = JS(
        header=Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=s.frame_id),
        name=list(s.names),
        position=np.asarray(s.position, dtype=float),
        velocity=np.asarray(s.velocity, dtype=float),
        effort=np.asarray(s.effort, dtype=float),
    )
    return bytes(ts.serialize_cdr(msg, JS.__msgtype__))


def big_endian(data: bytes, msgtype: str = "sensor_msgs/msg/JointState") -> bytes:
    """The same message as big-endian CDR (rclpy and robot_dynamics' reader both read it)."""
    ts = typestore()
    return bytes(ts.serialize_cdr(ts.deserialize_cdr(data, msgtype), msgtype, little_endian=False))


def write_bag(
    path: Path,
    states: Sequence[State],
    storage: str = "mcap",
    topic: str = "/joint_states",
    other_topics: dict[str, str] | None = None,
) -> Path:
    """A rosbag2 (version 9) with the states on `topic`, written by rosbags; other_topics: name → type (no
    messages)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = typestore()
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        connection = writer.add_connection(topic, "sensor_msgs/msg/JointState", typestore=ts)
        for name, msgtype in (other_topics or {}).items():
            writer.add_connection(name, msgtype, typestore=ts)
        for s in states:
            data = s.raw if s.raw is not None else jointstate_cdr(ts, s)
            writer.write(connection, int(s.stamp_ns if s.log_ns is None else s.log_ns), data)
    return path


def trajectory_states(
    names: Sequence[str], n: int, rate_hz: float = 100.0, t0_ns: int = 1_700_000_000_000_000_000, seed: int = 0
) -> list[State]:
    """A smooth trajectory (effort = q̈) with a little noise, so every term is non-trivial."""
    from robot_dynamics.trajectory import SineTrajectory

    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate_hz
    q, qd, qdd = SineTrajectory.default(len(names)).at(t)
    q = q + 1e-3 * rng.standard_normal(q.shape)
    return [State(t0_ns + int(round(t[i] * 1e9)), names, q[i], qd[i], qdd[i]) for i in range(n)]


def read_topic(path: Path, topic: str) -> list[tuple[int, bytes]]:
    """(log time, raw CDR) of a topic, read with rosbags."""
    from rosbags.rosbag2 import Reader

    with Reader(path) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        return [(t, bytes(d)) for _, t, d in reader.messages(connections=connections)]


def topics_of(path: Path) -> dict[str, tuple[str, int]]:
    from rosbags.rosbag2 import Reader

    with Reader(path) as reader:
        return {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}


def rclpy_messages(path: Path, topic: str, msg_type: Any) -> list[tuple[int, Any]]:
    """(log time, rclpy message) of a topic: rclpy's own deserializer, as a node would see the bytes."""
    from rclpy.serialization import deserialize_message

    return [(t, deserialize_message(d, msg_type)) for t, d in read_topic(path, topic)]


def cli(*args: str, env: dict[str, str] | None = None, timeout: float = 300.0) -> subprocess.CompletedProcess[str]:
    """`robot-dynamics ARGS` in a subprocess (this interpreter), capturing its output."""
    return subprocess.run(
        [sys.executable, "-m", "robot_dynamics", *args],
        capture_output=True,
        text=True,
        env=dict(os.environ if env is None else env),
        cwd=ROOT,
        timeout=timeout,
    )


def cli_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "robot_dynamics", *args]


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) from a PNG's IHDR; fails unless the file starts as a PNG must."""
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG signature"
    assert data[12:16] == b"IHDR", "the first chunk is not IHDR"
    assert data[-12:-8] == b"\x00\x00\x00\x00" and data[-8:-4] == b"IEND", "no IEND chunk at the end"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
