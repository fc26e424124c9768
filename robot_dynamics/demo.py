"""`robot-dynamics demo`: the node on the two-link arm, fed a built-in trajectory over DDS; live terms, then a PNG.

What it does, in the order a newcomer sees it:
1. starts `inverse_dynamics_node --ros-args --params-file config/two_link_arm_node.yaml` as its own process, in
   the namespace /robot_dynamics_demo, with DDS discovery kept on this machine;
2. publishes the built-in smooth trajectory (robot_dynamics.trajectory.SineTrajectory, exact q̇ and q̈) as
   sensor_msgs/JointState with effort = q̈ — the node's `acceleration_source: message` convention;
3. receives effort_commands, ~/torques and the term topics, and shows them live in the terminal;
4. writes the PNG plot of the terms (plots.plot_terms), checks the node's τ against the core computed in this
   process, prints the node's last diagnostics, and stops the node with SIGINT (as Ctrl-C or `ros2 launch` would).

The demo's topics live under /robot_dynamics_demo, so even on a robot's ROS_DOMAIN_ID it never publishes to a real
/joint_states or controller. `--offline` keeps the old ROS-free path: the same terms computed in-process.

This module is the subcommand and the offline path; the live one (the node started, the demo's DDS client) is
`demo_live`, the terminal table both print is `demo_table`.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from robot_dynamics.cli import positive_float
from robot_dynamics.files import writable_path

if TYPE_CHECKING:  # imported where they are used, so that `robot-dynamics --help` needs neither numpy nor numba
    from robot_dynamics.model import RobotModel


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `demo` subcommand."""
    p = subparsers.add_parser(
        "demo",
        help="run the node on the two-link arm with a built-in trajectory over DDS: live terms, then a PNG",
        description="Start inverse_dynamics_node, feed it the built-in trajectory as JointState (effort = q̈) over "
        "DDS, show τ and its terms live, write the plot. --offline computes the same without ROS.",
    )
    p.add_argument("--model", default=None, help="URDF or DH file instead of the two-link arm (passed as model_file)")
    p.add_argument("--base-link", default=None, help="URDF chain start (with --model)")
    p.add_argument("--tip-link", default=None, help="URDF chain end (with --model)")
    p.add_argument("--duration", type=positive_float, default=4.0, help="seconds of trajectory (default 4)")
    p.add_argument("--rate", type=positive_float, default=100.0, help="JointState messages per second (default 100)")
    p.add_argument(
        "--plot",
        default=None,
        help="PNG file to write (default <model>_terms.png: two_link_terms.png, "
        "panda_terms.png for --model panda.urdf)",
    )
    p.add_argument("--offline", action="store_true", help="no ROS: compute the terms in this process (the core only)")
    p.add_argument(
        "--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else a free one)"
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """The `demo` subcommand: the plot's folder is checked before anything starts."""
    args.plot = args.plot or default_plot(args.model)
    writable_path(args.plot, "plot")
    model = demo_model(args)  # live too: the node's numbers are checked against this process's
    if args.offline:
        return run_offline(args, model)
    from robot_dynamics.demo_live import run_live

    return run_live(args, model)


def default_plot(model: str | None) -> str:
    """The plot's name follows the model: <file stem>_terms.png, two_link_terms.png for the built-in arm."""
    return "two_link_terms.png" if model is None else f"{Path(model).stem}_terms.png"


def demo_model(args: argparse.Namespace) -> RobotModel:
    """The two-link arm, or --model (its chain between --base-link and --tip-link for a URDF)."""
    from robot_dynamics.sources import default_model_path, load_model

    if args.model is None:
        return load_model(default_model_path())
    is_urdf = Path(args.model).suffix.lower() not in (".yaml", ".yml")
    return load_model(
        args.model, base_link=args.base_link if is_urdf else None, tip_link=args.tip_link if is_urdf else None
    )


def run_offline(args: argparse.Namespace, model: RobotModel) -> int:
    """Compute the batch of terms in-process (no ROS) and write the plot."""
    from robot_dynamics.demo_table import print_table
    from robot_dynamics.plots import plot_terms
    from robot_dynamics.trajectory import SineTrajectory

    samples = SineTrajectory.default(model.dof).sample(args.duration, args.rate)
    terms = model.inverse_dynamics(samples.q, samples.qd, samples.qdd)
    print(model.describe())
    print_table(model, samples.t, samples.q, terms, every=max(1, int(args.rate / 2)))
    out = plot_terms(args.plot, samples.t, terms, model.joint_names, q=samples.q, title=model.describe())
    print(f"wrote {Path(out).resolve()}")
    return 0
