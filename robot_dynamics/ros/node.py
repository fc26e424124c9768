"""The `inverse_dynamics` node: JointState in, effort commands and each term of τ out, diagnostics at 1 Hz.

    inverse_dynamics_node --ros-args --params-file config/two_link_arm_node.yaml
    ros2 run robot_dynamics inverse_dynamics_node --ros-args --params-file ... \
        -r effort_commands:=/effort_controller/commands

The per-input work is `feedforward.FeedforwardPipeline`, the outputs are `feedforward.outputs.OUTPUTS`, the
parameters `ros.parameters.DECLARATIONS`; this module only wires them to topics, diagnostics and signals.

The structure follows ros2/examples' minimal rclpy nodes (a Node subclass, a small main); how the process runs —
its own signal handlers, a spin_once loop, a shutdown that cannot hang — is ros.running.
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from robot_dynamics.dynamics import kernels
from robot_dynamics.errors import ModelError
from robot_dynamics.feedforward.checks import Reason, Rejection
from robot_dynamics.feedforward.evaluation import Evaluation
from robot_dynamics.feedforward.outputs import (
    ALL_TERMS,
    EFFORT_COMMANDS,
    INPUT_TOPIC,
    ROBOT_DESCRIPTION_TOPIC,
    Encoder,
    Output,
)
from robot_dynamics.feedforward.pipeline import FeedforwardPipeline
from robot_dynamics.model import RobotModel
from robot_dynamics.ros.config import configure, declare
from robot_dynamics.ros.declaration import ConfigError
from robot_dynamics.ros.diagnostics import NodeStatistics, Throttle, diagnostic_array, settings_summary
from robot_dynamics.ros.executable import EXECUTABLE
from robot_dynamics.ros.executable import parser as executable_parser
from robot_dynamics.ros.messages import MESSAGE_CLASSES, rcl_message
from robot_dynamics.ros.model_file import load_configured_model
from robot_dynamics.ros.parameters import DEFAULT_DEPTH, RUNTIME, unknown
from robot_dynamics.ros.running import EXIT_CONFIG_ERROR, StopRequest, make_executor, shut_down, spin_until_stopped
from robot_dynamics.ros.timeout import CommandTimeout
from robot_dynamics.ros.trajectory import TrajectoryAnnotator
from robot_dynamics.text import one_line
from robot_dynamics.warm import warm_node_path

NODE_NAME = "inverse_dynamics"
WARNING_PERIOD_NS = 1_000_000_000  # throttled warnings: at most one per reason per second
MATCH_CHECK_PERIOD_NS = 100_000_000  # a new subscriber of ~/torques, the terms, ~/mass_matrix gets them from then on


def default_qos() -> QoSProfile:
    """The input's and every output's QoS unless qos_overrides say otherwise: reliable, keep-last 10, volatile."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=DEFAULT_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


class InverseDynamicsNode(Node):
    """Feedforward joint torques from the Lagrange–Euler model, term by term. See the module docstring."""

    def __init__(self, node_name: str = NODE_NAME, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.config = configure(declare(self))  # ConfigError: 'parameter <name> ...'
        strays = unknown(getattr(self, "_parameter_overrides", {}))
        if strays:  # rclpy ignores them silently; not fatal, since shared files may hold others' parameters
            self.get_logger().warn(f"unknown parameter(s) ignored: {', '.join(strays)}")
        self.stats = NodeStatistics()
        self.fatal_error: str | None = None  # set when the model from the topic is unusable: main exits with it
        self._throttle = Throttle(WARNING_PERIOD_NS)
        self._terms_countdown = 0  # processed inputs until the next one whose term topics go out (terms_decimation)
        self._loaded: RobotModel | None = None  # the model as loaded, before the runtime parameters
        self._pipeline: FeedforwardPipeline | None = None
        self._output_publishers: dict[str, Publisher] = {}  # output quantity → publisher, created once configured
        self._rest: tuple[tuple[Output, Publisher], ...] = ()  # the published outputs after effort_commands
        self._matched: tuple[tuple[Output, Publisher], ...] = ()  # those of them with a subscriber, looked up
        self._terms_only = False  # whether ~/terms is the only one of them
        self._next_match_check_ns = 0  # every MATCH_CHECK_PERIOD_NS, not per input: each lookup goes into DDS
        self._description: str | None = None
        # The last processed input and its Evaluation (None when the shortcut took it: see last_evaluation).
        self._last: tuple[bytes | None, Evaluation | None] = (None, None)
        self._timeout = CommandTimeout(self)
        self._trajectories: TrajectoryAnnotator | None = None
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._diagnostics_period_ns = int(self.config.diagnostics_period * 1e9)
        self._next_diagnostics_ns = time.monotonic_ns()
        self.stats.status(time.monotonic_ns(), model_line="", settings_line="")  # start the first period now
        self.add_on_set_parameters_callback(self._on_set_parameters)
        if self.config.model_from_topic:
            latched = QoSProfile(
                depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
            )
            self._description_subscription = self.create_subscription(
                String, ROBOT_DESCRIPTION_TOPIC, self._on_robot_description, latched
            )
            topic = self.resolve_topic_name(ROBOT_DESCRIPTION_TOPIC)
            self.get_logger().info(f"no robot_description or model_file parameter: waiting for the model on {topic}")
        else:
            self._install_model(load_configured_model(self.config))

    # ------------------------------------------------------------------ model
    def _install_model(self, loaded: RobotModel) -> None:
        """Apply the runtime parameters, warm the kernels up, then create the outputs and subscribe the input."""
        config = self.config
        model = config.applied_to(loaded)
        try:
            pipeline = FeedforwardPipeline(model, config.joints or (), config.settings())
        except ValueError as exc:
            raise ConfigError(f"parameter {exc}") from None
        warm_node_path(model, config.settings(), config.publish_mass_matrix)
        for text in loaded.warnings:  # what loads but is suspect (an unphysical inertia): once each, at start-up
            self.get_logger().warn(f"model: {text}")
        self._loaded, self._pipeline = loaded, pipeline
        self._encoder = Encoder(pipeline.joint_names)
        self.stats.joint_names = pipeline.joint_names
        self._ensure_publishers()
        # raw: the callback gets the CDR bytes and the pipeline decodes them instead of rclpy building a
        # JointState object that the pipeline would take apart again.
        self._joint_states = self._qos_overridable(
            self.create_subscription, JointState, INPUT_TOPIC, self._on_joint_state, raw=True
        )
        self._trajectories = TrajectoryAnnotator(self, self._throttle)
        self._timeout.configure(config)
        if config.gravity is None:
            # Show the model file's gravity as the parameter's value, so `ros2 param get` tells the truth.
            self.set_parameters([Parameter("gravity", value=[float(g) for g in model.gravity])])
        self.get_logger().info(
            f"ready: {model.describe()}; joints {', '.join(pipeline.joint_names)}; "
            f"{self.resolve_topic_name(INPUT_TOPIC)} → {self.resolve_topic_name(EFFORT_COMMANDS.topic)}; "
            f"acceleration_source {self.config.acceleration_source}; "
            f"kernels {kernels.in_use()}"
        )

    def _qos_overridable(self, create: Any, msg_type: Any, topic: str, *args: Any, **kwargs: Any) -> Any:
        """A publisher or subscription with the default QoS, overridable by qos_overrides./<topic>.* parameters."""
        try:
            return create(
                msg_type,
                topic,
                *args,
                default_qos(),
                qos_overriding_options=QoSOverridingOptions.with_default_policies(),
                **kwargs,
            )
        except Exception as exc:
            raise ConfigError(f"qos_overrides for {self.resolve_topic_name(topic)}: {rcl_message(str(exc))}") from None

    def _ensure_publishers(self) -> None:
        """A publisher for every output the configuration publishes (one, once configured, stays)."""
        pipeline = self._pipeline
        assert pipeline is not None
        outputs = pipeline.outputs(self.config.publish_mass_matrix)
        for output in outputs:
            if output.quantity not in self._output_publishers:
                self._output_publishers[output.quantity] = self._qos_overridable(
                    self.create_publisher, MESSAGE_CLASSES[output.msgtype], output.topic
                )
        self._effort_commands = self._output_publishers[EFFORT_COMMANDS.quantity]
        self._rest = tuple((o, self._output_publishers[o.quantity]) for o in outputs if o is not EFFORT_COMMANDS)
        self._refresh_matched()

    def _refresh_matched(self) -> None:
        self._matched = tuple((o, p) for o, p in self._rest if p.get_subscription_count())
        self._terms_only = [o for o, _ in self._matched] == [ALL_TERMS]  # what the shortcut can serve too

    def _on_robot_description(self, msg: String) -> None:
        if self._pipeline is None:
            try:
                self._install_model(load_configured_model(self.config, msg.data))
                self._description = msg.data
            except ModelError as exc:
                self.fatal_error = str(exc)  # a bad model at start-up: main prints it and exits non-zero
        elif msg.data != self._description:
            self.get_logger().warn(
                "robot_description changed on the topic; the node keeps its model: restart it to use the new one"
            )

    # ------------------------------------------------------------------ the 1 kHz path
    def _on_joint_state(self, raw: bytes) -> None:
        """Decode, check, compute, publish effort_commands first (the latency that matters), then everything else:
        through the pipeline's compiled shortcut (the same bytes) when nothing but ~/terms is due, else in full."""
        t0 = time.perf_counter_ns()
        stats, pipeline = self.stats, self._pipeline
        assert pipeline is not None  # subscribed only once it exists
        stats.received()
        try:
            due = self._terms_countdown <= 1 and self._matched  # the rest go out with this input
            taken = None if due and not self._terms_only else pipeline.shortcut(raw, terms=bool(due))
            message, terms = taken or (None, None)
            result = None
            if message is None:
                timed = pipeline.settings.max_input_age > 0.0 or pipeline.settings.max_input_delay > 0.0
                result = pipeline.evaluate_serialized(raw, self.get_clock().now().nanoseconds if timed else None)
                if isinstance(result, Rejection):
                    self._reject(result)
                    return
                message = self._encoder.one(EFFORT_COMMANDS, result)
            self._effort_commands.publish(message)
            t1 = time.perf_counter_ns()
            self._last = (raw, result)
            self._terms_countdown -= 1
            if self._terms_countdown <= 0:
                self._terms_countdown = self.config.terms_decimation
                if result is not None:
                    self._publish_the_rest(result, pipeline)
                elif terms is not None:
                    self._matched[0][1].publish(terms)
            clamped = None if result is None else result.clamped
            stats.processed(clamped, t1 - t0, time.perf_counter_ns() - t0)
            if stats.counts.processed == 1:
                self.get_logger().info("first joint_states message processed: effort_commands flowing")
            if clamped is not None and clamped.any():
                self._warn_clamped(result, pipeline)
        except Exception as exc:
            self._reject(Rejection(Reason.INTERNAL_ERROR, f"{type(exc).__name__}: {exc}"))

    @property
    def last_evaluation(self) -> Evaluation | None:
        """The last processed input's Evaluation (the timeout policies use it); for an input the shortcut took, the
        full path's, made when first asked for (the same input gives the same Evaluation)."""
        raw, result = self._last
        if result is None and raw is not None and self._pipeline is not None:
            again = self._pipeline.evaluate_serialized(raw)
            result = again if isinstance(again, Evaluation) else None
            self._last = (raw, result)
        return result

    def _publish_the_rest(self, result: Evaluation, pipeline: FeedforwardPipeline) -> None:
        """~/torques, the terms and the mass matrix, to topics with a matched subscriber only: the outputs are
        volatile, so a message no one is matched to is dropped by DDS anyway, and building it (D(q) included)
        would be most of the node's CPU per input."""
        for output, publisher in self._matched:
            D = pipeline.mass_matrix(result) if output.quantity == "mass_matrix" else None
            publisher.publish(self._encoder.one(output, result, D))

    def _reject(self, rejection: Rejection) -> None:
        self.stats.rejected(rejection)
        held = self._throttle.allow(rejection.reason.value, time.monotonic_ns())
        if held is not None:
            more = f" ({held} more for this reason since the last warning)" if held else ""
            self.get_logger().warn(f"rejected a joint_states message: {rejection}{more}")

    def _warn_clamped(self, result: Evaluation, pipeline: FeedforwardPipeline) -> None:
        held = self._throttle.allow("clamp", time.monotonic_ns())
        if held is not None:
            names = [pipeline.joint_names[k] for k in np.flatnonzero(result.clamped)]
            more = f" ({held} more clamped commands since the last warning)" if held else ""
            self.get_logger().warn(f"clamped τ of {', '.join(names)} to the effort limits{more}")

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Check a change as a whole and build the new model; swap it in only if every changed value fits."""
        changes = {p.name: p.value for p in params if p.name in RUNTIME}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            config = self.config.with_changes(changes)
            self._last = (None, self.last_evaluation)  # made now, under the settings it was taken with
            if self._pipeline is not None and self._loaded is not None:
                model = config.applied_to(self._loaded)
                warm_node_path(model, config.settings())
                self._pipeline.model = model
                self._pipeline.settings = config.settings()
        except ModelError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if config != self.config:
            self.get_logger().info("parameters changed: " + ", ".join(f"{k} = {_show(v)}" for k, v in changes.items()))
        if config.terms_decimation != self.config.terms_decimation:
            self._terms_countdown = 0  # the next processed input's terms go out, then every n-th
        self.config = config
        if self._pipeline is not None:
            self._ensure_publishers()
            self._timeout.configure(config)
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ diagnostics
    def tick(self) -> None:
        """Look up the outputs' subscribers and publish /diagnostics when their periods are up; called by the spin
        loop between callbacks."""
        now = time.monotonic_ns()
        if now >= self._next_match_check_ns:
            self._next_match_check_ns = now + MATCH_CHECK_PERIOD_NS
            self._refresh_matched()
        if now < self._next_diagnostics_ns:
            return
        self._next_diagnostics_ns = now + self._diagnostics_period_ns
        self._diagnostics.publish(self.diagnostics(now))

    def diagnostics(self, now_ns: int) -> DiagnosticArray:
        pipeline = self._pipeline
        model_line = pipeline.model.describe() if pipeline is not None else "(none yet)"
        settings_line = settings_summary(self.config)
        waiting = "" if pipeline is not None else f"the model on {self.resolve_topic_name(ROBOT_DESCRIPTION_TOPIC)}"
        level, message, pairs = self.stats.status(
            now_ns, model_line=model_line, settings_line=settings_line, waiting_for=waiting
        )
        level, message, pairs = self._timeout.report(level, message, pairs)
        if self._trajectories is not None:
            pairs += self._trajectories.pairs()
        hardware_id = pipeline.model.source if pipeline is not None else ""
        name = f"{self.get_fully_qualified_name()}: inverse dynamics"
        return diagnostic_array(self.get_clock().now().to_msg(), name, hardware_id, level, message, pairs)

    # ------------------------------------------------------------------ for the timeout and the trajectories
    @property
    def pipeline(self) -> FeedforwardPipeline | None:
        return self._pipeline

    def publish_command(self, command: np.ndarray) -> None:
        """`command` on effort_commands (the timeout policies), encoded as the last input's command was."""
        assert self.last_evaluation is not None
        self._effort_commands.publish(
            self._encoder.one(EFFORT_COMMANDS, replace(self.last_evaluation, command=command))
        )

    def wait_for_command_acks(self, timeout: float) -> None:
        from rclpy.duration import Duration

        self._effort_commands.wait_for_all_acked(Duration(seconds=timeout))

    def at_shutdown(self) -> None:
        """What the node does once as it stops (the timeout policy, when input_timeout is set)."""
        self._timeout.at_shutdown()


# ---------------------------------------------------------------------------------------------- helpers
def _show(value: Any) -> str:
    return str(list(value)) if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else repr(value)


# ---------------------------------------------------------------------------------------------- running it
def parse_arguments(argv: Sequence[str]) -> argparse.Namespace:
    """The non-ROS arguments (only --help); everything after --ros-args is rclpy's."""
    return executable_parser().parse_args(list(rclpy.utilities.remove_ros_args(list(argv)))[1:])


def main(argv: Sequence[str] | None = None) -> int:
    """Run the node until SIGINT/SIGTERM; 0 on a clean stop, 2 (and one line on stderr) for a bad model or parameter."""
    argv = list(sys.argv if argv is None else argv)
    stop = StopRequest().install()
    # Every input's numbers and τ are checked for finiteness and rejected with a reason: numpy's overflow warnings
    # would only be unthrottled stderr lines beside the node's own throttled ones.
    np.seterr(all="ignore")
    try:
        parse_arguments(argv)
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:
        print(f"{EXECUTABLE}: error: {rcl_message(str(exc))}", file=sys.stderr)
        return EXIT_CONFIG_ERROR
    node: InverseDynamicsNode | None = None
    executor: Executor | None = None
    try:
        try:
            node = InverseDynamicsNode()
        except ModelError as exc:
            print(f"{EXECUTABLE}: error: {one_line(exc)}", file=sys.stderr)
            return EXIT_CONFIG_ERROR
        executor = make_executor(node.config.executor, node.context)
        executor.add_node(node)
        # Everything allocated so far lives as long as the node: keep the cyclic GC from re-scanning it on the
        # 1 kHz path (a full collection over rclpy, numpy and numba's objects was a multi-millisecond pause).
        gc.collect()
        gc.freeze()
        return spin_until_stopped(node, executor, stop, EXECUTABLE)
    finally:
        if node is not None and node.context.ok() and node.fatal_error is None:
            try:
                node.at_shutdown()
            except Exception as exc:
                print(f"{EXECUTABLE}: warning: at shutdown: {exc}", file=sys.stderr)
        shut_down(node, executor)


if __name__ == "__main__":
    sys.exit(main())
