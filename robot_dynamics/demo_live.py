"""The live demo over DDS: the node started as its own process under /robot_dynamics_demo (`run_live`), and the
demo's own rclpy client (`DemoClient`), which publishes the built-in trajectory, collects what the node publishes,
shows it live, checks τ against the core in this process and writes the plot.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from robot_dynamics.demo_table import LiveTable

if TYPE_CHECKING:
    from robot_dynamics.model import RobotModel

NAMESPACE = "/robot_dynamics_demo"
NODE = f"{NAMESPACE}/inverse_dynamics"
DEFAULT_PARAMS = Path(__file__).resolve().parent / "config" / "two_link_arm_node.yaml"
CONNECT_TIMEOUT = 30.0  # s: node start + DDS discovery, on a loaded machine
DRAIN_TIMEOUT = 2.0  # s: waiting for the last outputs after the last input
NS = 1_000_000_000
TERMS = ("inertia", "coriolis", "gravity", "friction", "external")
# The demo is a finite stream that must arrive whole: on a loaded machine a stalled process would overflow the node's
# keep-last-10 queues, so the demo makes its input and the outputs it reads (publisher side) hold the whole run.
DEMO_TOPICS = (
    f"{NAMESPACE}/joint_states.subscription",
    f"{NAMESPACE}/effort_commands.publisher",
    f"{NODE}/torques.publisher",
    *(f"{NODE}/{name}.publisher" for name in TERMS),
)


def queue_depth(args: argparse.Namespace) -> int:
    """Every message of the run, plus the start-up handshakes."""
    return int(args.duration * args.rate) + 100


def run_live(args: argparse.Namespace, model: RobotModel) -> int:
    """Start the node, feed it the trajectory over DDS, show and plot what it publishes, stop it."""
    from robot_dynamics.ros.processes import local_ros, node_process

    ros_args = ["--params-file", str(DEFAULT_PARAMS), "-r", f"__ns:={NAMESPACE}"]
    depth = queue_depth(args)
    overrides = [a for topic in DEMO_TOPICS for a in ("-p", f"qos_overrides.{topic}.depth:={depth}")]
    if args.model is not None:
        ros_args += ["-p", f"model_file:={Path(args.model).resolve()}"]
        ros_args += ["-p", f"base_link:={args.base_link}"] if args.base_link else []
        ros_args += ["-p", f"tip_link:={args.tip_link}"] if args.tip_link else []
    with local_ros(args.domain_id, "robot_dynamics_demo_") as ros:
        node = node_process(ros_args + overrides, ros.env, ros.log_dir / "demo_inverse_dynamics_node.log")
        print(f"robot-dynamics demo: {model.describe()}")
        shown = node.args[: len(node.args) - len(overrides)]
        print(f"  starting {' '.join(Path(a).name if i == 0 else a for i, a in enumerate(shown))}")
        print(f"    + qos_overrides: depth {depth} on its input and the outputs shown here (the whole run fits)")
        print(f"  ROS_DOMAIN_ID={ros.domain_id}, discovery on this machine only; topics under {NAMESPACE}/")
        client = None
        try:
            node.start()
            client = DemoClient(model.joint_names, depth)
            return client.run(node, model, args)
        finally:
            if client is not None:
                client.close()
            code = node.stop()
            if code not in (0, None):
                print(f"  the node exited with {code}; its log: {node.log_path}", file=sys.stderr)


@dataclass
class Received:
    """What came back from the node, by input stamp (effort_commands has no stamp: kept in arrival order)."""

    torques: dict[int, Any] = field(default_factory=dict)
    terms: dict[str, dict[int, Any]] = field(default_factory=lambda: {name: {} for name in TERMS})
    effort_commands: list[list[float]] = field(default_factory=list)
    diagnostics: Any | None = None  # the node's latest /diagnostics
    busy_diagnostics: deque[Any] = field(default_factory=lambda: deque(maxlen=3))  # the last 3 with inputs

    def steady_diagnostics(self) -> Any | None:
        """A period with inputs from start to end, to show the rate and timings of: not the first one with inputs
        nor the last (each holds only part of a second of them), when there are three."""
        busy = self.busy_diagnostics
        return busy[-2] if len(busy) >= 3 else busy[-1] if busy else self.diagnostics

    def complete(self, stamp: int) -> bool:
        return stamp in self.torques and all(stamp in self.terms[name] for name in ("inertia", "coriolis", "gravity"))


class DemoClient:
    """The demo's own rclpy node (in its own context): publishes the trajectory, collects the node's outputs."""

    def __init__(self, joints: list[str], depth: int) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from robot_dynamics.ros.context import own_context
        from robot_dynamics.ros.running import make_executor

        self.joints = joints
        self.context = own_context()
        self.node = rclpy.create_node("demo_client", namespace=NAMESPACE, context=self.context)
        # The node's own executor choice (EventsExecutor, spin_once only): five outputs per input are many callbacks.
        self.executor = make_executor("events", self.context)
        self.executor.add_node(self.node)
        self.received = Received()
        self.handshakes = 0  # copies of the first sample sent until the node answered one (counted by the node too)
        r = self.received
        reliable = depth  # reliable and volatile, like the node's defaults; deep enough for the whole run
        self.publisher = self.node.create_publisher(JointState, f"{NAMESPACE}/joint_states", reliable)
        self.subscriptions = {
            "effort_commands": self.node.create_subscription(
                Float64MultiArray,
                f"{NAMESPACE}/effort_commands",
                lambda m: r.effort_commands.append(list(m.data)),
                reliable,
            ),
            "torques": self.node.create_subscription(
                JointState, f"{NODE}/torques", lambda m: r.torques.__setitem__(_stamp(m), m), reliable
            ),
        }
        for name in TERMS:
            self.subscriptions[name] = self.node.create_subscription(
                JointState, f"{NODE}/{name}", _store(r.terms[name]), reliable
            )
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)

    def _on_diagnostics(self, msg: Any) -> None:
        if msg.status and msg.status[0].name == f"{NODE}: inverse dynamics":
            self.received.diagnostics = msg
            values = {kv.key: kv.value for kv in msg.status[0].values}
            if values.get("compute time p50 (us)", "n/a") != "n/a":
                self.received.busy_diagnostics.append(msg)

    def close(self) -> None:
        import rclpy

        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def spin_until(self, done: Callable[[], bool], timeout: float, node: Any, what: str) -> None:
        end = time.monotonic() + timeout
        while not done():
            if not node.running():
                raise RuntimeError(f"the node exited while {what}:\n{node.output()[-2000:]}")
            if time.monotonic() > end:
                raise RuntimeError(
                    f"no answer from the node after {timeout:g} s while {what}; its log: {node.log_path}"
                )
            self.executor.spin_once(timeout_sec=0.01)

    def connect(self, node: Any, first: Any) -> None:
        """Wait for both directions of DDS matching, then for the node to answer one real message."""
        self.spin_until(
            lambda: (
                self.publisher.get_subscription_count() > 0
                and all(
                    self.subscriptions[k].get_publisher_count() > 0
                    for k in ("effort_commands", "torques", "inertia", "coriolis", "gravity")
                )
            ),
            CONNECT_TIMEOUT,
            node,
            "waiting for the node's topics",
        )
        # A message sent in the instant between the two sides' matching is lost (ROS 2 volatile semantics): retry.
        stamp = _stamp(first)
        end = time.monotonic() + CONNECT_TIMEOUT
        while not self.received.complete(stamp):
            self.publisher.publish(first)
            self.handshakes += 1
            try:
                self.spin_until(lambda: self.received.complete(stamp), 0.5, node, "waiting for the first output")
            except RuntimeError:
                if not node.running() or time.monotonic() > end:
                    raise

    def run(self, node: Any, model: RobotModel, args: argparse.Namespace) -> int:
        from robot_dynamics.ros.messages import joint_state_from_arrays
        from robot_dynamics.trajectory import SineTrajectory

        trajectory = SineTrajectory.default(model.dof)
        samples = trajectory.sample(args.duration, args.rate)
        first = joint_state_from_arrays(self.joints, *trajectory.at(0.0), stamp_ns=time.time_ns())
        self.connect(node, first)
        print(
            f"  node answering {time.monotonic() - node.started_at:.1f} s after its start; "
            f"publishing {args.duration:g} s "
            f"of the built-in trajectory at {args.rate:g} Hz to {NAMESPACE}/joint_states (effort = q̈)\n"
        )
        table = LiveTable(self.joints)
        stamps: list[int] = []
        start = time.monotonic()
        start_ns = time.time_ns()
        for k, t in enumerate(samples.t):
            deadline = start + float(t)
            while (now := time.monotonic()) < deadline:
                self.executor.spin_once(timeout_sec=min(0.005, deadline - now))
            stamp = start_ns + int(round(float(t) * NS))  # exactly the trajectory's time, so the plot's t is exact
            self.publisher.publish(
                joint_state_from_arrays(self.joints, samples.q[k], samples.qd[k], samples.qdd[k], stamp_ns=stamp)
            )
            stamps.append(stamp)
            self._show(table, stamps, samples, start_ns)
        try:
            self.spin_until(
                lambda: all(self.received.complete(s) for s in stamps),
                DRAIN_TIMEOUT,
                node,
                "waiting for the last outputs",
            )
        except RuntimeError:
            pass  # report what arrived; the count below says what did not
        self._show(table, stamps, samples, start_ns, force=True)
        try:  # the node's next 1 Hz diagnostics, with every input counted
            every = len(stamps) + self.handshakes
            self.spin_until(
                lambda: _diag_received(self.received.diagnostics) >= every, 3.0, node, "waiting for diagnostics"
            )
        except RuntimeError:
            pass  # reported without them
        return self._report(model, samples, stamps, start_ns, args)

    def _show(self, table: LiveTable, stamps: list[int], samples: Any, start_ns: int, force: bool = False) -> None:
        """Redraw the table with the newest input whose outputs are all in (only when it is due: cheap otherwise)."""
        now = time.monotonic()
        if not (force or table.due(now)):
            return
        r = self.received
        k = next((k for k in range(len(stamps) - 1, -1, -1) if r.complete(stamps[k])), None)
        if k is None:
            return
        last = stamps[k]
        done = sum(1 for s in stamps if r.complete(s))
        terms = {n: r.terms[n][last] for n in ("inertia", "coriolis", "gravity")}
        table.show(now, (last - start_ns) / NS, samples.q[k], r.torques[last], terms, done, len(stamps))

    def _report(
        self, model: RobotModel, samples: Any, stamps: list[int], start_ns: int, args: argparse.Namespace
    ) -> int:
        import numpy as np

        from robot_dynamics.plots import plot_terms
        from robot_dynamics.terms import Terms

        r = self.received
        ks = [k for k, s in enumerate(stamps) if r.complete(s)]
        print()
        if not ks:
            print("robot-dynamics demo: error: no outputs came back from the node", file=sys.stderr)
            return 1
        t = np.array([(stamps[k] - start_ns) / NS for k in ks])
        n = len(ks)

        def term(name: str) -> np.ndarray:
            values = r.terms[name]
            return np.array(
                [values[stamps[k]].effort if stamps[k] in values else np.zeros(model.dof) for k in ks]
            ).reshape(n, model.dof)

        terms = Terms(term("inertia"), term("coriolis"), term("gravity"), term("friction"), term("external"))
        tau_node = np.array([r.torques[stamps[k]].effort for k in ks])
        core = model.inverse_dynamics(samples.q[ks], samples.qd[ks], samples.qdd[ks])
        error = float(np.max(np.abs(tau_node - np.clip(core.total, -model.effort_limits, model.effort_limits))))
        print(f"  {n} of {len(stamps)} inputs answered; max |τ(node) − τ(core, this process)| = {error:.1e} N·m")
        last, busy = r.diagnostics, r.steady_diagnostics()
        if last is not None and busy is not None:
            d = {kv.key: kv.value for kv in busy.status[0].values}
            totals = {kv.key: kv.value for kv in last.status[0].values}
            print(
                f"  node diagnostics: input {d.get('input rate (Hz)')} Hz; input → effort_commands published p50 "
                f"{d.get('compute time p50 (us)')} µs, p99 {d.get('compute time p99 (us)')} µs; received "
                f"{totals.get('messages received')} ({self.handshakes} of them the start-up handshake), rejected "
                f"{totals.get('rejected')}, effort-limit clamps {totals.get('effort-limit clamps')}"
            )
        short = model.describe().replace(model.source, Path(model.source).name)
        out = plot_terms(
            args.plot,
            t,
            terms,
            model.joint_names,
            q=samples.q[ks],
            title=f"{short}\nfrom the inverse_dynamics node over DDS",
        )
        print(f"  wrote {Path(out).resolve()}")
        return 0 if n == len(stamps) and error < 1e-9 else 1


def _stamp(msg: Any) -> int:
    return msg.header.stamp.sec * NS + msg.header.stamp.nanosec


def _store(box: dict[int, Any]) -> Callable[[Any], None]:
    return lambda m: box.__setitem__(_stamp(m), m)


def _diag_received(msg: Any | None) -> int:
    if msg is None:
        return -1
    for kv in msg.status[0].values:
        if kv.key == "messages received":
            return int(kv.value)
    return 0
