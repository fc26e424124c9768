"""QoS the ROS 2 way: rclpy's qos_overrides parameters change the node's input and outputs (over real DDS)."""

from __future__ import annotations

import pytest
from conftest_ros import CONFIG, Probe, ros_context, ros_env  # noqa: F401 (fixtures)

from robot_dynamics.ros.messages import joint_state_from_arrays

ARM_PARAMS = str(CONFIG / "two_link_arm_node.yaml")


def best_effort(depth: int = 10):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.BEST_EFFORT)


@pytest.mark.parametrize("override", [True, False])
def test_a_best_effort_publisher_reaches_the_node_only_with_a_qos_override(ros_env, ros_context, override):
    """A best-effort publisher never matches a reliable subscription (ROS 2 semantics), so it is heard only when
    qos_overrides./joint_states.subscription.reliability makes the node's input best effort."""
    from std_msgs.msg import Float64MultiArray

    args = ["--params-file", ARM_PARAMS, "-r", "__ns:=/qos"]
    if override:
        args += ["-p", "qos_overrides./qos/joint_states.subscription.reliability:=best_effort"]
    probe = Probe(ros_context, name=f"qos_probe_{int(override)}")
    process = ros_env.node(f"qos_{override}", args).start()
    try:
        received = probe.collect(Float64MultiArray, "/qos/effort_commands")
        pub = probe.publisher(type(joint_state_from_arrays([], [], [])), "/qos/joint_states", best_effort())
        probe.wait_for_publishers("/qos/effort_commands", process=process)
        values = probe.get_parameters(
            "/qos/inverse_dynamics", ["qos_overrides./qos/joint_states.subscription.reliability"]
        )
        assert values == {
            "qos_overrides./qos/joint_states.subscription.reliability": "best_effort" if override else "reliable"
        }
        if override:
            probe.wait_for_match(pub, process=process)
            msg = joint_state_from_arrays(["joint1", "joint2"], [0.1, 0.2], [0.0, 0.0], [0.0, 0.0], stamp_ns=1)

            def answered() -> bool:
                pub.publish(msg)
                probe.spin_for(0.1)
                return bool(received)

            probe.spin_until(answered, what="an answer to the best-effort input", process=process)
        else:
            probe.spin_for(1.0)
            assert pub.get_subscription_count() == 0, "a reliable subscription matched a best-effort publisher"
            assert not received
    finally:
        process.stop()
        probe.close()


def test_a_bad_qos_override_is_one_line_and_exit_code_2(ros_env):
    process = ros_env.node(
        "qos_bad",
        ["--params-file", ARM_PARAMS, "-p", "qos_overrides./joint_states.subscription.reliability:=sometimes"],
    ).start()
    code = process.process.wait(timeout=30)
    output = process.output().strip()
    process.stop()
    assert code == 2, output
    lines = [line for line in output.splitlines() if "error" in line]
    assert len(lines) == 1 and "qos_overrides" in lines[0] and "/joint_states" in lines[0], output
