"""The simulated robot's side of the wire: what it publishes (measured state, clock, desired state) and the
feedforward it takes, through its own rclpy context.

Topics, all under one namespace (default /robot_dynamics_sim, so a simulation never reaches a real robot's
/joint_states or controller):

| topic (default) | type | |
|---|---|---|
| `<ns>/joint_states` | sensor_msgs/JointState | out: measured q, q̇, effort = the applied τ, every step |
| `<ns>/clock` | rosgraph_msgs/Clock | out: sim time, every step (the node is remapped to it, with use_sim_time) |
| `<ns>/desired_joint_states` | sensor_msgs/JointState | out, to the node: q_d, q̇_d, effort = q̈_d |
| `<ns>/effort_controller/commands` | std_msgs/Float64MultiArray | in: τ_ff in `joints` order (free-running) |
| `<ns>/inverse_dynamics/torques` | sensor_msgs/JointState | in: the same τ_ff, stamped (lockstep matches by stamp) |
| `<ns>/inverse_dynamics/gravity` | sensor_msgs/JointState | in: C(q_d) alone, stamped (the gravity-only case) |
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from robot_dynamics.sim.controller import Feedforward
from robot_dynamics.sim.signals import raise_if_stopped

NS = 1_000_000_000
SOURCES = ("torques", "gravity", "commands")  # what the simulated controller can take its feedforward from


@dataclass(frozen=True)
class Topics:
    """Topic names; relative ones resolve under `namespace`."""

    namespace: str = "/robot_dynamics_sim"
    joint_states: str = "joint_states"
    clock: str = "clock"
    desired: str = "desired_joint_states"
    commands: str = "effort_controller/commands"
    node_name: str = "inverse_dynamics"

    def resolve(self, name: str) -> str:
        return name if name.startswith("/") else f"{self.namespace.rstrip('/')}/{name}"

    def source(self, kind: str) -> str:
        """The topic a feedforward source arrives on."""
        if kind == "commands":
            return self.resolve(self.commands)
        return self.resolve(f"{self.node_name}/{kind}")

    def node_arguments(self) -> list[str]:
        """The node's --ros-args that wire it to these topics and to the sim clock."""
        return [
            "-r",
            f"__ns:={self.namespace}",
            "-r",
            f"__node:={self.node_name}",
            "-r",
            f"joint_states:={self.resolve(self.desired)}",
            "-r",
            f"effort_commands:={self.resolve(self.commands)}",
            "-r",
            f"/clock:={self.resolve(self.clock)}",
            "-p",
            "use_sim_time:=true",
        ]


class Bridge:
    """One rclpy node (in a context of its own) for the simulated robot and its trajectory source."""

    def __init__(self, topics: Topics, joint_names: Sequence[str], depth: int = 10) -> None:
        import rclpy
        from rclpy.experimental import EventsExecutor
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState

        from robot_dynamics.ros.context import own_context

        self.topics = topics
        self.joint_names = list(joint_names)
        self.context = own_context()
        self.node = rclpy.create_node("mujoco_sim", namespace=topics.namespace, context=self.context)
        # EventsExecutor: the cheaper one, driven by spin_once (its spin() does not dispatch in these wheels)
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._JointState, self._Clock = JointState, Clock
        self.measured = self.node.create_publisher(JointState, topics.resolve(topics.joint_states), depth)
        self.clock = self.node.create_publisher(Clock, topics.resolve(topics.clock), depth)
        self.desired = self.node.create_publisher(JointState, topics.resolve(topics.desired), depth)
        self._subscription: Any = None
        self._index: dict[tuple[str, ...], list[int] | None] = {}

    # ------------------------------------------------------------------ feedforward in
    def listen(self, kind: str | None, feed: Feedforward | None) -> str:
        """Take the feedforward from `kind` (one of SOURCES) into `feed` (None: from nothing); the topic."""
        if self._subscription is not None:
            self.node.destroy_subscription(self._subscription)  # unmatched, the node stops building that topic
            self._subscription = None
        if kind is None or feed is None:
            return ""
        topic = self.topics.source(kind)
        if kind == "commands":
            from std_msgs.msg import Float64MultiArray

            self._subscription = self.node.create_subscription(
                Float64MultiArray, topic, lambda m: feed.receive(np.asarray(m.data)), 10
            )
        else:
            self._subscription = self.node.create_subscription(
                self._JointState, topic, lambda m: self._on_joint_state(m, feed), 10
            )
        return topic

    def _on_joint_state(self, msg: Any, feed: Feedforward) -> None:
        names = tuple(msg.name)
        index = self._index.get(names, ...)
        if index is ...:
            index = self._index[names] = (
                [names.index(j) for j in self.joint_names] if set(self.joint_names) <= set(names) else None
            )
        effort = np.asarray(msg.effort)
        if index is None or effort.size != len(names):
            feed.receive(np.zeros(0))  # counted as unmatched
            return
        feed.receive(effort[index], msg.header.stamp.sec * NS + msg.header.stamp.nanosec)

    def matched(self) -> bool:
        """Whether the feedforward source, if any, has a publisher (the node is up and discovered)."""
        return self._subscription is None or self._subscription.get_publisher_count() > 0

    # ------------------------------------------------------------------ out
    def _joint_state(self, stamp: int, position: np.ndarray, velocity: np.ndarray, effort: np.ndarray) -> Any:
        msg = self._JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, NS)
        msg.name = self.joint_names
        msg.position, msg.velocity, msg.effort = position.tolist(), velocity.tolist(), effort.tolist()
        return msg

    def publish_desired(self, stamp: int, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> None:
        self.desired.publish(self._joint_state(stamp, q, qd, qdd))  # effort = q̈: acceleration_source message

    def publish_measured(self, stamp: int, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> None:
        clock = self._Clock()
        clock.clock.sec, clock.clock.nanosec = divmod(stamp, NS)
        self.clock.publish(clock)
        self.measured.publish(self._joint_state(stamp, q, qd, tau))

    # ------------------------------------------------------------------ spinning
    def spin_once(self, timeout: float) -> None:
        self.executor.spin_once(timeout_sec=max(0.0, timeout))
        raise_if_stopped()

    def spin_until(self, done: Callable[[], bool], timeout: float, slice_s: float = 0.01) -> bool:
        """Spin until done() or `timeout` s have passed; whether done() became true."""
        end = time.monotonic() + timeout
        while not done():
            left = end - time.monotonic()
            if left <= 0:
                return False
            self.executor.spin_once(timeout_sec=min(slice_s, left))
            raise_if_stopped()
        return True

    def close(self) -> None:
        import rclpy

        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
