"""`robot-dynamics`: one command line, a subcommand per tool. Each tool module registers its own subcommand.

Building the parser imports only the tools' registration code: numpy, numba, rclpy and the rest are imported by the
subcommand that runs, so `--help` and `--version` answer at once.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from robot_dynamics.errors import ModelError

# module path → it defines register(subparsers), which adds a subparser with set_defaults(run=callable(args) -> int)
SUBCOMMAND_MODULES = (
    "robot_dynamics.demo",
    "robot_dynamics.bags.commands",
    "robot_dynamics.symbolic.cli",
    "robot_dynamics.annotate",
    "robot_dynamics.sim.command",
)


def positive_float(value: str) -> float:
    """An argparse type: a number > 0."""
    try:
        x = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {value}") from None
    if not x > 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {value}")
    return x


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every available subcommand."""
    from robot_dynamics import __version__

    parser = argparse.ArgumentParser(
        prog="robot-dynamics",
        description="Lagrange–Euler inverse dynamics: demo, bag replay/record/process, live inspection, closed forms, "
        "trajectory files annotated with efforts, a simulated robot in the loop.",
        epilog="exit codes: 0 done; 1 finished without doing its job (nothing recorded, published or received); "
        "2 an error (arguments, files, model, bag), said in one line; 130 stopped by Ctrl-C or SIGTERM before its end.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in SUBCOMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:  # a tool's own dependency is missing: say so instead of hiding the command
                raise
            continue
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run a subcommand; a ModelError or a bad file ends it with one line on stderr and exit code 2."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except ModelError as exc:
        print(f"robot-dynamics {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
