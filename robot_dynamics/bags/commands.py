"""The bag and inspection subcommands of `robot-dynamics`: replay, record, process, inspect.

Each tool's module is imported only when its subcommand runs, so `robot-dynamics --help` and the offline tools
start without rclpy's start-up cost, and a missing rclpy breaks only the tools that need it.
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable

from robot_dynamics.cli import positive_float

DEFAULT_TOPIC = "/joint_states"
DEFAULT_NODE = "/inverse_dynamics"
STORAGES = ("mcap", "sqlite3")


def _lazy(module: str) -> Callable[[argparse.Namespace], int]:
    def run(args: argparse.Namespace) -> int:
        return int(importlib.import_module(f"robot_dynamics.bags.{module}").run(args))

    return run


def _non_negative(value: str) -> float:
    x = float(value)
    if not x >= 0.0:
        raise argparse.ArgumentTypeError(f"must be ≥ 0, got {value}")
    return x


def _remap(value: str) -> tuple[str, str]:
    source, sep, target = value.partition(":=")
    if not sep or not source or not target:
        raise argparse.ArgumentTypeError(f"expected FROM:=TO, got {value!r}")
    return source, target


def add_node_arguments(p: argparse.ArgumentParser, *, trajectories: bool = False) -> None:
    """How the node is configured, for the tools that stand in for it offline (`process`; `annotate`, which takes
    `trajectories`): the model file, the params file, and a flag for each parameter declared with one."""
    from robot_dynamics.ros.parameters import DECLARATIONS

    p.add_argument(
        "--model", metavar="FILE", help="URDF or DH (.yaml) file (or package://...); else model_file from --params"
    )
    p.add_argument("--params", metavar="FILE", help="the node's ROS 2 parameters file (the flags below override it)")
    for d in DECLARATIONS:
        flag = d.flag
        if flag is None or (trajectories and not flag.trajectories):
            continue
        text = f"{flag.help} [the parameter {d.name}]"
        if flag.switch is not None:
            p.add_argument(flag.option, dest=_dest(d.name), action="store_const", const=flag.switch, help=text)
        else:
            p.add_argument(
                flag.option,
                dest=_dest(d.name),
                type=_FLAG_TYPES[d.type],
                choices=d.choices or None,
                metavar=flag.metavar,
                help=text,
            )
    p.add_argument(
        "--node",
        default=DEFAULT_NODE,
        metavar="NAME",
        help=f"the node's name: its section of --params, and its output topics' names (default {DEFAULT_NODE})",
    )


def flagged_parameters(args: argparse.Namespace) -> dict[str, object]:
    """Parameter name → value, for the flags of `add_node_arguments` that were given."""
    return {
        name[len(_FLAG_DEST) :]: value
        for name, value in vars(args).items()
        if name.startswith(_FLAG_DEST) and value is not None
    }


_FLAG_DEST = "parameter:"


def _dest(name: str) -> str:
    return _FLAG_DEST + name


def comma_list(text: str) -> tuple[str, ...]:
    """'gravity, friction' → ('gravity', 'friction'): a list option as the command line writes it."""
    return tuple(item.strip() for item in text.split(","))


# A flag's argument as its parameter's type (the value is then checked against the declaration, as a params file's).
_FLAG_TYPES: dict[str, Callable[[str], object]] = {"string": str, "double": float, "string_array": comma_list}


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add replay, record, process and inspect."""
    _add_replay(subparsers)
    _add_record(subparsers)
    _add_process(subparsers)
    _add_inspect(subparsers)


def _add_replay(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "replay",
        help="publish a bag's messages with their recorded timing (like `ros2 bag play`)",
        description="Publish the messages of a bag's topics over ROS 2 with their recorded timing, scaled by --rate. "
        "Stops at the end (or never, with --loop) and on Ctrl-C.",
    )
    p.add_argument("bag", metavar="BAG", help="rosbag2 directory (mcap or sqlite3), or a .mcap/.db3 file")
    p.add_argument(
        "--topic",
        action="append",
        metavar="TOPIC",
        help=f"a topic to publish; repeat for more (default {DEFAULT_TOPIC})",
    )
    p.add_argument(
        "--rate", type=positive_float, default=1.0, metavar="R", help="playback speed factor (default 1: as recorded)"
    )
    p.add_argument("--loop", action="store_true", help="start again at the end, until Ctrl-C")
    p.add_argument("--start", type=_non_negative, default=0.0, metavar="S", help="skip the first S seconds of the bag")
    p.add_argument(
        "--clock",
        nargs="?",
        type=positive_float,
        const=40.0,
        default=None,
        metavar="HZ",
        help="also publish /clock (bag time) at HZ (default 40), for nodes with use_sim_time",
    )
    p.add_argument(
        "--remap", action="append", type=_remap, default=[], metavar="FROM:=TO", help="publish topic FROM as TO"
    )
    p.add_argument(
        "--wait-for-subscribers",
        type=_non_negative,
        default=0.0,
        metavar="S",
        help="before starting, wait up to S seconds until every topic has a subscriber",
    )
    p.add_argument(
        "--delay", type=_non_negative, default=0.0, metavar="S", help="sleep S seconds before the first message"
    )
    p.set_defaults(run=_lazy("replay"))


def _add_record(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "record",
        help="record topics into a rosbag2 until Ctrl-C (like `ros2 bag record`)",
        description="Record topics of any message type into a new rosbag2. Topics that do not exist yet are "
        "subscribed when they appear. Ctrl-C (or SIGTERM) stops: everything received is written and the bag is closed.",
    )
    p.add_argument("topics", nargs="*", metavar="TOPIC", help="topics to record")
    p.add_argument("-o", "--output", required=True, metavar="BAG", help="the bag directory to create")
    p.add_argument("-a", "--all", action="store_true", help="record every topic (except /rosout and /parameter_events)")
    p.add_argument("-s", "--storage", choices=STORAGES, default="mcap", help="storage format (default mcap, as Jazzy)")
    p.add_argument("--duration", type=positive_float, default=None, metavar="S", help="stop after S seconds")
    p.set_defaults(run=_lazy("record"))


def _add_process(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "process",
        help="compute every message's torques and terms offline: an output bag, CSV and plot",
        description="Compute τ and its terms for every JointState of a bag, in batches, with the node's model, "
        "checks and acceleration source; write a bag with the node's output topics and types, and optionally a "
        "CSV (one row per message) and a PNG (one panel per joint). Messages the node would reject are rejected "
        "here too and counted by reason. Node parameters come from --params (the node's parameters file) and the "
        "flags below.",
    )
    p.add_argument("bag", metavar="BAG", help="rosbag2 directory (mcap or sqlite3), or a .mcap/.db3 file")
    add_node_arguments(p)
    p.add_argument("--topic", default=DEFAULT_TOPIC, help=f"input JointState topic (default {DEFAULT_TOPIC})")
    p.add_argument(
        "--trajectory-topic",
        action="append",
        metavar="TOPIC",
        help="a JointTrajectory topic to annotate (repeat for more; default: every one in the bag)",
    )
    p.add_argument("-o", "--output", required=True, metavar="OUT_BAG", help="the output bag directory to create")
    p.add_argument(
        "-s",
        "--storage",
        choices=STORAGES,
        default="mcap",
        help="output storage format (default mcap, as Jazzy's ros2 bag; sqlite3 writes several times slower)",
    )
    p.add_argument("--csv", metavar="FILE", help="also write one CSV row per processed message")
    p.add_argument("--plot", metavar="FILE.png", help="also plot q, τ and its terms per joint")
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="show a progress bar (default: when stderr is a terminal)",
    )
    p.add_argument(
        "--batch-size",
        type=int,
        default=16384,
        metavar="N",
        help="messages per batch (default 16384; smaller: less memory, a quicker Ctrl-C, slower)",
    )
    p.set_defaults(run=_lazy("process"))


def _add_inspect(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "inspect",
        help="a live terminal table of the node's per-joint terms, τ and input rate",
        description="Subscribe to the node's outputs and show, per joint, q, q̇, τ and each term, with the input "
        "rate and the node's status from /diagnostics. Ctrl-C quits.",
    )
    p.add_argument(
        "--namespace",
        default=DEFAULT_NODE,
        metavar="NS",
        help=f"the node's private namespace, where torques/inertia/... are (default {DEFAULT_NODE})",
    )
    p.add_argument(
        "--refresh", type=positive_float, default=4.0, metavar="HZ", help="screen updates per second (default 4)"
    )
    p.add_argument("--once", action="store_true", help="print one table when every term has arrived, then exit")
    p.add_argument("--timeout", type=positive_float, default=None, metavar="S", help="give up after S seconds (exit 1)")
    p.set_defaults(run=_lazy("inspect"))
