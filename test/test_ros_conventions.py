"""The node's ROS conventions over real DDS: trajectories in with efforts filled, the terms summed into the
command, and the input timeout's policies (and the policy at shutdown), each checked against the core.

The timeout is tested on sim time, which this test drives through /clock: the node measures the time without
input on its clock, so "not before input_timeout, and by input_timeout + one timeout_period" is a statement
about clock values the test sets, not about how fast this machine is. Waits have deadlines only to catch hangs.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from conftest_ros import CONFIG, Probe, module_probe, ros_context, ros_env  # noqa: F401 (fixtures)
from test_ros_node import NS, TOL, Wire, start_node

from robot_dynamics import RobotModel, load_model
from robot_dynamics.feedforward.outputs import TERMS
from robot_dynamics.ros.messages import float_array, joint_state_arrays
from robot_dynamics.sources import default_model_path

ARM_PARAMS = str(CONFIG / "two_link_arm_node.yaml")
JOINTS = ["joint1", "joint2"]
TIMEOUT = 0.5  # s of sim time
PERIOD = 0.01  # s: timeout_period
NODE_ARGS = [
    "--params-file",
    ARM_PARAMS,
    "-p",
    "use_sim_time:=true",
    "-p",
    f"input_timeout:={TIMEOUT}",
    "-p",
    f"timeout_period:={PERIOD}",
    "-p",
    "timeout_policy:=gravity",
    "-p",
    "diagnostics_period:=0.2",
]
NAMESPACE = "/conventions"


def ns_to_time(ns: int) -> Any:
    from builtin_interfaces.msg import Time

    sec, nanosec = divmod(ns, NS)
    return Time(sec=sec, nanosec=nanosec)


class SimWire(Wire):
    """A Wire whose node runs on the test's /clock."""

    sim_ns: int = 0

    def connect_clock(self) -> SimWire:
        from rosgraph_msgs.msg import Clock
        from trajectory_msgs.msg import JointTrajectory

        node = self.probe.node
        self.clock_pub = node.create_publisher(Clock, "/clock", 10)
        self.probe.wait_for_match(self.clock_pub, process=self.process)
        self.trajectory_pub = node.create_publisher(JointTrajectory, f"{self.namespace}/joint_trajectory", 10)
        self.probe.wait_for_match(self.trajectory_pub, process=self.process)
        self.trajectories: list[Any] = []
        self.trajectory_sub = node.create_subscription(
            JointTrajectory, f"{self.node_name}/joint_trajectory", self.trajectories.append, 10
        )
        self.wait_for_output_sub(self.trajectory_sub)
        return self

    def wait_for_output_sub(self, subscription: Any) -> None:
        self.probe.spin_until(
            lambda: subscription.get_publisher_count() > 0, what="the node's publisher", process=self.process
        )

    def set_clock(self, sim_ns: int) -> None:
        """Publish /clock = sim_ns until the node's /diagnostics are stamped with it (the node has it then)."""
        from rosgraph_msgs.msg import Clock

        self.sim_ns = sim_ns
        name = f"{self.node_name}: inverse dynamics"
        start = len(self.boxes["diagnostics"])

        def on_it() -> bool:
            self.clock_pub.publish(Clock(clock=ns_to_time(sim_ns)))
            self.probe.spin_for(0.05)
            return any(
                m.status and m.status[0].name == name and m.header.stamp == ns_to_time(sim_ns)
                for m in self.boxes["diagnostics"][start:]
            )

        self.probe.spin_until(on_it, what=f"diagnostics stamped {sim_ns}", process=self.process)

    def status(self) -> dict[str, str]:
        """The node's next /diagnostics status (after the one that showed the current clock)."""
        return self.diagnostics()

    def log_count(self, needle: str) -> int:
        return self.process.output().count(needle)


@pytest.fixture(scope="module")
def arm_model() -> RobotModel:
    return load_model(default_model_path())


@pytest.fixture(scope="module")
def arm(ros_env, probe) -> Iterator[SimWire]:
    """The two-link arm on sim time with input_timeout 0.5 s, outputs in the order joint2, joint1."""
    args = [*NODE_ARGS, "-p", "joints:=[joint2, joint1]", "-r", f"__ns:={NAMESPACE}"]
    process = start_node(ros_env, "conventions", args)
    try:
        wire = SimWire(probe, process, NAMESPACE, ["joint2", "joint1"])
        wire.connect()
        yield wire.connect_clock()
    finally:
        process.stop()


@pytest.fixture
def restore(arm) -> Iterator[None]:
    yield
    results = arm.set(command_terms=list(TERMS), timeout_policy="gravity", input_timeout=TIMEOUT)
    assert all(r.successful for r in results), results


def commanded(model: RobotModel, joints: list[str], q, qd, qdd, terms=TERMS) -> np.ndarray:
    """The core's τ as commanded: the chosen terms summed, in `joints` order, clamped to the effort limits."""
    ref = model.inverse_dynamics(q, qd, qdd)
    order = [model.joint_names.index(j) for j in joints]
    tau = sum(getattr(ref, t) for t in terms)[order]
    limits = model.effort_limits[order]
    return np.clip(tau, -limits, limits)


# ---------------------------------------------------------------------------------------------- command_terms
def test_command_terms_select_what_effort_commands_carry_and_the_term_topics_keep_every_term(arm, arm_model, restore):
    q, qd, qdd = [0.4, -0.9], [1.3, -0.6], [2.0, -1.5]
    for terms in (["gravity"], ["inertia", "coriolis"], ["coriolis", "gravity", "inertia"]):
        assert all(r.successful for r in arm.set(command_terms=terms))
        out = arm.send(arm.state(JOINTS, q, qd, qdd))
        expected = commanded(arm_model, arm.joints, q, qd, qdd, terms)
        assert np.allclose(out.effort, expected, atol=TOL, rtol=0), terms
        _, _, torques_effort = joint_state_arrays(out.torques, arm.joints)
        assert np.allclose(torques_effort, expected, atol=TOL, rtol=0)  # ~/torques: τ as commanded
        ref = arm_model.inverse_dynamics(q, qd, qdd)
        for name in ("inertia", "coriolis", "gravity"):  # every term still on its topic
            _, _, effort = joint_state_arrays(out.terms[name], arm.joints)
            assert np.allclose(effort, getattr(ref, name)[[1, 0]], atol=TOL, rtol=0)
            assert np.abs(effort).max() > 1e-3
    assert "command_terms coriolis+gravity+inertia" not in arm.status()["settings"]  # shown in the model's order
    assert "command_terms inertia+coriolis+gravity" in arm.status()["settings"]


@pytest.mark.parametrize(
    "bad, needle", [(["gravity", "gravity"], "a name repeated"), (["gravity", "magnetism"], "unknown 'magnetism'")]
)
def test_command_terms_are_validated(arm, bad, needle, restore):
    result = arm.set(command_terms=bad)[0]
    assert not result.successful and needle in result.reason and "command_terms" in result.reason
    assert arm.probe.get_parameters(arm.node_name, ["command_terms"])["command_terms"] == list(TERMS)


# ---------------------------------------------------------------------------------------------- trajectories
def trajectory(names: list[str], rows: list[tuple[list[float], ...]], effort: bool = False) -> Any:
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    msg = JointTrajectory()
    msg.joint_names = list(names)
    for k, (q, qd, qdd) in enumerate(rows):
        point = JointTrajectoryPoint(time_from_start=Duration(sec=k, nanosec=5))
        point.positions, point.velocities = float_array(np.array(q)), float_array(np.array(qd))
        point.accelerations = float_array(np.array(qdd))
        if effort:
            point.effort = float_array(np.full(len(names), 7.5))
        msg.points.append(point)
    return msg


def test_a_trajectory_comes_back_with_every_points_effort_filled_in(arm, arm_model, restore):
    rng = np.random.default_rng(3)
    names = ["gripper", "joint2", "joint1"]  # shuffled, with a joint the model does not have
    rows = [tuple([0.02, *rng.uniform(-2, 2, 2)] for _ in range(3)) for _ in range(6)]
    for terms, given in ((list(TERMS), False), (["gravity"], True)):
        assert all(r.successful for r in arm.set(command_terms=terms))
        before = len(arm.trajectories)
        msg = trajectory(names, rows, effort=given)
        arm.trajectory_pub.publish(msg)
        arm.probe.spin_until(
            lambda n=before: len(arm.trajectories) > n, what="the annotated trajectory", process=arm.process
        )
        out = arm.trajectories[-1]
        assert list(out.joint_names) == names and len(out.points) == len(rows)
        for k, (point, (q, qd, qdd)) in enumerate(zip(out.points, rows)):
            expected = commanded(arm_model, ["joint2", "joint1"], [q[2], q[1]], [qd[2], qd[1]], [qdd[2], qdd[1]], terms)
            assert np.allclose(point.effort[1:], expected, atol=TOL, rtol=0), k
            assert point.effort[0] == (7.5 if given else 0.0)  # not a model joint: kept, or 0
            assert list(point.positions) == q and list(point.accelerations) == qdd
            assert (point.time_from_start.sec, point.time_from_start.nanosec) == (k, 5)


def test_a_trajectory_without_accelerations_is_rejected_not_taken_as_zero(arm):
    before, bad_before = len(arm.trajectories), arm.log_count("rejected a joint_trajectory message")
    bad = trajectory(JOINTS, [([0.1, 0.2], [0.0, 0.0], [0.5, 0.5]), ([0.1, 0.2], [0.0, 0.0], [0.5, 0.5])])
    bad.points[1].accelerations = float_array(np.zeros(0))
    arm.trajectory_pub.publish(bad)
    good = trajectory(JOINTS, [([0.3, 0.1], [0.0, 0.0], [0.0, 0.0])])
    arm.trajectory_pub.publish(good)
    arm.probe.spin_until(lambda: len(arm.trajectories) > before, what="the good trajectory", process=arm.process)
    arm.probe.spin_for(0.3)
    assert len(arm.trajectories) == before + 1 and len(arm.trajectories[-1].points) == 1  # the bad one: nothing
    arm.probe.spin_until(
        lambda: arm.log_count("rejected a joint_trajectory message") > bad_before,
        what="the warning",
        process=arm.process,
    )
    assert "point 1 has 0 accelerations for 2 joint names" in arm.process.output()
    status = arm.status()
    assert int(status["trajectories rejected"]) >= 1 and "accelerations" in status["last trajectory rejection"]


# ---------------------------------------------------------------------------------------------- input timeout
def publish_and_wait(arm: SimWire, msg: Any) -> None:
    """Publish one input, wait for its outputs and for the node to count it as input (status "ok")."""
    arm.pub.publish(msg)
    stamp = msg.header.stamp.sec * NS + msg.header.stamp.nanosec
    arm.probe.spin_until(
        lambda: arm._by_stamp("torques", stamp) is not None, what="the input's outputs", process=arm.process
    )
    arm.probe.spin_until(lambda: arm.status()["input timeout"].startswith("ok"), what="input seen", process=arm.process)


def effort_after(arm: SimWire, start: int) -> list[list[float]]:
    return [list(m.data) for m in arm.boxes["effort"][start:]]


def timed_out_at(arm: SimWire, arm_model: RobotModel, q: list[float], policy: str) -> tuple[int, list[float]]:
    """Feed one input at the current sim time, move the clock to just before the timeout (nothing may happen),
    then to timeout + one period (the policy must be on): the index of its first message and the input's τ."""
    assert all(r.successful for r in arm.set(timeout_policy=policy))
    start_ns = arm.sim_ns + 10 * NS
    arm.set_clock(start_ns)  # 10 s without input on the node's clock: it may time out here, and recover below
    tau = commanded(arm_model, arm.joints, q, [0.7, -0.2], [1.0, 0.5])
    publish_and_wait(arm, arm.state(JOINTS, q, [0.7, -0.2], [1.0, 0.5], stamp_ns=start_ns))
    after_input = len(arm.boxes["effort"])
    assert np.allclose(arm.boxes["effort"][-1].data, tau, atol=TOL, rtol=0)
    arm.set_clock(start_ns + int(0.9 * TIMEOUT * NS))
    assert arm.status()["input timeout"].startswith("ok")
    assert effort_after(arm, after_input) == []  # not before input_timeout
    warnings = arm.log_count("no valid joint_states input for")
    arm.set_clock(start_ns + int((TIMEOUT + PERIOD) * NS))  # by input_timeout + one period, on the node's clock
    arm.probe.spin_until(
        lambda: arm.status()["input timeout"].startswith("timed out"), what="the timeout", process=arm.process
    )
    assert arm.log_count("no valid joint_states input for") == warnings + 1
    return after_input, list(tau)


@pytest.mark.parametrize("policy", ["gravity", "zero", "hold"])
def test_when_the_input_stops_the_policy_applies_within_timeout_plus_one_period_and_ends_with_the_next_input(
    arm, arm_model, policy, restore
):
    q = [0.6, -1.1]
    after_input, tau = timed_out_at(arm, arm_model, q, policy)
    arm.probe.spin_until(
        lambda: len(arm.boxes["effort"]) >= after_input + 3, what="the policy's commands", process=arm.process
    )
    expected = {
        "gravity": commanded(arm_model, arm.joints, q, [0, 0], [0, 0], ["gravity"]),
        "zero": np.zeros(2),
        "hold": np.array(tau),
    }[policy]
    for command in effort_after(arm, after_input):  # republished every period while the input is missing
        assert np.allclose(command, expected, atol=TOL, rtol=0)
    status = arm.status()
    assert status["_level"] == "1" and f"timeout_policy {policy}" in status["_message"]
    timeouts = int(status["input timeouts"])
    # the next valid input: its τ goes out, the policy ends, said once
    back = arm.log_count("joint_states input is back")
    q2 = [0.1, 0.3]
    publish_and_wait(arm, arm.state(JOINTS, q2, [0.0, 0.0], [0.0, 0.0], stamp_ns=arm.sim_ns))
    tau2 = commanded(arm_model, arm.joints, q2, [0.0, 0.0], [0.0, 0.0])
    commands = effort_after(arm, after_input)
    first = next(k for k, c in enumerate(commands) if np.allclose(c, tau2, atol=TOL, rtol=0))
    assert commands[first + 1 :] == []  # nothing of the policy after the input's command
    assert arm.log_count("joint_states input is back") == back + 1
    assert int(arm.status()["input timeouts"]) == timeouts


def test_the_stop_policy_publishes_nothing(arm, arm_model, restore):
    after_input, _ = timed_out_at(arm, arm_model, [0.2, 0.2], "stop")
    arm.status()  # one more diagnostics period, timed out all along
    assert effort_after(arm, after_input) == []
    publish_and_wait(arm, arm.state(JOINTS, [0.2, 0.2], [0.0, 0.0], [0.0, 0.0], stamp_ns=arm.sim_ns))


def test_the_policy_applies_once_at_shutdown(ros_env, probe, arm_model):
    args = [
        "--params-file",
        ARM_PARAMS,
        "-p",
        "input_timeout:=30.0",
        "-p",
        "timeout_policy:=gravity",
        "-r",
        "__ns:=/shutdown",
    ]
    process = start_node(ros_env, "shutdown_policy", args)
    try:
        wire = Wire(probe, process, "/shutdown", JOINTS)
        wire.connect()
        q = [0.9, -0.4]
        out = wire.send(wire.state(JOINTS, q, [0.5, 0.5], [1.0, 1.0]))
        assert np.allclose(out.effort, commanded(arm_model, JOINTS, q, [0.5, 0.5], [1.0, 1.0]), atol=TOL, rtol=0)
        count = len(wire.boxes["effort"])
        code, _ = process.signal_and_wait(signal.SIGINT)
        assert code == 0
        probe.spin_until(lambda: len(wire.boxes["effort"]) > count, what="the shutdown command")
        probe.spin_for(0.2)
        assert effort_after(wire, count) == [list(commanded(arm_model, JOINTS, q, [0, 0], [0, 0], ["gravity"]))]
        assert process.output().count("stopping: effort_commands carry gravity at the last position") == 1
    finally:
        process.stop()
