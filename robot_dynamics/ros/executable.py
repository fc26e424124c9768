"""`inverse_dynamics_node`, the executable: `--help` (every parameter with its default, every topic) is answered
without loading rclpy, numpy or numba; anything else starts the node (robot_dynamics.ros.node.main) with the
kernels compiled ahead of time when the install built them (robot_dynamics/dynamics/kernels/ahead.py)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

EXECUTABLE = "inverse_dynamics_node"


def topics_help() -> str:
    from robot_dynamics.feedforward.outputs import INPUT_TOPIC, JOINT_TRAJECTORY, OUTPUTS, TRAJECTORY_INPUT_TOPIC

    trajectory = (
        f"  {TRAJECTORY_INPUT_TOPIC} (input)  [{JOINT_TRAJECTORY}]: points with positions, velocities "
        "and accelerations for every model joint"
    )
    lines = [
        f"  {INPUT_TOPIC} (input)  [sensor_msgs/msg/JointState]: q, q̇ (and q̈ in effort: acceleration_source)",
        trajectory,
    ]
    lines += [f"  {o.topic}  [{o.msgtype}, {o.when.value}]: {o.content}" for o in OUTPUTS]
    return "\n".join(lines)


def parser() -> argparse.ArgumentParser:
    from robot_dynamics.ros.parameters import help_text

    return argparse.ArgumentParser(
        prog=EXECUTABLE,
        description="Feedforward joint torques (Lagrange–Euler): joint_states in, effort_commands and per-term "
        "topics out. Configure with --ros-args --params-file FILE / -p name:=value / -r from:=to.",
        epilog=f"topics:\n{topics_help()}\nparameters (name = default):\n{help_text()}\n"
        "  qos_overrides./<topic>.<publisher|subscription>.<policy>  [read-only]\n"
        "      rclpy's QoS overrides for the inputs and every output (default: reliable, keep-last 10, volatile).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def wants_help(argv: Sequence[str]) -> bool:
    """-h or --help among the executable's own arguments (those before --ros-args)."""
    own = list(argv[1:])
    if "--ros-args" in own:
        own = own[: own.index("--ros-args")]
    return "-h" in own or "--help" in own


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else argv)
    if wants_help(argv):
        parser().print_help()
        return 0
    from robot_dynamics.dynamics.kernels import ahead

    ahead.choose()  # before any model exists: the node's kernels compiled ahead, if installed (no numba to import)
    from robot_dynamics.ros.node import main as run_node

    return run_node(argv)


if __name__ == "__main__":
    sys.exit(main())
