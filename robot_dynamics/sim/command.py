"""`robot-dynamics sim`: the node beside a MuJoCo-simulated robot's controller, case by case, with the error table.

This module imports neither mujoco nor rclpy until the command runs, so `robot-dynamics` works without them.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from robot_dynamics.errors import ModelError
from robot_dynamics.sim.signals import StopSignals, raise_if_stopped

DEFAULT_CASES = "pd,gravity,full,mismatch"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `sim` subcommand."""
    from robot_dynamics.cli import positive_float

    p = subparsers.add_parser(
        "sim",
        help="a MuJoCo-simulated robot tracking a trajectory with PD, PD + gravity, PD + the node's feedforward",
        description="Step a MuJoCo model of the robot at 1 kHz with a joint-space PD controller that adds the "
        "feedforward of inverse_dynamics_node (started here, over DDS); compare the tracking errors case by case. "
        "No MODEL: the lecture's two-link arm. All topics live under --namespace.",
    )
    p.add_argument(
        "model", nargs="?", default=None, metavar="MODEL", help="URDF or DH file (default: the two-link arm)"
    )
    p.add_argument("--base-link", default=None, help="URDF chain start")
    p.add_argument("--tip-link", default=None, help="URDF chain end")
    p.add_argument(
        "--sim-model",
        choices=("auto", "urdf", "mjcf"),
        default="auto",
        help="what MuJoCo simulates: the URDF itself, or the model's MJCF export (auto: urdf for URDFs)",
    )
    p.add_argument(
        "--node-params",
        default=None,
        metavar="YAML",
        help="the node's params file (default the two-link arm's; MODEL overrides its model_file)",
    )
    p.add_argument(
        "--external-node",
        action="store_true",
        help="do not start a node: one runs already, remapped as printed at the start",
    )
    p.add_argument(
        "--mode",
        choices=("lockstep", "free"),
        default="lockstep",
        help="lockstep: a step waits for its feedforward (sim time, deterministic); free: wall-clock rate",
    )
    p.add_argument("--cases", default=DEFAULT_CASES, help=f"comma-separated, any of {DEFAULT_CASES} (default all)")
    p.add_argument("--duration", type=positive_float, default=2.0, help="seconds of trajectory (default 2)")
    p.add_argument("--rate", type=positive_float, default=1000.0, help="simulation and control rate, Hz (default 1000)")
    p.add_argument(
        "--bandwidth",
        type=float,
        default=20.0,
        help="PD gains critically damped at this many rad/s per joint, from D(q_d(0)) (default 20)",
    )
    p.add_argument("--damping-ratio", type=float, default=1.0, help="ζ of those gains (default 1)")
    p.add_argument("--kp", type=float, nargs="+", default=None, help="explicit stiffness: 1 value or one per joint")
    p.add_argument("--kd", type=float, nargs="+", default=None, help="explicit damping: 1 value or one per joint")
    p.add_argument(
        "--mass-scale",
        type=float,
        default=None,
        help="the mismatch case: every simulated link's mass and inertia × this (default 1.1)",
    )
    p.add_argument(
        "--payload",
        type=float,
        default=None,
        metavar="KG",
        help="the mismatch case: a payload (a 5 cm ball) at the tip the node does not know about",
    )
    p.add_argument(
        "--payload-com",
        type=float,
        nargs=3,
        default=(0.0, 0.0, 0.0),
        metavar=("X", "Y", "Z"),
        help="its centre in the tip frame, m",
    )
    p.add_argument("--trajectory", default=None, metavar="BAG", help="desired JointStates (effort = q̈) from a bag")
    p.add_argument("--trajectory-topic", default=None, help="the bag's JointState topic (if it has several)")
    p.add_argument(
        "--timeout",
        type=positive_float,
        default=0.25,
        help="s: the longest a step waits for its feedforward, and holds the last one (default 0.25)",
    )
    p.add_argument("--integrator", choices=("euler", "rk4", "implicitfast"), default="euler", help="MuJoCo's")
    p.add_argument(
        "--namespace", default="/robot_dynamics_sim", help="where every topic lives (default /robot_dynamics_sim)"
    )
    p.add_argument("--joint-states-topic", default="joint_states", help="measured state out")
    p.add_argument("--clock-topic", default="clock", help="sim time out (the node is remapped to it)")
    p.add_argument("--desired-topic", default="desired_joint_states", help="desired state out, to the node")
    p.add_argument("--commands-topic", default="effort_controller/commands", help="the node's effort_commands")
    p.add_argument("--node-name", default="inverse_dynamics", help="the node's name (its ~/torques, ~/gravity)")
    p.add_argument("--plot", default="sim_tracking.png", help="PNG to write (default sim_tracking.png)")
    p.add_argument("--csv", default="sim_tracking.csv", help="CSV to write (default sim_tracking.csv)")
    p.add_argument("--no-files", action="store_true", help="write neither the PNG nor the CSV")
    p.add_argument("--export-mjcf", default=None, metavar="FILE", help="write the model's MJCF export and exit")
    p.add_argument(
        "--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else a free one)"
    )
    p.set_defaults(run=run)


def config_from(args: argparse.Namespace):  # -> SimConfig (sim imports are deferred)
    from robot_dynamics.files import writable_path
    from robot_dynamics.sim.bridge import Topics
    from robot_dynamics.sim.robot import Mismatch, Payload
    from robot_dynamics.sim.session import DEFAULT_PARAMS, GainChoice, SimConfig, case
    from robot_dynamics.sources import default_model_path

    if not args.no_files:
        writable_path(args.plot, "plot")
        writable_path(args.csv, "CSV")
    names = [n.strip() for n in args.cases.split(",") if n.strip()]
    if not names or len(set(names)) != len(names):
        raise ModelError(f"--cases needs distinct case names, got {args.cases!r}")
    payload = None
    if args.payload is not None:
        if not args.payload > 0:
            raise ModelError(f"--payload must be a mass > 0 kg, got {args.payload:g}")
        payload = Payload(args.payload, tuple(args.payload_com))
    scale = args.mass_scale if args.mass_scale is not None else (1.0 if payload is not None else 1.1)
    mismatch = Mismatch(payload, scale) if args.mass_scale is not None or payload is not None else None
    topics = Topics(
        args.namespace,
        args.joint_states_topic,
        args.clock_topic,
        args.desired_topic,
        args.commands_topic,
        args.node_name,
    )
    if not args.namespace.startswith("/"):
        raise ModelError(f"--namespace must be absolute (start with /), got {args.namespace!r}")
    return SimConfig(
        model_path=Path(args.model) if args.model else default_model_path(),
        base_link=args.base_link,
        tip_link=args.tip_link,
        sim_model=args.sim_model,
        node_params=Path(args.node_params) if args.node_params else DEFAULT_PARAMS,
        cases=tuple(case(n, args.mode, mismatch) for n in names),
        duration=args.duration,
        rate=args.rate,
        gains=GainChoice(args.bandwidth, args.damping_ratio, _tuple(args.kp), _tuple(args.kd)),
        trajectory=Path(args.trajectory) if args.trajectory else None,
        trajectory_topic=args.trajectory_topic,
        timeout=args.timeout,
        integrator=args.integrator,
        topics=topics,
        start_node=not args.external_node,
    )


def _tuple(values: list[float] | None) -> tuple[float, ...] | None:
    return None if values is None else tuple(values)


def run(args: argparse.Namespace) -> int:
    """Check everything, then run the comparison; exit 1 when feedforward was lost or the node failed."""
    try:
        import mujoco  # noqa: F401
    except ModuleNotFoundError:
        raise ModelError("the simulation needs MuJoCo: pip install mujoco (or robot_dynamics[sim])") from None
    config = config_from(args)
    from robot_dynamics.sim import session

    prepared = session.prepare(config)
    if args.export_mjcf:
        from robot_dynamics.files import writable_path
        from robot_dynamics.sim.mjcf import export_mjcf

        path = writable_path(args.export_mjcf, "MJCF file")
        path.write_text(export_mjcf(prepared.model, timestep=1.0 / config.rate))
        print(f"wrote {path.resolve()}")
        return 0
    with StopSignals():
        return _run_live(args, prepared)


def _run_live(args: argparse.Namespace, prepared) -> int:
    from robot_dynamics.ros.processes import local_ros
    from robot_dynamics.sim import report, session

    config = prepared.config
    model, robot = prepared.model, prepared.robots[None]
    with local_ros(args.domain_id, "robot_dynamics_sim_") as ros:
        print(f"robot-dynamics sim: {model.describe()}")
        print(f"  simulated robot: {robot.describe()}, MuJoCo {_mujoco_version()}")
        print(f"  controller: {_gains_text(config, prepared)}")
        print(f"  trajectory: {prepared.desired.description}; {config.cases[0].mode}")
        if any(c.feedforward for c in config.cases):
            verb = "expecting a running" if not config.start_node else "starting"
            print(f"  {verb} inverse_dynamics_node --ros-args {' '.join(prepared.node_arguments())}")
        print(
            f"  ROS_DOMAIN_ID={ros.domain_id}, discovery on this machine only; topics under {config.topics.namespace}/"
        )
        try:
            progress = report.TerminalProgress(rate=config.rate)
            results = session.run(prepared, ros.env, ros.log_dir, progress=progress, say=progress.say)
        except RuntimeError as exc:
            raise_if_stopped()  # an error after a stop signal is the stop's doing: exit 130, not 1
            print(f"robot-dynamics sim: error: {exc}; logs in {ros.log_dir}", file=sys.stderr)
            return 1
    print()
    print(report.error_table(results, model.joint_names))
    print("\n".join(report.legend(results)))
    if not args.no_files:
        title = f"{robot.describe()}, {config.cases[0].mode}\n{_gains_text(config, prepared)}"
        png = report.write_plot(args.plot, results, model.joint_names, title)
        csv = report.write_csv(args.csv, results, model.joint_names)
        print(f"  wrote {png.resolve()} and {csv.resolve()}")
    lost = sum(r.counts.zeroed for r in results)
    if lost:
        print(
            f"robot-dynamics sim: {lost} steps ran with zero feedforward: the comparison is not valid", file=sys.stderr
        )
        return 1
    return 0


def _gains_text(config, prepared) -> str:
    g = config.gains
    if g.kp is None:
        return f"PD critically damped at {g.bandwidth:g} rad/s (ζ = {g.damping_ratio:g}): {prepared.gains.describe()}"
    return f"PD {prepared.gains.describe()}"


def _mujoco_version() -> str:
    import mujoco

    return mujoco.__version__
