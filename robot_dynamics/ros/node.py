"""The `inverse_dynamics` node: JointState in, effort commands and each term of τ out, diagnostics at 1 Hz.

    inverse_dynamics_node --ros-args --params-file config/two_link_arm_node.yaml
    ros2 run robot_dynamics inverse_dynamics_node --ros-args --params-file ... -r effort_commands:=/effort_controller/commands

Subscribes `joint_states` (sensor_msgs/JointState; names matched, any order). Publishes, stamped with the input's
stamp: `effort_commands` (std_msgs/Float64MultiArray, `joints` order), `~/torques`, `~/inertia`, `~/coriolis`,
`~/gravity` (sensor_msgs/JointState), `~/friction` and `~/external` when configured, `~/mass_matrix` when
`publish_mass_matrix`, and `/diagnostics`. The per-message work is `conversions.FeedforwardPipeline`; this module
only wires it to topics, parameters, diagnostics and signals.

The structure follows ros2/examples' minimal rclpy nodes (a Node subclass, a small main), with two departures,
both for reasons seen on the target machine: the process installs its own SIGINT/SIGTERM handlers (an rclpy process
was seen ignoring SIGTERM), and it spins with a `spin_once` loop (rclpy.experimental.EventsExecutor's `spin()` does
not dispatch in these wheels; the loop also publishes /diagnostics, so no timer is needed with either executor).
"""

from __future__ import annotations

import argparse
import gc
import os
import signal
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from robot_dynamics.errors import ModelError
from robot_dynamics.model import RobotModel
from robot_dynamics.ros import conversions as conv
from robot_dynamics.ros.conversions import Evaluation, FeedforwardPipeline, Rejection
from robot_dynamics.ros.diagnostics import NodeStatistics, Throttle, diagnostic_array
from robot_dynamics.ros.parameters import (
    RUNTIME_NAMES,
    RUNTIME_SPECS,
    STARTUP_SPECS,
    ConfigError,
    RuntimeConfig,
    apply_to_model,
    declare,
    load_configured_model,
    parameter_error,
    startup_config,
)
from robot_dynamics.ros.serialized import SerializedOutputs

NODE_NAME = "inverse_dynamics"
EXECUTABLE = "inverse_dynamics_node"
WARNING_PERIOD_NS = 1_000_000_000  # throttled warnings: at most one per reason per second
SPIN_TIMEOUT = 0.1  # s: how long one spin_once may block, so signals and diagnostics are seen within it
SHUTDOWN_DEADLINE = 1.5  # s after a signal: if cleanup has not finished by then, leave anyway (the 2 s promise)
EXIT_CONFIG_ERROR = 2


@dataclass
class Publishers:
    """The output publishers; friction and external appear the first time their term is configured."""

    effort_commands: Publisher
    torques: Publisher
    terms: dict[str, Publisher] = field(default_factory=dict)
    mass_matrix: Publisher | None = None


class InverseDynamicsNode(Node):
    """Feedforward joint torques from the Lagrange–Euler model, term by term. See the module docstring."""

    def __init__(self, node_name: str = NODE_NAME, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        startup_values = declare(self, STARTUP_SPECS)  # ConfigError names the parameter
        runtime_values = declare(self, RUNTIME_SPECS)
        self._warn_unknown_overrides()
        self.config = startup_config(startup_values)  # ConfigError: 'parameter <name> ...'
        self.runtime = RuntimeConfig.from_values(runtime_values)
        self.stats = NodeStatistics()
        self.fatal_error: str | None = None  # set when the model from the topic is unusable: main exits with it
        self._throttle = Throttle(WARNING_PERIOD_NS)
        self._terms_countdown = 0  # processed inputs until the next one whose term topics go out (terms_decimation)
        self._pipeline: FeedforwardPipeline | None = None
        self._outputs: Publishers | None = None
        self._description: str | None = None
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._diagnostics_period_ns = int(self.config.diagnostics_period * 1e9)
        self._next_diagnostics_ns = time.monotonic_ns()
        self.stats.status(time.monotonic_ns(), model_line="", settings_line="")  # start the first period now
        self.add_on_set_parameters_callback(self._on_set_parameters)
        if self.config.model_from_topic:
            latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
            self._description_subscription = self.create_subscription(String, conv.ROBOT_DESCRIPTION_TOPIC, self._on_robot_description, latched)
            topic = self.resolve_topic_name(conv.ROBOT_DESCRIPTION_TOPIC)
            self.get_logger().info(f"no robot_description or model_file parameter: waiting for the model on {topic}")
        else:
            self._install_model(load_configured_model(self.config))

    # ------------------------------------------------------------------ model
    def _install_model(self, model: RobotModel) -> None:
        """Apply the runtime parameters, warm the kernel up, then create the outputs and subscribe the input."""
        try:
            model = apply_to_model(model, self.runtime)
            pipeline = FeedforwardPipeline(model, self.config.joints, self.runtime.settings())
        except (ModelError, ValueError) as exc:
            raise parameter_error(exc) from None
        _warm_up(pipeline, self.config.publish_mass_matrix)
        self._pipeline = pipeline
        self._serialized = SerializedOutputs(pipeline.joint_names)
        self.stats.joint_names = pipeline.joint_names
        out_qos = self.config.output_qos.profile()
        self._outputs = Publishers(
            effort_commands=self.create_publisher(Float64MultiArray, conv.EFFORT_COMMANDS_TOPIC, out_qos),
            torques=self.create_publisher(JointState, conv.TORQUES_TOPIC, out_qos),
            terms={name: self.create_publisher(JointState, conv.TERM_TOPICS[name], out_qos) for name in conv.ALWAYS_PUBLISHED_TERMS},
            mass_matrix=self.create_publisher(Float64MultiArray, conv.MASS_MATRIX_TOPIC, out_qos) if self.config.publish_mass_matrix else None,
        )
        self._ensure_term_publishers(model)
        # raw: the callback gets the CDR bytes and the pipeline decodes them (≈3 µs) instead of rclpy building a
        # JointState object (≈12 µs) that the pipeline would take apart again.
        self._joint_states = self.create_subscription(
            JointState, conv.JOINT_STATES_TOPIC, self._on_joint_state, self.config.input_qos.profile(), raw=True
        )
        if self.runtime.gravity is None:
            # Show the model file's gravity as the parameter's value, so `ros2 param get` tells the truth.
            self.runtime = self.runtime.with_changes({"gravity": tuple(float(g) for g in model.gravity)})
            self.set_parameters([Parameter("gravity", value=list(self.runtime.gravity or ()))])
        self.get_logger().info(
            f"ready: {model.describe()}; joints {', '.join(pipeline.joint_names)}; "
            f"{self.resolve_topic_name(conv.JOINT_STATES_TOPIC)} → {self.resolve_topic_name(conv.EFFORT_COMMANDS_TOPIC)}; "
            f"acceleration_source {self.runtime.acceleration_source}"
        )

    def _ensure_term_publishers(self, model: RobotModel) -> None:
        """~/friction and ~/external exist from the moment they are configured (and stay, once created)."""
        pubs = self._outputs
        if pubs is None:
            return
        wanted = [name for name, active in (("friction", model.friction.active), ("external", model.wrench.active)) if active]
        for name in wanted:
            if name not in pubs.terms:
                pubs.terms[name] = self.create_publisher(JointState, conv.TERM_TOPICS[name], self.config.output_qos.profile())

    def _on_robot_description(self, msg: String) -> None:
        if self._pipeline is None:
            try:
                self._install_model(load_configured_model(self.config, msg.data))
                self._description = msg.data
            except ConfigError as exc:
                self.fatal_error = str(exc)  # a bad model at start-up: main prints it and exits non-zero
        elif msg.data != self._description:
            self.get_logger().warn("robot_description changed on the topic; the node keeps its model: restart it to use the new one")

    # ------------------------------------------------------------------ the 1 kHz path
    def _on_joint_state(self, raw: bytes) -> None:
        """Decode, validate, compute, publish effort_commands first (the latency that matters), then everything else."""
        t0 = time.perf_counter_ns()
        stats, pipeline, pubs = self.stats, self._pipeline, self._outputs
        assert pipeline is not None and pubs is not None  # subscribed only once both exist
        stats.received()
        try:
            now_ns = self.get_clock().now().nanoseconds if pipeline.settings.max_input_age > 0.0 else None
            result = pipeline.evaluate_serialized(raw, now_ns)
            if isinstance(result, Rejection):
                self._reject(result)
                return
            pubs.effort_commands.publish(self._serialized.effort_commands(result))
            t1 = time.perf_counter_ns()
            self._terms_countdown -= 1
            if self._terms_countdown <= 0:
                self._terms_countdown = self.runtime.terms_decimation
                self._publish_the_rest(result, pipeline, pubs)
            stats.processed(result.clamped, t1 - t0, time.perf_counter_ns() - t0)
            if stats.counts.processed == 1:
                self.get_logger().info("first joint_states message processed: effort_commands flowing")
            if result.clamped.any():
                self._warn_clamped(result, pipeline)
        except Exception as exc:  # noqa: BLE001 — one bad message must never take the node down
            self._reject(Rejection(conv.Reason.INTERNAL_ERROR, f"{type(exc).__name__}: {exc}"))

    def _publish_the_rest(self, result: Evaluation, pipeline: FeedforwardPipeline, pubs: Publishers) -> None:
        """~/torques, the terms and the mass matrix: the same messages as conversions.build_outputs, as bytes.

        Only to topics with a matched subscriber: the outputs are volatile, so a message no one is matched to is
        dropped by DDS anyway, and building it (D(q) included) would be most of the node's CPU per input.
        """
        serialized = self._serialized
        if pubs.torques.get_subscription_count():
            pubs.torques.publish(serialized.torques(result))
        for name in result.published_terms:
            publisher = pubs.terms[name]
            if publisher.get_subscription_count():
                publisher.publish(serialized.term(result, name))
        if pubs.mass_matrix is not None and pubs.mass_matrix.get_subscription_count():
            pubs.mass_matrix.publish(serialized.mass_matrix(pipeline.mass_matrix(result)))

    def _reject(self, rejection: Rejection) -> None:
        self.stats.rejected(rejection)
        held = self._throttle.allow(rejection.reason.value, time.monotonic_ns())
        if held is not None:
            more = f" ({held} more for this reason since the last warning)" if held else ""
            self.get_logger().warn(f"dropped a joint_states message: {rejection}{more}")

    def _warn_clamped(self, result: Evaluation, pipeline: FeedforwardPipeline) -> None:
        held = self._throttle.allow("clamp", time.monotonic_ns())
        if held is not None:
            names = [pipeline.joint_names[k] for k in np.flatnonzero(result.clamped)]
            more = f" ({held} more clamped commands since the last warning)" if held else ""
            self.get_logger().warn(f"clamped τ of {', '.join(names)} to the effort limits{more}")

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Validate a change on a copy of the model; swap it in only if every changed value fits."""
        changes = {p.name: p.value for p in params if p.name in RUNTIME_NAMES}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            runtime = self.runtime.with_changes(changes)
            if self._pipeline is not None:
                trial = apply_to_model(self._pipeline.model, runtime)  # a new model; the old one is untouched
                _warm_up_model(trial)
                self._pipeline.model = trial
                self._pipeline.settings = runtime.settings()
                self._ensure_term_publishers(trial)
        except (ModelError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(parameter_error(exc)))
        if runtime != self.runtime:
            self.get_logger().info("parameters changed: " + ", ".join(f"{k} = {_show(v)}" for k, v in changes.items()))
        if runtime.terms_decimation != self.runtime.terms_decimation:
            self._terms_countdown = 0  # the next processed input's terms go out, then every n-th
        self.runtime = runtime
        return SetParametersResult(successful=True)

    def _warn_unknown_overrides(self) -> None:
        """A typo in a params file is silently ignored by rclpy; say so (not fatal: shared files may hold others)."""
        overrides = getattr(self, "_parameter_overrides", {})
        known = {s.name for s in STARTUP_SPECS + RUNTIME_SPECS} | {"use_sim_time", "start_type_description_service"}
        unknown = sorted(name for name in overrides if name not in known and not name.startswith("qos_overrides."))
        if unknown:
            self.get_logger().warn(f"unknown parameter(s) ignored: {', '.join(unknown)}")

    # ------------------------------------------------------------------ diagnostics
    def tick(self) -> None:
        """Publish /diagnostics when its period is up; called by the spin loop between callbacks."""
        now = time.monotonic_ns()
        if now < self._next_diagnostics_ns:
            return
        self._next_diagnostics_ns = now + self._diagnostics_period_ns
        self._diagnostics.publish(self.diagnostics(now))

    def diagnostics(self, now_ns: int) -> DiagnosticArray:
        pipeline = self._pipeline
        model_line = pipeline.model.describe() if pipeline is not None else "(none yet)"
        r = self.runtime
        settings_line = (
            f"acceleration_source {r.acceleration_source}"
            + (f" (cut-off {r.cutoff_hz:g} Hz)" if r.acceleration_source == "differentiate" else "")
            + f", clamp_to_effort_limits {str(r.clamp_to_effort_limits).lower()}, max_input_age {r.max_input_age:g} s"
            + f", terms_decimation {r.terms_decimation}, executor {self.config.executor}"
        )
        waiting = "" if pipeline is not None else f"the model on {self.resolve_topic_name(conv.ROBOT_DESCRIPTION_TOPIC)}"
        level, message, pairs = self.stats.status(now_ns, model_line=model_line, settings_line=settings_line, waiting_for=waiting)
        hardware_id = pipeline.model.source if pipeline is not None else ""
        return diagnostic_array(self.get_clock().now().to_msg(), f"{self.get_fully_qualified_name()}: inverse dynamics", hardware_id, level, message, pairs)


# ---------------------------------------------------------------------------------------------- helpers
def _warm_up_model(model: RobotModel, mass_matrix: bool = False) -> None:
    """One evaluation, so numba's compile (or its cache load) and the chain's derived arrays happen now."""
    z = np.zeros(model.dof)
    model.inverse_dynamics(z, z, z)
    if mass_matrix:
        model.mass_matrix(z)


def _warm_up(pipeline: FeedforwardPipeline, mass_matrix: bool) -> None:
    _warm_up_model(pipeline.model, mass_matrix)


def _show(value: Any) -> str:
    return str(list(value)) if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else repr(value)


def _one_line(text: str) -> str:
    return " ".join(text.split())


# ---------------------------------------------------------------------------------------------- running it
class StopRequest:
    """SIGINT and SIGTERM set an event that the spin loop checks at least every SPIN_TIMEOUT seconds.

    rclpy's own handlers are not installed (SignalHandlerOptions.NO): ours are plain Python handlers, which run in
    the main thread as soon as spin_once returns, whatever the executor.
    """

    def __init__(self) -> None:
        self.event = threading.Event()
        self.signal: int | None = None

    def install(self) -> StopRequest:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, _frame: object) -> None:
        self.signal = signum
        self.event.set()

    def is_set(self) -> bool:
        return self.event.is_set()


def make_executor(kind: str, context: Any = None) -> Executor:
    """rclpy's SingleThreadedExecutor, or the experimental EventsExecutor (only ever driven by spin_once)."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def spin_until_stopped(node: InverseDynamicsNode, executor: Executor, stop: StopRequest) -> int:
    """spin_once until a signal, a fatal model error or an external shutdown; the exit code."""
    context = node.context
    while not stop.is_set() and context.ok():
        executor.spin_once(timeout_sec=SPIN_TIMEOUT)
        if node.fatal_error is not None:
            print(f"{EXECUTABLE}: error: {node.fatal_error}", file=sys.stderr, flush=True)
            return EXIT_CONFIG_ERROR
        node.tick()
    return 0


def shut_down(node: Node | None, executor: Executor | None) -> None:
    """Destroy the node, stop the executor, shut rclpy down; a watchdog leaves if any of it hangs."""
    watchdog = threading.Timer(SHUTDOWN_DEADLINE, _leave_now)
    watchdog.daemon = True
    watchdog.start()
    try:
        if executor is not None:
            executor.shutdown(timeout_sec=0.5)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    finally:
        watchdog.cancel()


def _leave_now() -> None:
    # The EventsExecutor's shutdown was seen to hang in these wheels: never let that keep a stopped node alive.
    sys.stderr.flush()
    sys.stdout.flush()
    os._exit(0)


def parse_arguments(argv: Sequence[str]) -> argparse.Namespace:
    """The non-ROS arguments (only --help); everything after --ros-args is rclpy's."""
    parser = argparse.ArgumentParser(
        prog=EXECUTABLE,
        description="Feedforward joint torques (Lagrange–Euler): joint_states in, effort_commands and per-term "
        "topics out. Configure with --ros-args --params-file FILE / -p name:=value / -r from:=to.",
        epilog="parameters: " + "; ".join(f"{s.name}{' (read-only)' if s.read_only else ''}: {s.description}" for s in STARTUP_SPECS + RUNTIME_SPECS),
    )
    return parser.parse_args(list(rclpy.utilities.remove_ros_args(list(argv)))[1:])


def main(argv: Sequence[str] | None = None) -> int:
    """Run the node until SIGINT/SIGTERM; 0 on a clean stop, 2 (and one line on stderr) for a bad model or parameter."""
    argv = list(sys.argv if argv is None else argv)
    stop = StopRequest().install()
    try:
        parse_arguments(argv)
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 — e.g. a params file that does not parse: one line, not a traceback
        print(f"{EXECUTABLE}: error: {conv.rcl_message(str(exc))}", file=sys.stderr)
        return EXIT_CONFIG_ERROR
    node: InverseDynamicsNode | None = None
    executor: Executor | None = None
    try:
        try:
            node = InverseDynamicsNode()
        except (ConfigError, ModelError) as exc:
            print(f"{EXECUTABLE}: error: {_one_line(str(exc))}", file=sys.stderr)
            return EXIT_CONFIG_ERROR
        executor = make_executor(node.config.executor, node.context)
        executor.add_node(node)
        # Everything allocated so far lives as long as the node: keep the cyclic GC from re-scanning it on the
        # 1 kHz path (a full collection over rclpy, numpy and numba's objects was a multi-millisecond pause).
        gc.collect()
        gc.freeze()
        return spin_until_stopped(node, executor, stop)
    finally:
        shut_down(node, executor)


if __name__ == "__main__":
    sys.exit(main())
