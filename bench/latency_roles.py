"""The processes of bench/node_latency.py besides the node: the input stream, the publisher, the receiver, the
listener of the terms and the bare relay (the baseline). node_latency.py starts each as `node_latency.py --role …`
and they run the functions here; the orchestration, the measurements and the report are in node_latency.py.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

NS = 1_000_000_000
PANDA_PARAMS = ROOT / "config" / "panda_node.yaml"
# Every term topic on: friction, a wrench and the mass matrix on top of the panda_node.yaml defaults.
NODE_OVERRIDES: dict[str, Any] = {
    "publish_mass_matrix": True,
    "friction.viscous": [0.1],
    "friction.coulomb": [0.2],
    "wrench.force": [1.0, 0.0, -2.0],
}


# ---------------------------------------------------------------------------------------------- the input stream
def trajectory_samples(count: int, rate: float) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    """The Panda's joint names and `count` samples of a smooth trajectory whose 7-tuples never repeat.

    SineTrajectory.default has commensurate frequencies (it repeats every 20 s), which would make two inputs
    indistinguishable by content: the √k detuning breaks that.
    """
    from robot_dynamics.trajectory import SineTrajectory

    base = SineTrajectory.default(7)
    traj = SineTrajectory(
        base.centre, 0.6 * base.amplitude, base.frequency + 0.013 * np.sqrt(np.arange(7.0)), base.phase
    )
    q, qd, qdd = traj.at(np.arange(count) / rate)
    return (
        [f"panda_joint{k}" for k in range(1, 8)],
        np.ascontiguousarray(q),
        np.ascontiguousarray(qd),
        np.ascontiguousarray(qdd),
    )


def node_parameters() -> dict[str, Any]:
    """The node's parameters: config/panda_node.yaml plus NODE_OVERRIDES, as {dotted name: value}."""
    from robot_dynamics.ros.params_file import read_params_file

    return read_params_file(PANDA_PARAMS, "/inverse_dynamics") | NODE_OVERRIDES


def expected_outputs(kind: str, count: int, rate: float) -> dict[bytes, int]:
    """bytes of effort_commands.data → input index, computed as the node (or the relay) will compute it."""
    names, q, qd, qdd = trajectory_samples(count, rate)
    if kind == "relay":
        return {q[k].tobytes(): k for k in range(count)}
    from robot_dynamics.cdr.decode import JointStateValues
    from robot_dynamics.feedforward.pipeline import FeedforwardPipeline
    from robot_dynamics.ros.config import configure
    from robot_dynamics.ros.model_file import load_configured_model

    config = configure(node_parameters())
    pipeline = FeedforwardPipeline(
        config.applied_to(load_configured_model(config)), config.joints or (), config.settings()
    )
    table = {}
    for k in range(count):
        ev = pipeline.evaluate_one(JointStateValues(k, "", tuple(names), q[k], qd[k], qdd[k]))
        table[ev.command.tobytes()] = k
    return table


def qos(reliability: str, depth: int) -> Any:
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    policy = ReliabilityPolicy.RELIABLE if reliability == "reliable" else ReliabilityPolicy.BEST_EFFORT
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=policy, durability=DurabilityPolicy.VOLATILE
    )


def init_rclpy() -> Any:
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    return rclpy


def stop_event() -> threading.Event:
    """SIGINT/SIGTERM → an event (the roles' loops check it)."""
    event = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: event.set())
    return event


# ---------------------------------------------------------------------------------------------- roles (subprocesses)
def role_publisher(args: argparse.Namespace) -> int:
    """Publish warmup + measured inputs at `rate`, stamped with the wall clock when published; save the stamps."""
    rclpy = init_rclpy()
    from rclpy.duration import Duration

    from robot_dynamics.ros.messages import joint_state_from_arrays

    stop = stop_event()
    count = args.count
    names, q, qd, qdd = trajectory_samples(count, args.rate)
    messages = [joint_state_from_arrays(names, q[k], qd[k], qdd[k]) for k in range(count)]
    node = rclpy.create_node("bench_publisher")
    pub = node.create_publisher(type(messages[0]), "joint_states", qos(args.reliability, args.depth))
    stamps = np.zeros(count, dtype=np.int64)
    print("ready", flush=True)
    period = 1.0 / args.rate
    start = time.monotonic()
    for k in range(count):
        if stop.is_set():
            break
        delay = start + k * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)  # late: publish at once (the rate holds on average, the schedule does not drift)
        now = time.time_ns()
        stamp = messages[k].header.stamp
        stamp.sec, stamp.nanosec = divmod(now, NS)
        stamps[k] = now
        pub.publish(messages[k])
    elapsed = time.monotonic() - start
    # The last inputs must reach the node before this participant goes (reliable: wait for the acknowledgements),
    # or the run would count a message lost that the node never had a chance to see.
    pub.wait_for_all_acked(Duration(seconds=2.0))
    np.save(args.output, stamps)
    print(f"done {elapsed:.3f}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def role_receiver(args: argparse.Namespace) -> int:
    """Record (input index, arrival) for every effort_commands message until SIGINT; save them."""
    table = expected_outputs(args.kind, args.count, args.rate)
    rclpy = init_rclpy()
    from std_msgs.msg import Float64MultiArray

    stop = stop_event()
    node = rclpy.create_node("bench_receiver")
    index = np.full(args.count * 2, -1, dtype=np.int64)
    arrival = np.zeros(args.count * 2, dtype=np.int64)
    n = [0, 0]  # received, unmatched

    def on_message(msg: Any) -> None:
        t = time.time_ns()
        k = table.get(msg.data.tobytes(), -1)
        i = n[0]
        if i < len(index):
            index[i], arrival[i] = k, t
        n[0] += 1
        n[1] += k < 0

    node.create_subscription(Float64MultiArray, "effort_commands", on_message, qos(args.reliability, args.depth))
    executor = make_receiver_executor(args.receiver_executor)
    executor.add_node(node)
    print(f"ready {len(table)} distinct expected outputs", flush=True)
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.05)
    m = min(n[0], len(index))
    np.savez(args.output, index=index[:m], arrival=arrival[:m], unmatched=n[1])
    print("saved", flush=True)
    return leave_cleanly(rclpy, node, executor)


def leave_cleanly(rclpy: Any, node: Any, executor: Any) -> int:
    """Destroy the node and shut down, with os._exit if the EventsExecutor's teardown hangs (as it can in these
    wheels; the results are out already). A participant that vanishes without saying so stays in its peers' tables
    until its lease ends (20 s), and was seen to slow the discovery of the processes that came after it."""
    watchdog = threading.Timer(3.0, lambda: os._exit(0))
    watchdog.daemon = True
    watchdog.start()
    executor.shutdown(timeout_sec=1.0)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def make_receiver_executor(kind: str) -> Any:
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor()


# What the listener subscribes to: every output of the node but effort_commands (which the receiver takes).
TERM_OUTPUTS = {
    "torques": "sensor_msgs/msg/JointState",
    "inertia": "sensor_msgs/msg/JointState",
    "coriolis": "sensor_msgs/msg/JointState",
    "gravity": "sensor_msgs/msg/JointState",
    "friction": "sensor_msgs/msg/JointState",
    "external": "sensor_msgs/msg/JointState",
    "mass_matrix": "std_msgs/msg/Float64MultiArray",
}


def role_listener(args: argparse.Namespace) -> int:
    """--listen-terms: take every term as bytes, counted per topic: the node's ~/terms (or the relay's copy of its
    input), or every per-term topic (as `ros2 bag record` does; idle in relay runs)."""
    rclpy = init_rclpy()
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    stop = stop_event()
    node = rclpy.create_node("bench_listener")
    counts = dict.fromkeys(TERM_OUTPUTS, 0)

    def counter(topic: str) -> Any:
        def on_message(_raw: bytes) -> None:
            counts[topic] += 1

        return on_message

    if args.listen == "terms":  # one topic: the node's ~/terms, or the relay's copy of its input
        counts = {"terms": 0}
        for topic in ("/inverse_dynamics/terms", "/relay/terms"):
            node.create_subscription(JointState, topic, counter("terms"), qos(args.reliability, args.depth), raw=True)
    for topic, kind in TERM_OUTPUTS.items() if args.listen == "topics" else ():
        msg_type = Float64MultiArray if kind.startswith("std_msgs") else JointState
        node.create_subscription(
            msg_type, f"/inverse_dynamics/{topic}", counter(topic), qos(args.reliability, args.depth), raw=True
        )
    executor = make_receiver_executor(args.receiver_executor)
    executor.add_node(node)
    print("ready", flush=True)
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.05)
    print("counts " + json.dumps(counts), flush=True)
    return leave_cleanly(rclpy, node, executor)


def role_relay(args: argparse.Namespace) -> int:
    """The baseline: copy each input's positions into a Float64MultiArray; the node's own executor and spin_once
    loop (or, with --relay-executor single_threaded, rclpy's default executor and spin(), for comparison)."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    rclpy.init()  # rclpy's own SIGINT/SIGTERM handling: the plain minimal node
    node = rclpy.create_node("relay")
    pub = node.create_publisher(Float64MultiArray, "effort_commands", qos(args.reliability, args.depth))
    copy = (
        node.create_publisher(JointState, "/relay/terms", qos(args.reliability, args.depth))
        if args.listen == "terms"
        else None
    )

    def relay(msg: JointState) -> None:
        out = Float64MultiArray()
        out.data = msg.position
        pub.publish(out)
        if copy is not None:  # the same second publish the node makes for a consumer of ~/terms
            copy.publish(msg)

    node.create_subscription(JointState, "joint_states", relay, qos(args.reliability, args.depth))
    try:
        if args.relay_executor == "events":
            executor = make_receiver_executor("events")
            executor.add_node(node)
            while rclpy.ok():
                executor.spin_once(timeout_sec=0.1)
        else:
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


ROLES = {"publisher": role_publisher, "receiver": role_receiver, "relay": role_relay, "listener": role_listener}
