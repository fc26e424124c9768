"""What a comparison prints and writes: the tracking-error table, a CSV of every step, a PNG per joint."""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

import numpy as np

from robot_dynamics.sim.controller import FeedforwardCounts
from robot_dynamics.sim.loop import Case, CaseResult

COLUMN = 21


def _cell(text: str) -> str:
    return f"{text:>{COLUMN}}"


def error_table(results: Sequence[CaseResult], joint_names: Sequence[str]) -> str:
    """Per joint and case the RMS and max of q_d − q (rad); then all joints' RMS, its ratio to PD alone's (and to
    PD + gravity's, when both ran), and how each step's feedforward came."""
    width = max(26, *(len(j) + 2 for j in joint_names))
    lines = [
        f"{'tracking error q_d − q (rad)':<{width}}" + "".join(_cell(r.case.label) for r in results),
        f"{'  RMS / max':<{width}}" + "".join(_cell("") for _ in results),
    ]
    rms, peak = [r.rms() for r in results], [r.max_abs() for r in results]
    for k, name in enumerate(joint_names):
        lines.append(f"{'  ' + name:<{width}}" + "".join(_cell(f"{a[k]:.2e} / {b[k]:.2e}") for a, b in zip(rms, peak)))
    lines.append(f"{'  all joints, RMS':<{width}}" + "".join(_cell(f"{r.rms_all():.3e}") for r in results))
    for reference in ("pd", "gravity"):
        base = next((r for r in results if r.case.name == reference and r.case.mode == results[0].case.mode), None)
        if base is None or len(results) < 2:
            continue
        label = f"  × {base.case.label}'s"
        lines.append(f"{label:<{width}}" + "".join(_cell(f"{r.rms_all() / base.rms_all():.4f}") for r in results))
    lines.append(f"{'  feedforward steps':<{width}}" + "".join(_cell(_feed(r)) for r in results))
    return "\n".join(lines)


def _feed(result: CaseResult) -> str:
    if result.case.feedforward is None:
        return "none"
    c = result.counts
    return f"{c.on_time}/{c.held}/{c.zeroed}"


def legend(results: Sequence[CaseResult]) -> list[str]:
    """What each case was (same gains, same trajectory, same start), and anything counted that is not zero."""
    out = [f"  {results[0].case.mode}; feedforward steps = on time / held (late or missing) / zero"]
    width = max(len(r.case.label) for r in results)
    for r in results:
        what = describe_case(r.case)
        if r.case.mismatch is not None:
            what += f"; the simulated robot: {r.case.mismatch.describe()}"
        out.append(f"    {r.case.label:<{width}}  {what}")
    for r in results:
        c, notes = r.counts, []
        if c.timeouts:
            notes.append(f"{c.timeouts} lockstep timeouts")
        if r.overruns:
            notes.append(f"{r.overruns} steps started more than one period late")
        if r.clamped_steps:
            notes.append(f"{r.clamped_steps} steps clamped to the effort limits")
        if notes:
            out.append(f"  {r.case.label}: {', '.join(notes)}")
    return out


def describe_case(case: Case) -> str:
    return {
        None: "PD feedback only",
        "gravity": "+ C(q_d) from the node's ~/gravity",
        "torques": "+ τ from the node's ~/torques (effort_commands' values, stamped)",
        "commands": "+ τ from the node's effort_commands (Float64MultiArray), as a forward controller takes it",
    }[case.feedforward]


def write_csv(path: str | Path, results: Sequence[CaseResult], joint_names: Sequence[str]) -> Path:
    """One row per case and step: t, then per joint q_d, q, the error, the feedforward and the applied τ."""
    columns = ["case", "mode", "t"]
    for j in joint_names:
        columns += [f"{j}_q_desired", f"{j}_q", f"{j}_error", f"{j}_feedforward", f"{j}_torque"]
    p = Path(path)
    with open(p, "w") as f:
        f.write(",".join(columns) + "\n")
        for r in results:
            block = np.stack([r.q_desired, r.q, r.error, r.feedforward, r.torque], axis=2).reshape(len(r.t), -1)
            for t, row in zip(r.t, block):
                f.write(f"{r.case.name},{r.case.mode},{t:.6f}," + ",".join(f"{v:.9g}" for v in row) + "\n")
    return p


def write_plot(path: str | Path, results: Sequence[CaseResult], joint_names: Sequence[str], title: str) -> Path:
    """Per joint: desired and actual q for every case (left), the error of every case (right)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(joint_names)
    fig, axes = plt.subplots(n, 2, figsize=(12, 1.9 * n + 1.2), sharex=True, squeeze=False)
    for k, name in enumerate(joint_names):
        left, right = axes[k]
        left.plot(results[0].t, results[0].q_desired[:, k], "k--", lw=1.2, label="desired")
        for r in results:
            left.plot(r.t, r.q[:, k], lw=0.9, label=r.case.label)
            right.plot(r.t, r.error[:, k], lw=0.9, label=r.case.label)
        left.set_ylabel(f"{name}\nq (rad)")
        right.set_ylabel("q_d − q (rad)")
        right.axhline(0.0, color="0.7", lw=0.6)
    axes[0][0].legend(fontsize=7, loc="best")
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    p = Path(path)
    fig.savefig(p, dpi=90)
    plt.close(fig)
    return p


class TerminalProgress:
    """A one-line progress report, redrawn in place on a terminal (at most 10 times a second); silent otherwise."""

    def __init__(self, out: TextIO = sys.stdout, rate: float = 1000.0) -> None:
        self.out, self.rate = out, rate
        self.tty = out.isatty()
        self._next = 0.0

    def say(self, text: str) -> None:
        """A line of its own, over the progress line if one is showing."""
        self.out.write(f"\r\x1b[K{text}\n" if self.tty else f"{text}\n")
        self.out.flush()

    def __call__(self, case: Case, step: int, steps: int, counts: FeedforwardCounts) -> None:
        now = time.monotonic()
        if not self.tty or (now < self._next and step < steps):
            return
        self._next = now + 0.1
        feed = (
            f"   feedforward on time {counts.on_time}, held {counts.held}, zero {counts.zeroed}"
            if case.feedforward
            else ""
        )
        self.out.write(f"\r  [{case.name}] t = {step / self.rate:5.2f} / {steps / self.rate:.2f} s{feed}\x1b[K")
        if step == steps:
            self.out.write("\n")
        self.out.flush()
