"""Desired trajectories for the closed loop: JointStates from a bag (effort = q̈), matched by name, interpolated."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robot_dynamics.errors import ModelError
from robot_dynamics.sim.trajectory import builtin, from_bag

JOINTS = ["joint1", "joint2"]
T0 = 1_700_000_000_000_000_000  # ns


def write_bag(path: Path, topics: dict[str, list[tuple[int, list[str], np.ndarray, np.ndarray, np.ndarray]]]) -> Path:
    """A rosbag2 written by rosbags itself: per topic, (stamp, names, position, velocity, effort) rows."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    JointState, Header, Time = (
        ts.types[k] for k in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header", "builtin_interfaces/msg/Time")
    )
    with Writer(path, version=9) as writer:
        for topic, rows in topics.items():
            connection = writer.add_connection(topic, "sensor_msgs/msg/JointState", typestore=ts)
            for stamp, names, q, qd, qdd in rows:
                sec, nanosec = divmod(stamp, 1_000_000_000)
                msg = JointState(
                    header=Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=""),
                    name=names,
                    position=np.asarray(q, float),
                    velocity=np.asarray(qd, float),
                    effort=np.asarray(qdd, float),
                )
                writer.write(connection, stamp, bytes(ts.serialize_cdr(msg, JointState.__msgtype__)))
    return path


def sampled(rate: float = 200.0, duration: float = 1.0, with_effort: bool = True):
    reference = builtin(2, duration)
    t = np.arange(0.0, duration + 1e-9, 1.0 / rate)
    q, qd, qdd = reference.at(t)
    rows = []
    for k, tk in enumerate(t):  # names shuffled, an extra joint: matched by name as the node does
        names = ["gripper", "joint2", "joint1"]
        rows.append(
            (
                T0 + int(round(tk * 1e9)),
                names,
                [0.0, q[k, 1], q[k, 0]],
                [0.0, qd[k, 1], qd[k, 0]],
                [0.0, qdd[k, 1], qdd[k, 0]] if with_effort else [],
            )
        )
    return reference, rows


def test_a_bags_joint_states_are_the_trajectory(tmp_path: Path) -> None:
    reference, rows = sampled()
    desired = from_bag(write_bag(tmp_path / "traj", {"/desired_joint_states": rows}), JOINTS)
    assert desired.duration == pytest.approx(1.0)
    t = np.linspace(0.0, 1.0, 777)
    for ours, theirs, tolerance in zip(desired.at(t), reference.at(t), (1e-4, 1e-3, 1e-2), strict=True):
        assert np.max(np.abs(ours - theirs)) < tolerance  # linear interpolation between 5 ms samples


def test_without_efforts_the_acceleration_is_differentiated(tmp_path: Path) -> None:
    reference, rows = sampled(with_effort=False)
    desired = from_bag(write_bag(tmp_path / "traj", {"/js": rows}), JOINTS, duration=0.5)
    assert desired.duration == 0.5
    t = np.linspace(0.05, 0.45, 50)
    assert np.max(np.abs(desired.at(t)[2] - reference.at(t)[2])) < 0.05


def test_bad_bags_are_one_model_error(tmp_path: Path) -> None:
    _, rows = sampled()
    two = write_bag(tmp_path / "two", {"/a": rows, "/b": rows})
    with pytest.raises(ModelError, match="choose the trajectory's topic with --trajectory-topic"):
        from_bag(two, JOINTS)
    with pytest.raises(ModelError, match="no JointState topic /c"):
        from_bag(two, JOINTS, topic="/c")
    assert from_bag(two, JOINTS, topic="/b").duration == pytest.approx(1.0)
    with pytest.raises(ModelError, match="a JointState has no joint3"):
        from_bag(two, ["joint1", "joint3"], topic="/a")
    one = write_bag(tmp_path / "one", {"/a": rows[:1]})
    with pytest.raises(ModelError, match="a trajectory needs at least 2"):
        from_bag(one, JOINTS)
    (tmp_path / "junk").mkdir()
    with pytest.raises(ModelError, match="cannot read the bag"):
        from_bag(tmp_path / "junk", JOINTS)
