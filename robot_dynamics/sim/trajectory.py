"""Desired trajectories for the closed loop: the built-in smooth one (exact q̇, q̈), or JointStates from a bag.

Both give (q, q̇, q̈) at any time in [0, duration], in the model's joint order. A bag's JointStates follow the
node's `acceleration_source: message` convention (effort = q̈); their header stamps (or, when those are zero, the
times they were recorded) are the time axis, shifted to start at 0, and the loop samples them by linear
interpolation at its own rate. A bag without q̈ (empty effort) or q̇ gets them by differentiating what it has.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.errors import ModelError
from robot_dynamics.trajectory import SineTrajectory

Array = NDArray[np.float64]
NS = 1_000_000_000


@dataclass(frozen=True)
class Desired:
    """A desired trajectory: (q, q̇, q̈) at times t ∈ [0, duration]."""

    description: str
    duration: float
    sine: SineTrajectory | None = None
    t: Array | None = None  # sampled: times (N,) from 0, and q, q̇, q̈ (N, n)
    q: Array | None = None
    qd: Array | None = None
    qdd: Array | None = None

    def at(self, t: Array) -> tuple[Array, Array, Array]:
        """(q, q̇, q̈) at the times t (N,): (N, n) each."""
        t = np.asarray(t, dtype=float)
        if self.sine is not None:
            return self.sine.at(t)
        assert self.t is not None and self.q is not None and self.qd is not None and self.qdd is not None

        def interpolate(values: Array) -> Array:
            return np.column_stack([np.interp(t, self.t, values[:, k]) for k in range(values.shape[1])])

        return interpolate(self.q), interpolate(self.qd), interpolate(self.qdd)


def builtin(dof: int, duration: float) -> Desired:
    """The project's built-in smooth trajectory (a different slow sine on each joint)."""
    return Desired(f"the built-in smooth trajectory, {duration:g} s", duration, sine=SineTrajectory.default(dof))


def from_bag(
    path: str | Path, joint_names: Sequence[str], topic: str | None = None, duration: float | None = None
) -> Desired:
    """The JointStates of `topic` in a bag (the only sensor_msgs/JointState topic when not given)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    bag = Path(path)
    if not bag.exists():
        raise ModelError(f"no such bag: {bag}")
    times, rows = [], []
    try:
        with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            joint_topics = sorted({c.topic for c in reader.connections if c.msgtype == "sensor_msgs/msg/JointState"})
            if topic is None:
                if len(joint_topics) != 1:
                    raise ModelError(
                        f"choose the trajectory's topic with --trajectory-topic: the bag's JointState "
                        f"topics are {', '.join(joint_topics) or 'none'}",
                        source=str(bag),
                    )
                topic = joint_topics[0]
            if topic not in joint_topics:
                raise ModelError(
                    f"no JointState topic {topic}; the bag has {', '.join(joint_topics) or 'none'}", source=str(bag)
                )
            connections = [c for c in reader.connections if c.topic == topic]
            for connection, logged, raw in reader.messages(connections=connections):
                msg = reader.deserialize(raw, connection.msgtype)
                stamp = msg.header.stamp.sec * NS + msg.header.stamp.nanosec
                times.append(stamp if stamp else logged)
                rows.append(_by_name(msg, joint_names, str(bag)))
    except ModelError:
        raise
    except Exception as exc:  # rosbags raises its own types for every kind of broken bag
        from robot_dynamics.bags.bag_errors import explain

        raise ModelError(f"cannot read the bag: {explain(exc, bag)}", source=str(bag)) from None
    if len(rows) < 2:
        raise ModelError(
            f"{topic} has {len(rows)} JointState message(s): a trajectory needs at least 2", source=str(bag)
        )
    t = (np.array(times, dtype=np.int64) - times[0]) / NS
    if np.any(np.diff(t) <= 0):
        raise ModelError(f"{topic}'s stamps do not increase", source=str(bag))
    q = np.array([r[0] for r in rows])
    qd = np.array([r[1] for r in rows]) if all(r[1] is not None for r in rows) else np.gradient(q, t, axis=0)
    qdd = np.array([r[2] for r in rows]) if all(r[2] is not None for r in rows) else np.gradient(qd, t, axis=0)
    end = float(t[-1]) if duration is None else min(float(duration), float(t[-1]))
    return Desired(f"{topic} from {bag.name}, {end:g} s", end, t=t, q=q, qd=qd, qdd=qdd)


def _by_name(msg: object, joint_names: Sequence[str], source: str) -> tuple[Array, Array | None, Array | None]:
    names = list(msg.name)  # type: ignore[attr-defined]
    missing = [j for j in joint_names if j not in names]
    if missing:
        raise ModelError(f"a JointState has no {', '.join(missing)} (it names {', '.join(names)})", source=source)
    index = [names.index(j) for j in joint_names]

    def pick(values: object) -> Array | None:
        v = np.asarray(values, dtype=float)
        return v[index] if v.size == len(names) else None

    q = pick(msg.position)  # type: ignore[attr-defined]
    if q is None:
        raise ModelError("a JointState has no positions for its names", source=source)
    return q, pick(msg.velocity), pick(msg.effort)  # type: ignore[attr-defined]
