"""The model against measured torque: residuals per joint when a bag's JointStates carry measured effort, and a
warning when such a bag is read with `acceleration_source: message`, which would take that torque for q̈.

*Measured effort*: a JointState whose effort has one value per name, processed with `differentiate` or `zero`
(the joint_state_broadcaster case: effort is the torque the drives measured). The residual is measured − model,
the model's τ with every term and unclamped (what the robot should have needed), per joint: RMS, largest
magnitude and mean (a bias: an unmodelled load or friction shows there first).

*Such a bag under `message`*: effort is q̈ there, so it must agree with q̈ differentiated from the same messages'
velocities and stamps (central differences). Desired states agree to the differences' error; measured torques
do not at all — at rest q̈ is 0 while the drives hold the arm against gravity. So when the effort differs from
the differentiated q̈ by more than half the latter's RMS, on the first batch, `process` warns.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.cdr.decode import DecodedBatch
from robot_dynamics.feedforward.evaluation import BatchEvaluation
from robot_dynamics.feedforward.pipeline import FeedforwardPipeline

Matrix = NDArray[np.float64]
MISMATCH = 0.5  # effort vs differentiated q̈: RMS difference above this fraction of the latter's RMS …
FLOOR = 1e-3  # … plus this (rad/s², m/s²), so that a bag at rest with zero effort is not suspected


def measured_effort(decoded: DecodedBatch, result: BatchEvaluation, pipeline: FeedforwardPipeline) -> Matrix:
    """The accepted inputs' effort (M, n) in the output order; NaN where a message carries none for every name."""
    out = np.full((result.count, len(pipeline.joint_names)), np.nan)
    for number, group in enumerate(decoded.groups):
        names = group.layout.names
        if group.effort.shape[1] != len(names):
            continue
        rows = np.flatnonzero(result.layout == number)
        if not len(rows):
            continue
        lengths = (group.position.shape[1], group.velocity.shape[1], group.effort.shape[1])
        index = pipeline.matcher.layout(names, lengths, False).index
        if index is None:
            continue
        local = np.searchsorted(group.index, result.index[rows])  # batch position → the group's row
        out[rows] = group.effort[local][:, index[pipeline.out]]
    return out


class Residuals:
    """measured − model per joint over a run, batch by batch."""

    def __init__(self, joint_names: Sequence[str]) -> None:
        n = len(joint_names)
        self.joint_names = list(joint_names)
        self.count = np.zeros(n, dtype=np.int64)
        self.total = np.zeros(n)
        self.squares = np.zeros(n)
        self.largest = np.zeros(n)

    def add(self, measured: Matrix, model: Matrix) -> None:
        with np.errstate(over="ignore", invalid="ignore"):  # a huge torque gives an infinite RMS, said as such
            error = measured - model
            valid = np.isfinite(error)
            zeroed = np.where(valid, error, 0.0)
            self.count += valid.sum(axis=0)
            self.total += zeroed.sum(axis=0)
            self.squares += (zeroed * zeroed).sum(axis=0)
            self.largest = np.maximum(self.largest, np.abs(zeroed).max(axis=0, initial=0.0))

    @property
    def any(self) -> bool:
        return bool(self.count.any())

    def rms(self) -> Matrix:
        return np.sqrt(self.squares / np.maximum(self.count, 1))

    def mean(self) -> Matrix:
        return self.total / np.maximum(self.count, 1)

    def lines(self) -> list[str]:
        """The report: a row per joint."""
        width = max(8, *(len(j) for j in self.joint_names))
        head = f"  {'joint':<{width}} {'RMS':>11} {'max |e|':>11} {'mean':>11} {'samples':>8}"
        rows = [
            f"  {j:<{width}} {r:11.4e} {m:11.4e} {a:11.4e} {c:8d}"
            for j, r, m, a, c in zip(self.joint_names, self.rms(), self.largest, self.mean(), self.count)
        ]
        return ["residual: measured − model effort (N·m or N), every term, unclamped", head, *rows]


def effort_is_not_acceleration(result: BatchEvaluation) -> str | None:
    """With acceleration_source message: why the inputs' effort (read as q̈) looks like torque, or None."""
    if result.count < 3:
        return None
    t = result.stamp_ns.astype(np.float64) / 1e9
    dt = t[2:] - t[:-2]
    if not (dt > 0).all():
        return None
    differentiated = (result.velocity[2:] - result.velocity[:-2]) / dt[:, None]
    given = result.acceleration[1:-1]
    mismatch = float(np.sqrt(np.mean((given - differentiated) ** 2)))
    scale = float(np.sqrt(np.mean(differentiated**2)))
    if mismatch <= MISMATCH * scale + FLOOR:
        return None
    return (
        f"the JointStates' effort does not look like q̈: it differs from q̈ differentiated from their velocities "
        f"by {mismatch:.3g} RMS (that q̈ itself: {scale:.3g} RMS). Measured torques, as a joint_state_broadcaster "
        "publishes? --acceleration-source message reads effort as q̈; use differentiate (and get the residuals "
        "against the measured torque) or zero"
    )
