"""`process` for a bag's trajectory_msgs/JointTrajectory topics: each message again with every point's effort
filled in, as the node publishes it on ~/joint_trajectory (robot_dynamics.feedforward.trajectory).

A bag's trajectory on topic T goes to <node>T: the node's own `~/joint_trajectory` for T = /joint_trajectory
(/inverse_dynamics/joint_trajectory), and a topic of its own for any other. Messages are decoded and encoded with
rosbags' Jazzy message definitions — no rclpy — and written at their input's log time; a trajectory that cannot
be annotated is counted by reason and not written, as the node does not publish it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from robot_dynamics.bags.bagfile import BagReader, BagWriter
from robot_dynamics.feedforward.checks import Reason, Rejection, Tally
from robot_dynamics.feedforward.outputs import JOINT_TRAJECTORY
from robot_dynamics.feedforward.pipeline import FeedforwardPipeline
from robot_dynamics.feedforward.trajectory import annotate, points
from robot_dynamics.text import one_line

READ_BATCH = 256


@dataclass
class TrajectoryReport:
    """What happened to the bag's trajectories, per input topic."""

    topics: dict[str, str] = field(default_factory=dict)  # input topic → output topic
    annotated: int = 0
    tally: Tally = field(default_factory=Tally)


def trajectory_connections(reader: BagReader, topics: Sequence[str] | None) -> list[Any]:
    """The connections of the named JointTrajectory topics (BagError if one is missing or of another type), or
    of every JointTrajectory topic of the bag when none are named."""
    if topics:
        return [c for topic in topics for c in reader.connections(topic, JOINT_TRAJECTORY)]
    return [c for c in reader.reader.connections if c.msgtype == JOINT_TRAJECTORY]


def output_topic(node: str, topic: str) -> str:
    """Where the trajectories of `topic` go: <node><topic>, the node's ~/joint_trajectory for /joint_trajectory."""
    return "/" + node.strip("/") + "/" + topic.strip("/")


class TrajectoryWriter:
    """Annotates a bag's trajectories into the output bag."""

    def __init__(self, writer: BagWriter, connections: Sequence[Any], node: str, qos: Any) -> None:
        from robot_dynamics.bags.bagfile import typestore

        self._types = typestore()
        self._writer = writer
        self.report = TrajectoryReport()
        self._out: dict[str, Any] = {}
        for c in connections:
            if c.topic not in self._out:
                name = output_topic(node, c.topic)
                self.report.topics[c.topic] = name
                self._out[c.topic] = writer.add_topic(name, JOINT_TRAJECTORY, qos=[qos(name)])

    def run(self, reader: BagReader, connections: Sequence[Any], pipeline: FeedforwardPipeline) -> None:
        for chunk in reader.batches(connections, READ_BATCH):
            for connection, log_ns, data in chunk:
                result = self.annotated(bytes(data), pipeline)
                if isinstance(result, Rejection):
                    self.report.tally.add(result)
                    continue
                self._writer.write(self._out[connection.topic], log_ns, result)
                self.report.annotated += 1

    def annotated(self, data: bytes, pipeline: FeedforwardPipeline) -> bytes | Rejection:
        """One serialized trajectory, annotated and serialized again; or why not."""
        try:
            msg = self._types.deserialize_cdr(data, JOINT_TRAJECTORY)
        except Exception as exc:
            return Rejection(
                Reason.UNDECODABLE, f"{len(data)} bytes that are not a {JOINT_TRAJECTORY} in CDR ({one_line(exc)})"
            )
        rows = [(p.positions, p.velocities, p.accelerations, p.effort) for p in msg.points]
        result = annotate(pipeline, points(list(msg.joint_names), rows))
        if isinstance(result, Rejection):
            return result
        filled = [replace(p, effort=np.ascontiguousarray(e)) for p, e in zip(msg.points, result.effort)]
        return bytes(self._types.serialize_cdr(replace(msg, points=filled), JOINT_TRAJECTORY))


def summary(report: TrajectoryReport) -> list[str]:
    """The lines `process` prints about trajectories."""
    if not report.topics:
        return []
    where = ", ".join(f"{a} → {b}" for a, b in report.topics.items())
    lines = [f"trajectories: {report.annotated} annotated ({where})"]
    if report.tally.total:
        lines.append(f"trajectories rejected {report.tally.total}: {report.tally.summary()}")
    return lines


__all__ = ["TrajectoryReport", "TrajectoryWriter", "output_topic", "summary", "trajectory_connections"]
