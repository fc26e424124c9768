"""`robot-dynamics demo`: the two-link arm (or any model) along the built-in trajectory — torques, terms, a PNG."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from robot_dynamics.model import RobotModel, Terms
from robot_dynamics.plots import plot_terms
from robot_dynamics.sources import default_model_path, load_model
from robot_dynamics.trajectory import SineTrajectory


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `demo` subcommand."""
    p = subparsers.add_parser("demo", help="compute torques and terms along a built-in trajectory and plot them")
    p.add_argument("--model", default=str(default_model_path()), help="URDF or DH file (default: the lecture's two-link arm)")
    p.add_argument("--duration", type=float, default=4.0, help="seconds of trajectory (default 4)")
    p.add_argument("--rate", type=float, default=100.0, help="samples per second (default 100)")
    p.add_argument("--plot", default="two_link_terms.png", help="PNG file to write (default two_link_terms.png)")
    p.set_defaults(run=run_offline)


def print_table(model: RobotModel, t: np.ndarray, q: np.ndarray, terms: Terms, every: int) -> None:
    """A fixed-width table: per sample and joint, q and τ with its inertia, Coriolis and gravity terms."""
    print(f"{'t (s)':>6} {'joint':>8} {'q':>8} {'τ':>10} {'inertia':>10} {'coriolis':>10} {'gravity':>10}")
    for i in range(0, len(t), every):
        for k, name in enumerate(model.joint_names):
            print(
                f"{t[i]:6.2f} {name:>8} {q[i, k]:8.3f} {terms.total[i, k]:10.4f} {terms.inertia[i, k]:10.4f} "
                f"{terms.coriolis[i, k]:10.4f} {terms.gravity[i, k]:10.4f}"
            )


def run_offline(args: argparse.Namespace) -> int:
    """Compute the batch of terms in-process (no ROS) and write the plot."""
    model = load_model(args.model)
    samples = SineTrajectory.default(model.dof).sample(args.duration, args.rate)
    terms = model.inverse_dynamics(samples.q, samples.qd, samples.qdd)
    print(model.describe())
    print_table(model, samples.t, samples.q, terms, every=max(1, int(args.rate / 2)))
    out = plot_terms(args.plot, samples.t, terms, model.joint_names, q=samples.q, title=model.describe())
    print(f"wrote {Path(out).resolve()}")
    return 0
