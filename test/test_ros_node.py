"""The inverse_dynamics node over real DDS: started from its executable with --ros-args --params-file, as a user would.

One node process per fixture, reused by the tests of this module; this process publishes joint states and
subscribes to every output. Every run has its own ROS_DOMAIN_ID and discovery stays on this machine (conftest_ros).
The waits have deadlines only to catch hangs; nothing here is a timing measurement, except the 2 s that the issue
promises for SIGINT/SIGTERM (about ten times what a stop takes).
"""

from __future__ import annotations

import importlib.util
import math
import os
import re
import signal
import subprocess
import sys
import time
import types
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest_ros import CONFIG, DEADLINE, Probe, RosEnv, module_probe, ros_context, ros_env  # noqa: F401 (fixtures)

from robot_dynamics import RobotModel, load_model
from robot_dynamics.ros.diagnostics import values_of
from robot_dynamics.ros.messages import joint_state_arrays, joint_state_from_arrays
from robot_dynamics.ros.model_file import resolve_model_file
from robot_dynamics.ros.processes import ManagedProcess
from robot_dynamics.sources import default_model_path

TOL = 1e-9
NS = 1_000_000_000
PANDA_URI = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
SIGNAL_DEADLINE = 2.0  # s, the promise for SIGINT and SIGTERM
ARM_PARAMS = str(CONFIG / "two_link_arm_node.yaml")
PANDA_PARAMS = str(CONFIG / "panda_node.yaml")


# ---------------------------------------------------------------------------------------------- plumbing
@dataclass
class Outputs:
    effort: list[float]
    torques: Any
    terms: dict[str, Any]
    mass_matrix: Any | None = None


@dataclass
class Wire:
    """The test's end of one node: its input publisher and a collecting subscription on every output."""

    probe: Probe
    process: ManagedProcess
    namespace: str  # "" or "/panda"
    joints: list[str]  # the node's output order
    with_mass_matrix: bool = False
    subs: dict[str, Any] = field(default_factory=dict)
    boxes: dict[str, list[Any]] = field(default_factory=dict)
    clock: int = 1_000 * NS  # stamps of the inputs: unique and increasing

    TERMS = ("inertia", "coriolis", "gravity", "friction", "external")

    @property
    def node_name(self) -> str:
        return f"{self.namespace}/inverse_dynamics"

    def connect(self) -> Wire:
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        node = self.probe.node
        self.pub = node.create_publisher(JointState, f"{self.namespace}/joint_states", 10)
        topics = {
            "effort": (Float64MultiArray, f"{self.namespace}/effort_commands"),
            "torques": (JointState, f"{self.node_name}/torques"),
        }
        topics.update({t: (JointState, f"{self.node_name}/{t}") for t in self.TERMS})
        topics["mass_matrix"] = (Float64MultiArray, f"{self.node_name}/mass_matrix")
        topics["diagnostics"] = (DiagnosticArray, "/diagnostics")
        for key, (msg_type, topic) in topics.items():
            box: list[Any] = []
            self.boxes[key] = box
            self.subs[key] = node.create_subscription(msg_type, topic, box.append, 100)
        self.probe.wait_for_match(self.pub, process=self.process)
        always = ("effort", "torques", "inertia", "coriolis", "gravity")
        for key in always + (("mass_matrix",) if self.with_mass_matrix else ()):
            self.wait_for_output(key)
        self.ping()
        return self

    def ping(self, period: float = 1.0) -> None:
        """Publish a valid state until its outputs come back, then let any late duplicates drain.

        A publisher sees its subscriber matched slightly before that subscriber has matched the publisher, and a
        volatile message sent in between is lost (ROS 2 semantics, not the node's doing): so retry, never assume.
        """
        zeros = [0.0] * len(self.joints)
        end = time.monotonic() + DEADLINE
        while True:
            stamp = self.next_stamp()
            self.pub.publish(joint_state_from_arrays(self.joints, zeros, zeros, zeros, stamp_ns=stamp))
            resend = time.monotonic() + period
            while time.monotonic() < resend:
                self.probe.executor.spin_once(timeout_sec=0.02)
                if self._by_stamp("torques", stamp) is not None and len(self.boxes["effort"]) > 0:
                    self.probe.spin_for(0.3)
                    return
            if not self.process.running() or time.monotonic() > end:
                raise AssertionError(
                    f"the node does not answer on {self.namespace}/joint_states:\n{self.process.output()[-3000:]}"
                )

    def wait_for_output(self, key: str) -> None:
        """Our subscription has matched the node's publisher (so nothing it publishes from now on is missed)."""

        def matched() -> bool:
            if not self.process.running():
                raise AssertionError(f"the node exited early:\n{self.process.output()}")
            return self.subs[key].get_publisher_count() > 0

        self.probe.spin_until(matched, what=f"the node's {key} publisher", process=self.process)

    def next_stamp(self) -> int:
        self.clock += NS // 100
        return self.clock

    def state(self, names, q, qd, qdd=(), stamp_ns: int | None = None) -> Any:
        return joint_state_from_arrays(names, q, qd, qdd, stamp_ns=self.next_stamp() if stamp_ns is None else stamp_ns)

    def _by_stamp(self, key: str, stamp_ns: int) -> Any | None:
        for msg in reversed(self.boxes[key]):
            if msg.header.stamp.sec * NS + msg.header.stamp.nanosec == stamp_ns:
                return msg
        return None

    def send(self, msg: Any, terms: tuple[str, ...] = ("inertia", "coriolis", "gravity")) -> Outputs:
        """Publish one input and wait for all of its outputs (effort_commands by count: it has no stamp)."""
        stamp = msg.header.stamp.sec * NS + msg.header.stamp.nanosec
        n_effort, n_mass = len(self.boxes["effort"]), len(self.boxes["mass_matrix"])
        self.pub.publish(msg)

        def arrived() -> bool:
            if not self.process.running():
                raise AssertionError(f"the node exited:\n{self.process.output()}")
            return (
                len(self.boxes["effort"]) > n_effort
                and self._by_stamp("torques", stamp) is not None
                and all(self._by_stamp(t, stamp) is not None for t in terms)
                and (not self.with_mass_matrix or len(self.boxes["mass_matrix"]) > n_mass)
            )

        self.probe.spin_until(arrived, what=f"the outputs of the input stamped {stamp}", process=self.process)
        assert len(self.boxes["effort"]) == n_effort + 1, "one input, one effort command"
        return Outputs(
            effort=list(self.boxes["effort"][-1].data),
            torques=self._by_stamp("torques", stamp),
            terms={t: self._by_stamp(t, stamp) for t in terms},
            mass_matrix=self.boxes["mass_matrix"][-1] if self.with_mass_matrix else None,
        )

    def send_rejected(self, bad: Any, good: Any) -> Outputs:
        """A bad input, then a good one: only the good one has outputs, and it is processed normally."""
        n_effort = len(self.boxes["effort"])
        bad_stamp = bad.header.stamp.sec * NS + bad.header.stamp.nanosec
        self.pub.publish(bad)
        out = self.send(good)  # effort_commands arrive in order: the bad one's would have come first
        assert len(self.boxes["effort"]) == n_effort + 1, "the rejected input produced an effort command"
        assert self._by_stamp("torques", bad_stamp) is None
        return out

    def diagnostics(self, received_at_least: int = 0) -> dict[str, str]:
        """The node's next /diagnostics status that has counted at least `received_at_least` inputs."""
        name = f"{self.node_name}: inverse dynamics"
        start = len(self.boxes["diagnostics"])
        found: list[dict[str, str]] = []

        def ready() -> bool:
            for msg in self.boxes["diagnostics"][start:]:
                if msg.status and msg.status[0].name == name:
                    values = values_of(msg) | {"_level": str(msg.status[0].level[0]), "_message": msg.status[0].message}
                    if int(values["messages received"]) >= received_at_least:
                        found.append(values | {"_stamp": str(msg.header.stamp.sec * NS + msg.header.stamp.nanosec)})
                        return True
            return False

        self.probe.spin_until(ready, what=f"diagnostics from {name}", process=self.process)
        return found[0]

    def set(self, **values: Any) -> list[Any]:
        return self.probe.set_parameters(self.node_name, {k.replace("__", "."): v for k, v in values.items()})


def assert_outputs_equal_core(
    out: Outputs, model: RobotModel, joints: list[str], q, qd, qdd, clamp: bool = True
) -> None:
    """Every output against the core's terms (model order q, qd, qdd), reordered to `joints`."""
    order = [model.joint_names.index(j) for j in joints]
    ref = model.inverse_dynamics(q, qd, qdd)
    tau = ref.total[order]
    limits = model.effort_limits[order]
    command = np.clip(tau, -limits, limits) if clamp else tau
    assert np.allclose(out.effort, command, atol=TOL, rtol=0)
    pos, vel, eff = joint_state_arrays(out.torques, joints)
    assert out.torques.name == joints
    assert np.allclose(pos, np.asarray(q)[order], atol=TOL, rtol=0)
    assert np.allclose(vel, np.asarray(qd)[order], atol=TOL, rtol=0)
    assert np.allclose(eff, command, atol=TOL, rtol=0)
    for name, msg in out.terms.items():
        assert msg.name == joints
        assert np.allclose(msg.effort, getattr(ref, name)[order], atol=TOL, rtol=0), name


def shuffled_with_extras(
    rng: np.random.Generator, names: list[str], q, qd, qdd
) -> tuple[list[str], list[float], list[float], list[float]]:
    """The state with the joints in a random order and two extra joints (NaN values: they must be ignored)."""
    all_names = list(names) + ["gripper_left", "conveyor"]
    values = [list(q) + [math.nan, 1.0], list(qd) + [0.0, math.inf], list(qdd) + [math.nan, 0.0]]
    perm = rng.permutation(len(all_names))
    return [all_names[i] for i in perm], *[[v[i] for i in perm] for v in values]


def start_node(ros_env: RosEnv, name: str, ros_args: list[str], extra_args: tuple[str, ...] = ()) -> ManagedProcess:
    return ros_env.node(name, ros_args, extra_args).start()


# ---------------------------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def arm_model() -> RobotModel:
    return load_model(default_model_path())


@pytest.fixture(scope="module")
def panda_model(ros_env) -> RobotModel:
    return load_model(resolve_model_file(PANDA_URI), tip_link="panda_hand")


@pytest.fixture(scope="module")
def arm(ros_env, probe) -> Iterator[Wire]:
    """The two-link arm node in the root namespace, exactly from config/two_link_arm_node.yaml."""
    process = start_node(ros_env, "arm", ["--params-file", ARM_PARAMS])
    try:
        yield Wire(probe, process, "", ["joint1", "joint2"]).connect()
    finally:
        process.stop()


@pytest.fixture(scope="module")
def panda(ros_env, probe) -> Iterator[Wire]:
    """The Panda from config/panda_node.yaml, in /panda, outputs in reverse order, with the mass matrix."""
    joints = [f"panda_joint{k}" for k in range(7, 0, -1)]
    args = [
        "--params-file",
        PANDA_PARAMS,
        "-p",
        "publish_mass_matrix:=true",
        "-p",
        f"joints:=[{','.join(joints)}]",
        "-r",
        "__ns:=/panda",
    ]
    process = start_node(ros_env, "panda", args)
    try:
        yield Wire(probe, process, "/panda", joints, with_mass_matrix=True).connect()
    finally:
        process.stop()


@pytest.fixture
def restore(arm) -> Iterator[None]:
    """Put the arm node's runtime parameters back after a test that changes them."""
    yield
    results = arm.set(
        **{
            "payload.mass": 0.0,
            "gravity": [0.0, -9.81, 0.0],
            "acceleration_source": "message",
            "max_input_age": 0.0,
            "friction.viscous": [0.0],
            "friction.coulomb": [0.0],
            "max_input_delay": 0.0,
            "wrench.force": [0.0, 0.0, 0.0],
            "use_sim_time": False,
        }
    )
    assert all(r.successful for r in results), results


# ---------------------------------------------------------------------------------------------- outputs = core
def test_two_link_outputs_equal_the_core_with_joints_shuffled_and_extras(arm, arm_model):
    rng = np.random.default_rng(1)
    for _ in range(6):
        q, qd, qdd = rng.uniform(-2, 2, 2), rng.uniform(-3, 3, 2), rng.uniform(-5, 5, 2)
        msg = arm.state(*shuffled_with_extras(rng, arm_model.joint_names, q, qd, qdd))
        out = arm.send(msg)
        assert out.torques.header.stamp == msg.header.stamp  # the input's stamp, copied
        assert_outputs_equal_core(out, arm_model, arm.joints, q, qd, qdd)


def test_panda_outputs_and_mass_matrix_equal_the_core_in_the_joints_order(panda, panda_model):
    rng = np.random.default_rng(2)
    order = [panda_model.joint_names.index(j) for j in panda.joints]
    for _ in range(5):
        q, qd, qdd = rng.uniform(-1.5, 1.5, 7), rng.uniform(-1, 1, 7), rng.uniform(-2, 2, 7)
        out = panda.send(panda.state(*shuffled_with_extras(rng, panda_model.joint_names, q, qd, qdd)))
        assert_outputs_equal_core(out, panda_model, panda.joints, q, qd, qdd)
        mm = out.mass_matrix
        assert [(d.label, d.size, d.stride) for d in mm.layout.dim] == [("rows", 7, 49), ("cols", 7, 7)]
        D = panda_model.mass_matrix(q)[np.ix_(order, order)]
        assert np.allclose(np.array(mm.data).reshape(7, 7), D, atol=TOL, rtol=0)


def test_panda_clamps_to_urdf_effort_limits_and_reports_the_clamps(panda, panda_model):
    before = panda.diagnostics()
    q, qd, qdd = np.zeros(7), np.zeros(7), np.full(7, 100.0)  # far beyond what joints 5-7 (12 N·m) can give
    out = panda.send(panda.state(panda_model.joint_names, q, qd, qdd))
    assert_outputs_equal_core(out, panda_model, panda.joints, q, qd, qdd, clamp=True)
    order = [panda_model.joint_names.index(j) for j in panda.joints]
    limits = panda_model.effort_limits[order]
    raw = panda_model.inverse_dynamics(q, qd, qdd).total[order]
    assert np.all(np.abs(out.effort) <= limits) and np.any(np.abs(raw) > limits)
    after = panda.diagnostics(received_at_least=int(before["messages received"]) + 1)
    clamped = [j for j, r, lim in zip(panda.joints, raw, limits) if abs(r) > lim]
    assert int(after["effort-limit clamps"]) - int(before["effort-limit clamps"]) == len(clamped)
    for j in clamped:
        assert int(after[f"clamped: {j}"]) == int(before[f"clamped: {j}"]) + 1
    assert int(after["_level"]) == 1 and "clamped" in after["_message"]


def test_model_from_the_robot_description_topic(ros_env, probe, panda_model):
    """No model parameter: the node takes the URDF from robot_description (transient local), as from
    robot_state_publisher."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    description = probe.node.create_publisher(String, "/described/robot_description", latched)
    description.publish(String(data=resolve_model_file(PANDA_URI).read_text()))  # before the node exists: latched
    process = start_node(ros_env, "described", ["-p", "tip_link:=panda_hand", "-r", "__ns:=/described"])
    try:
        wire = Wire(probe, process, "/described", panda_model.joint_names).connect()
        rng = np.random.default_rng(3)
        q, qd, qdd = rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7)
        out = wire.send(wire.state(panda_model.joint_names, q, qd, qdd))
        assert_outputs_equal_core(out, panda_model, panda_model.joint_names, q, qd, qdd)
        assert "robot_description" in process.output()
    finally:
        process.stop()
        probe.node.destroy_publisher(description)


# ---------------------------------------------------------------------------------------------- bad input
GOOD = (["joint1", "joint2"], [0.2, -0.4], [0.5, 0.1], [1.0, -1.0])
BAD_INPUTS = {
    "empty": lambda: ([], [], [], []),
    "wrong_length": lambda: (["joint1", "joint2"], [0.2], [0.5, 0.1], [1.0, -1.0]),
    "wrong_length (effort)": lambda: (["joint1", "joint2"], [0.2, -0.4], [0.5, 0.1], []),
    "non_finite (NaN)": lambda: (["joint1", "joint2"], [math.nan, -0.4], [0.5, 0.1], [1.0, -1.0]),
    "non_finite (Inf)": lambda: (["joint1", "joint2"], [0.2, -0.4], [0.5, 0.1], [math.inf, -1.0]),
    "missing_joint": lambda: (["joint1", "joint3"], [0.2, -0.4], [0.5, 0.1], [1.0, -1.0]),
    "duplicate_name": lambda: (["joint1", "joint2", "joint1"], [0.2, -0.4, 0.2], [0.5, 0.1, 0.5], [1.0, -1.0, 1.0]),
    "non_finite_result": lambda: (["joint1", "joint2"], [0.2, -0.4], [1e200, 1e200], [1.0, -1.0]),
}


@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_bad_input_is_rejected_with_a_warning_and_the_next_message_is_processed(arm, arm_model, case):
    reason = case.split(" ")[0]
    out = arm.send_rejected(arm.state(*BAD_INPUTS[case]()), arm.state(*GOOD))
    names, q, qd, qdd = GOOD
    assert_outputs_equal_core(out, arm_model, arm.joints, q, qd, qdd)
    output = arm.process.output()
    assert re.search(rf"rejected a joint_states message: {reason}: ", output), output[-2000:]


def test_stamps_going_backwards_when_differentiating(arm, arm_model, restore):
    results = arm.set(acceleration_source="differentiate", **{"differentiation.cutoff_frequency": 1e4})
    assert all(r.successful for r in results)
    names, q, _, _ = GOOD
    t = arm.next_stamp()
    arm.send(arm.state(names, q, [0.0, 0.0], stamp_ns=t))
    out = arm.send(arm.state(names, q, [0.01, -0.02], stamp_ns=t + NS // 100))
    qdd = np.array([1.0, -2.0]) * (0.01 / (0.01 + 1 / (2 * math.pi * 1e4)))  # the filter's first step, from stamps
    assert_outputs_equal_core(out, arm_model, arm.joints, q, [0.01, -0.02], qdd)
    good = arm.state(names, q, [0.03, -0.04], stamp_ns=t + 3 * NS // 100)
    arm.send_rejected(arm.state(names, q, [0.02, -0.03], stamp_ns=t - NS), good)
    assert "rejected a joint_states message: stamp_backwards" in arm.process.output()


def test_messages_older_than_max_input_age(arm, arm_model, restore):
    assert all(r.successful for r in arm.set(max_input_age=5.0))
    names, q, qd, qdd = GOOD
    now = time.time_ns()
    old, fresh = (arm.state(names, q, qd, qdd, stamp_ns=stamp) for stamp in (now - 60 * NS, now))
    out = arm.send_rejected(old, fresh)
    assert_outputs_equal_core(out, arm_model, arm.joints, q, qd, qdd)
    assert "rejected a joint_states message: too_old" in arm.process.output()


def test_diagnostics_count_rejections_by_reason(arm, restore):
    before = arm.diagnostics()
    cases = list(BAD_INPUTS)
    for case in cases:
        arm.pub.publish(arm.state(*BAD_INPUTS[case]()))
    arm.send(arm.state(*GOOD))
    after = arm.diagnostics(received_at_least=int(before["messages received"]) + len(cases) + 1)
    for reason in ("empty", "wrong_length", "non_finite", "missing_joint", "duplicate_name", "non_finite_result"):
        expected = sum(1 for c in cases if c.split(" ")[0] == reason)
        assert int(after[f"rejected: {reason}"]) - int(before[f"rejected: {reason}"]) == expected, reason
    assert int(after["rejected"]) - int(before["rejected"]) == len(cases)
    assert int(after["messages processed"]) - int(before["messages processed"]) == 1


def test_an_input_that_reaches_the_node_late_is_rejected_and_the_next_timely_one_is_answered(arm, arm_model, restore):
    """max_input_delay: an input stamped 1 s earlier than the stream's usual (a backlog's) is late; the stream's
    inputs around it are answered as usual (stamps here follow the wall clock, like a publisher's). The bound is
    100 ms, far above a loaded machine's scheduling delays, so only the late input can exceed it."""
    assert all(r.successful for r in arm.set(max_input_delay=0.1))
    names, q, qd, qdd = GOOD
    for _ in range(3):  # the usual delay of this stream
        arm.send(arm.state(names, q, qd, qdd, stamp_ns=time.time_ns()))
    late = arm.state(names, q, qd, qdd, stamp_ns=time.time_ns() - NS)
    out = arm.send_rejected(late, arm.state(names, q, qd, qdd, stamp_ns=time.time_ns()))
    assert_outputs_equal_core(out, arm_model, arm.joints, q, qd, qdd)
    assert "rejected a joint_states message: late: reached the node" in arm.process.output()


def test_bytes_that_are_not_a_joint_state_are_rejected_as_undecodable(arm, arm_model):
    """A raw publisher can put any bytes on the topic (rclpy publishes bytes as they are): counted, never a crash."""
    before = arm.diagnostics()
    arm.pub.publish(b"\x00\x01\x00\x00" + b"\xff" * 40)
    names, q, qd, qdd = GOOD
    out = arm.send(arm.state(*GOOD))
    assert_outputs_equal_core(out, arm_model, arm.joints, q, qd, qdd)
    warning = "rejected a joint_states message: undecodable: 44 bytes that are not a sensor_msgs/JointState"
    assert warning in arm.process.output()
    after = arm.diagnostics(received_at_least=int(before["messages received"]) + 2)
    assert int(after["rejected: undecodable"]) - int(before["rejected: undecodable"]) == 1


def test_diagnostics_content(arm, arm_model):
    for _ in range(5):
        arm.send(arm.state(*GOOD))
    d = arm.diagnostics(received_at_least=5)
    assert "2-DoF RR chain" in d["model"] and "two_link_arm.yaml" in d["model"]
    assert "acceleration_source message" in d["settings"]
    for key in (
        "input rate (Hz)",
        "compute time p50 (us)",
        "compute time p99 (us)",
        "callback time p50 (us)",
        "callback time p99 (us)",
    ):
        assert key in d
    assert float(d["input rate (Hz)"]) >= 0.0
    for key in (
        "messages received",
        "messages processed",
        "messages through the shortcut",
        "rejected",
        "effort-limit clamps",
        "clamped: joint1",
        "clamped: joint2",
    ):
        assert int(d[key]) >= 0
    for reason in (
        "empty",
        "wrong_length",
        "non_finite",
        "missing_joint",
        "duplicate_name",
        "stamp_backwards",
        "too_old",
    ):
        assert f"rejected: {reason}" in d


# ---------------------------------------------------------------------------------------------- parameters
def test_payload_and_gravity_changes_take_effect_on_the_next_message(arm, restore):
    names, q, qd, qdd = GOOD
    results = arm.set(
        **{"payload.mass": 1.5, "payload.com": [0.02, 0.0, 0.0], "payload.inertia": [1e-3, 0.0, 0.0, 1e-3, 0.0, 1e-3]}
    )
    assert all(r.successful for r in results), results
    ref = load_model(default_model_path()).with_payload(1.5, [0.02, 0, 0], [1e-3, 0, 0, 1e-3, 0, 1e-3])
    assert_outputs_equal_core(arm.send(arm.state(names, q, qd, qdd)), ref, arm.joints, q, qd, qdd)
    assert all(r.successful for r in arm.set(gravity=[0.0, 0.0, -9.81]))  # the arm is planar in x-y: no gravity torque
    ref = ref.with_gravity([0, 0, -9.81])
    out = arm.send(arm.state(names, q, qd, qdd))
    assert_outputs_equal_core(out, ref, arm.joints, q, qd, qdd)
    assert np.allclose(out.terms["gravity"].effort, 0.0, atol=TOL)


def test_friction_and_external_topics_appear_when_configured(arm, restore):
    names, q, qd, qdd = GOOD
    results = arm.set(
        **{
            "friction.viscous": [0.4, 0.2],
            "friction.coulomb": [0.1],
            "wrench.force": [0.0, -10.0, 0.0],
            "wrench.frame": "base",
        }
    )
    assert all(r.successful for r in results), results
    arm.wait_for_output("friction")
    arm.wait_for_output("external")
    ref = load_model(default_model_path()).with_friction([0.4, 0.2], 0.1).with_wrench([0, -10.0, 0], [0, 0, 0], "base")
    out = arm.send(arm.state(names, q, qd, qdd), terms=Wire.TERMS)
    assert_outputs_equal_core(out, ref, arm.joints, q, qd, qdd)
    assert np.any(out.terms["friction"].effort) and np.any(out.terms["external"].effort)


@pytest.mark.parametrize(
    "values, needle",
    [
        ({"payload.mass": -1.0}, "out of range"),
        ({"payload.mass": "heavy"}, "type"),
        ({"gravity": [0.0, 0.0]}, "gravity must be 3 numbers"),
        ({"acceleration_source": "sometimes"}, "acceleration_source must be one of"),
        ({"wrench.frame": "world"}, "wrench.frame must be one of tip, base"),
        ({"friction.viscous": [0.1, 0.2, 0.3]}, "friction.viscous must have 1 value or 2"),
        ({"payload.inertia": [1.0, 0.0, 0.0, 1.0, 0.0, 5.0], "payload.mass": 1.0}, "not physically valid"),
        ({"model_file": "other.urdf"}, "read-only"),
        ({"differentiation.cutoff_frequency": 0.0}, "out of range"),
        ({"terms_decimation": 0}, "out of range"),
    ],
)
def test_invalid_parameters_are_refused_and_change_nothing(arm, arm_model, restore, values, needle):
    results = arm.set(**values)
    refused = [r for r in results if not r.successful]
    assert refused and any(needle in r.reason for r in refused), results
    names, q, qd, qdd = GOOD
    if "payload.inertia" not in values:  # (payload.mass alone may have been accepted in that case; restore resets it)
        assert_outputs_equal_core(arm.send(arm.state(names, q, qd, qdd)), arm_model, arm.joints, q, qd, qdd)


def test_terms_decimation_publishes_the_terms_of_every_nth_input_and_every_effort_command(arm, arm_model, restore):
    assert all(r.successful for r in arm.set(terms_decimation=3))
    try:
        names, q, qd, qdd = GOOD
        n_effort = len(arm.boxes["effort"])
        stamps = [arm.next_stamp() for _ in range(4)]
        for stamp in stamps[:3]:  # the first after the change goes out, the next two do not
            arm.pub.publish(arm.state(names, q, qd, qdd, stamp_ns=stamp))
        arm.probe.spin_until(
            lambda: len(arm.boxes["effort"]) >= n_effort + 3, what="three effort commands", process=arm.process
        )
        out = arm.send(arm.state(names, q, qd, qdd, stamp_ns=stamps[3]))  # the fourth: terms again
        assert_outputs_equal_core(out, arm_model, arm.joints, q, qd, qdd)
        assert len(arm.boxes["effort"]) == n_effort + 4  # every input has its effort command
        # per topic, messages arrive in order: the skipped ones would have come before the fourth's
        for topic in ("torques", "inertia", "coriolis", "gravity"):
            assert [arm._by_stamp(topic, s) is not None for s in stamps] == [True, False, False, True], topic
        assert "terms_decimation 3" in arm.diagnostics()["settings"]
    finally:
        assert all(r.successful for r in arm.set(terms_decimation=1))


def test_sim_time_stamps_are_copied_and_age_and_diagnostics_use_the_sim_clock(arm, arm_model, probe, restore):
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock

    def ns_to_time(ns: int) -> Time:
        sec, nanosec = divmod(ns, NS)
        return Time(sec=sec, nanosec=nanosec)

    clock = probe.node.create_publisher(Clock, "/clock", 10)
    try:
        sim_now = 5_000 * NS
        assert all(r.successful for r in arm.set(use_sim_time=True, max_input_age=1.0))
        probe.wait_for_match(clock, process=arm.process)
        # The node runs on the sim clock once its /diagnostics are stamped with it (they come from the node's clock).
        name = f"{arm.node_name}: inverse dynamics"

        def on_sim_clock() -> bool:
            clock.publish(Clock(clock=ns_to_time(sim_now)))
            probe.spin_for(0.05)
            return any(
                m.status and m.status[0].name == name and m.header.stamp == ns_to_time(sim_now)
                for m in arm.boxes["diagnostics"][-3:]
            )

        probe.spin_until(on_sim_clock, what="diagnostics stamped with the sim clock")
        names, q, qd, qdd = GOOD
        # A stamp 10 s before the sim clock is too old; one at the sim clock is fresh, though both are ~1.7e9 s
        # before the wall clock: age is judged by the node's clock, which is the sim clock now.
        old = arm.state(names, q, qd, qdd, stamp_ns=sim_now - 10 * NS)
        fresh = arm.state(names, q, qd, qdd, stamp_ns=sim_now)
        out = arm.send_rejected(old, fresh)
        assert out.torques.header.stamp == fresh.header.stamp  # stamps copied
        assert_outputs_equal_core(out, arm_model, arm.joints, q, qd, qdd)
    finally:
        probe.node.destroy_publisher(clock)


# ---------------------------------------------------------------------------------------------- start-up and shutdown
@pytest.mark.parametrize(
    "args, needle",
    [
        (["-p", "model_file:=/no/such/robot.urdf"], "no such file: /no/such/robot.urdf"),
        (
            ["-p", "model_file:=package://no_such_package/robot.urdf"],
            "package 'no_such_package' is not in the ament index",
        ),
        (["--params-file", PANDA_PARAMS, "-p", "tip_link:=panda_nose"], "unknown tip_link 'panda_nose'"),
        (["--params-file", ARM_PARAMS, "-p", "payload.mass:=-2.0"], "payload.mass"),
        (["--params-file", ARM_PARAMS, "-p", "gravity:=[0.0, 1.0]"], "gravity must be 3 numbers"),
        (["--params-file", ARM_PARAMS, "-p", "joints:=[joint1, elbow]"], "unknown joint(s) 'elbow'"),
        (["--params-file", ARM_PARAMS, "-p", "acceleration_source:=sometimes"], "acceleration_source must be one of"),
        (
            ["--params-file", ARM_PARAMS, "-p", "qos_overrides./joint_states.subscription.reliability:=mostly"],
            "qos_overrides for /joint_states: ",
        ),
        (
            ["--params-file", ARM_PARAMS, "-p", "robot_description:=<robot/>"],
            "robot_description and model_file are both set",
        ),
        (["-p", "robot_description:=not xml"], "robot_description parameter: not URDF XML"),
        (["--params-file", "/no/such/params.yaml"], "params.yaml"),
        # a params file given as the model: the file is named once, then what is wrong in it
        (["-p", f"model_file:={ARM_PARAMS}"], f"error: model_file '{ARM_PARAMS}': the file: unknown field '/**'"),
    ],
)
def test_a_bad_model_or_parameter_at_start_up_is_one_line_and_a_non_zero_exit(ros_env, args, needle):
    process = ros_env.node("bad_start", args)
    result = subprocess.run(list(process.args), env=dict(ros_env.env), capture_output=True, text=True, timeout=DEADLINE)
    assert result.returncode != 0
    errors = [line for line in result.stderr.splitlines() if "error" in line.lower()]
    assert len(errors) == 1 and needle in errors[0], result.stderr
    assert "Traceback" not in result.stderr


def test_a_bad_robot_description_on_the_topic_ends_the_node_with_one_line(ros_env, probe):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    description = probe.node.create_publisher(String, "/broken/robot_description", latched)
    description.publish(String(data="<robot name='x'><link name='a'/></robot>"))
    process = start_node(ros_env, "broken", ["-r", "__ns:=/broken"])
    try:
        probe.spin_until(lambda: not process.running(), what="the node to exit")
        assert process.process.returncode == 2
        assert "inverse_dynamics_node: error: robot_description topic:" in process.output()
    finally:
        process.stop()
        probe.node.destroy_publisher(description)


@pytest.mark.parametrize("executor", ["single_threaded", "events"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_sigint_and_sigterm_end_the_node_cleanly_within_2_s(ros_env, probe, sig, executor):
    namespace = f"/stop_{sig.name.lower()}_{executor}"
    args = ["--params-file", ARM_PARAMS, "-p", f"executor:={executor}", "-r", f"__ns:={namespace}"]
    process = start_node(ros_env, "stop", args)
    try:
        wire = Wire(probe, process, namespace, ["joint1", "joint2"]).connect()
        wire.send(wire.state(*GOOD))  # it is up and working
        for _ in range(20):  # and busy when the signal comes
            wire.pub.publish(wire.state(*GOOD))
        code, seconds = process.signal_and_wait(sig, timeout=SIGNAL_DEADLINE)
        assert code == 0, f"exit code {code} after {seconds:.2f} s:\n{process.output()[-2000:]}"
    finally:
        process.stop()


def test_two_signals_back_to_back_end_the_node_cleanly_within_2_s(ros_env, probe):
    """Ctrl-C pressed twice, or SIGTERM just after SIGINT: the second runs the handler inside the first, which must
    not wait for anything (a handler that took a lock once left a node running for good)."""
    namespace = "/stop_twice"
    process = start_node(ros_env, "stop_twice", ["--params-file", ARM_PARAMS, "-r", f"__ns:={namespace}"])
    try:
        wire = Wire(probe, process, namespace, ["joint1", "joint2"]).connect()
        wire.send(wire.state(*GOOD))
        os.kill(process.pid, signal.SIGINT)
        code, seconds = process.signal_and_wait(signal.SIGTERM, timeout=SIGNAL_DEADLINE)
        assert code == 0, f"exit code {code} after {seconds:.2f} s:\n{process.output()[-2000:]}"
    finally:
        process.stop()


# ------------------------------------------------------------------------------------ the demo, the launch file
def _demo_node_pid() -> int:
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            if b"__ns:=/robot_dynamics_demo" in cmdline.read_bytes():
                return int(cmdline.parent.name)
        except OSError:
            pass
    raise AssertionError("the demo's node process was not found")


def test_the_demo_runs_the_node_over_dds_and_writes_the_plot_even_when_the_node_stalls(ros_env, tmp_path):
    """`robot-dynamics demo`: the node as a subprocess, the trajectory over DDS, the PNG; nothing left running.

    The node is stopped (SIGSTOP) for 0.4 s while the demo publishes at 100 Hz: 40 messages, more than ROS's default
    keep-last 10, as a loaded machine would stall it. The demo's queues hold the whole run, so nothing is lost.
    """
    plot = tmp_path / "terms.png"
    demo = subprocess.Popen(
        [sys.executable, "-m", "robot_dynamics", "demo", "--duration", "1", "--plot", str(plot)],
        env=dict(ros_env.env),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=tmp_path,
    )
    try:
        lines = []
        for line in demo.stdout:
            lines.append(line)
            if "node answering" in line:
                pid = _demo_node_pid()
                os.kill(pid, signal.SIGSTOP)
                time.sleep(0.4)
                os.kill(pid, signal.SIGCONT)
                break
        out = "".join(lines) + demo.stdout.read()
        code = demo.wait(timeout=120)
    finally:
        if demo.poll() is None:
            demo.kill()
    assert code == 0, out
    assert "100 of 100 inputs answered" in out and "= 0.0e+00 N·m" in out
    counted = re.search(r"received (\d+) \((\d+) of them the start-up handshake\)", out)
    assert counted and int(counted[1]) == 100 + int(counted[2]) >= 101, out  # every message the node saw
    assert plot.is_file() and plot.stat().st_size > 10_000
    leftovers = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            if b"__ns:=/robot_dynamics_demo" in cmdline.read_bytes():
                leftovers.append(cmdline.parent.name)
        except OSError:
            pass
    assert not leftovers, f"demo node processes still running: {leftovers}"


def test_the_launch_file_passes_only_the_given_model_arguments(monkeypatch):
    """launch/launch_ros are not installed here: stand-ins record what the launch file builds."""

    class Recorder:
        def __init__(self, *args, **kwargs):
            self.args, self.kwargs = args, kwargs

    class LaunchConfiguration(Recorder):
        given: dict[str, str] = {}

        def perform(self, context):
            return self.given.get(self.args[0], "")

    modules = {
        "launch": {"LaunchContext": Recorder, "LaunchDescription": Recorder},
        "launch.actions": {"DeclareLaunchArgument": Recorder, "OpaqueFunction": Recorder},
        "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration, "PathJoinSubstitution": Recorder},
        "launch_ros.actions": {"Node": Recorder},
        "launch_ros.parameter_descriptions": {"ParameterValue": Recorder},
        "launch_ros.substitutions": {"FindPackageShare": Recorder},
    }
    for name, attrs in modules.items():
        monkeypatch.setitem(sys.modules, name, types.SimpleNamespace(**attrs))
    monkeypatch.setitem(sys.modules, "launch_ros", types.SimpleNamespace())
    path = Path(__file__).resolve().parent.parent / "launch" / "inverse_dynamics.launch.py"
    spec = importlib.util.spec_from_file_location("inverse_dynamics_launch", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)

    description = module.generate_launch_description()
    actions = description.args[0]
    declared = {a.args[0] for a in actions if isinstance(a, Recorder) and a.args and isinstance(a.args[0], str)}
    assert {
        "params_file",
        "model_file",
        "robot_description",
        "base_link",
        "tip_link",
        "joint_states",
        "effort_commands",
        "namespace",
        "node_name",
        "use_sim_time",
    } <= declared
    opaque = actions[-1]
    LaunchConfiguration.given = {"tip_link": "panda_hand", "use_sim_time": "true"}
    (node,) = opaque.kwargs["function"](None)
    assert node.kwargs["package"] == "robot_dynamics" and node.kwargs["executable"] == "inverse_dynamics_node"
    params_file, overrides = node.kwargs["parameters"]
    assert set(overrides) == {"tip_link", "use_sim_time"}  # model_file etc. not given: the params file's stay
    assert overrides["tip_link"].args == ("panda_hand",) and overrides["tip_link"].kwargs == {"value_type": str}
    assert overrides["use_sim_time"] is True
    assert [r[0] for r in node.kwargs["remappings"]] == ["joint_states", "effort_commands"]
