"""The node's trajectory path: `joint_trajectory` (trajectory_msgs/JointTrajectory) in, the same trajectory out on
`~/joint_trajectory` with every point's effort filled in (robot_dynamics.feedforward.trajectory).

Trajectories come a few times a second at most, not at 1 kHz, so rclpy's message objects are used as they are;
the per-point numbers go through the pipeline's batch model call. A trajectory that cannot be annotated is not
published: a throttled warning says why, and /diagnostics counts it.
"""

from __future__ import annotations

import time
from typing import Any

from robot_dynamics.feedforward.checks import Reason, Rejection
from robot_dynamics.feedforward.outputs import JOINT_TRAJECTORY_OUTPUT, TRAJECTORY_INPUT_TOPIC
from robot_dynamics.feedforward.trajectory import annotate, points
from robot_dynamics.ros.messages import float_array


def trajectory_points(msg: Any) -> list[tuple[Any, Any, Any, Any]]:
    """Each point's (positions, velocities, accelerations, effort), as rclpy holds them (array('d'))."""
    return [(p.positions, p.velocities, p.accelerations, p.effort) for p in msg.points]


class TrajectoryAnnotator:
    """The subscription, the publisher and the counts. The node provides `pipeline`, `_qos_overridable` and a
    `Throttle` for the warnings."""

    def __init__(self, node: Any, throttle: Any) -> None:
        from trajectory_msgs.msg import JointTrajectory

        self._node = node
        self._throttle = throttle
        self.annotated = 0
        self.rejected = 0
        self.last_rejection: Rejection | None = None
        self._publisher = node._qos_overridable(node.create_publisher, JointTrajectory, JOINT_TRAJECTORY_OUTPUT.topic)
        self._subscription = node._qos_overridable(
            node.create_subscription, JointTrajectory, TRAJECTORY_INPUT_TOPIC, self.on_trajectory
        )

    def on_trajectory(self, msg: Any) -> None:
        pipeline = self._node.pipeline
        try:
            result = annotate(pipeline, points(msg.joint_names, trajectory_points(msg)))
        except Exception as exc:
            result = Rejection(Reason.INTERNAL_ERROR, f"{type(exc).__name__}: {exc}")
        if isinstance(result, Rejection):
            self._reject(result)
            return
        for point, effort in zip(msg.points, result.effort):
            point.effort = float_array(effort)
        self._publisher.publish(msg)
        self.annotated += 1

    def _reject(self, rejection: Rejection) -> None:
        self.rejected += 1
        self.last_rejection = rejection
        held = self._throttle.allow(f"trajectory {rejection.reason.value}", time.monotonic_ns())
        if held is not None:
            more = f" ({held} more for this reason since the last warning)" if held else ""
            self._node.get_logger().warn(f"rejected a joint_trajectory message: {rejection}{more}")

    def pairs(self) -> list[tuple[str, str]]:
        """The /diagnostics key/value pairs."""
        last = str(self.last_rejection) if self.last_rejection else ""
        return [
            ("trajectories annotated", str(self.annotated)),
            ("trajectories rejected", str(self.rejected)),
            ("last trajectory rejection", last),
        ]
