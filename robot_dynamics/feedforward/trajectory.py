"""Trajectories with every point's effort filled in by inverse dynamics — for the node's `joint_trajectory`, the
bag tools and trajectory files alike.

A `trajectory_msgs/JointTrajectory` carries q̈ (its points' `accelerations`), so no convention is needed: q, q̇, q̈
of every point go through the pipeline's batch model call (`FeedforwardPipeline.evaluate_states`: the checks on
the numbers, the command terms, the clamp), and each point's `effort` becomes τ as commanded — what the node
would send on effort_commands for that state, and what a joint trajectory controller adds as feedforward.

Names are matched as for a JointState (`JointMatcher`): any order, extra joints kept as they are (their effort
stays what the point gave, else 0). A point without accelerations, velocities or positions for every joint is a
rejection, never taken as zeros; one rejected point rejects the whole trajectory, which is then not published.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.feedforward.checks import NON_FINITE_RESULT, Reason, Rejection, Tally, non_finite
from robot_dynamics.feedforward.evaluation import BatchEvaluation
from robot_dynamics.feedforward.pipeline import FeedforwardPipeline

Matrix = NDArray[np.float64]
FIELDS = ("positions", "velocities", "accelerations")


@dataclass(frozen=True)
class Points:
    """A trajectory's points as arrays: (N, m) each, m = len(joint_names), in the trajectory's joint order."""

    joint_names: tuple[str, ...]
    positions: Matrix
    velocities: Matrix
    accelerations: Matrix
    effort: Matrix | None = None  # what the points carried already (None: nothing, or not for every joint)

    @property
    def count(self) -> int:
        return len(self.positions)


@dataclass(frozen=True)
class Annotated:
    """A trajectory's efforts (N, m) in its own joint order, and the pipeline's evaluation of its points."""

    effort: Matrix
    evaluation: BatchEvaluation


def points(joint_names: Sequence[str], rows: Sequence[Sequence[Sequence[float]]]) -> Points | Rejection:
    """Points from per-point (positions, velocities, accelerations[, effort]) sequences; a Rejection naming the
    first point whose field does not have a value for every joint."""
    names = tuple(joint_names)
    m = len(names)
    if not rows:
        return Rejection(Reason.EMPTY, "a trajectory with no points")
    arrays = []
    for k, label in enumerate(FIELDS):
        for i, row in enumerate(rows):
            if len(row[k]) != m:
                return missing_field(i, label, len(row[k]), m)
        arrays.append(np.array([row[k] for row in rows], dtype=float).reshape(len(rows), m))
    effort = None
    if all(len(row) > 3 and len(row[3]) == m for row in rows) and m:
        effort = np.array([row[3] for row in rows], dtype=float).reshape(len(rows), m)
    return Points(names, *arrays, effort=effort)


def missing_field(point: int, label: str, given: int, m: int) -> Rejection:
    need = (
        " (q̈ comes from the points' accelerations: they are required, never taken as zero)"
        if label == "accelerations"
        else ""
    )
    return Rejection(Reason.WRONG_LENGTH, f"point {point} has {given} {label} for {m} joint names{need}")


def annotate(pipeline: FeedforwardPipeline, trajectory: Points | Rejection) -> Annotated | Rejection:
    """Every point's effort = τ as commanded for its q, q̇, q̈; a Rejection (naming the point) if any cannot be."""
    if isinstance(trajectory, Rejection):
        return trajectory
    m = len(trajectory.joint_names)
    layout = pipeline.matcher.layout(trajectory.joint_names, (m, m, m), True)
    if layout.rejection is not None:
        return layout.rejection
    index = layout.index
    assert index is not None
    q, qd, qdd = (a[:, index] for a in (trajectory.positions, trajectory.velocities, trajectory.accelerations))
    tally = Tally()
    evaluation = pipeline.evaluate_states(q, qd, qdd, tally, labels=FIELDS)
    if evaluation.count != trajectory.count:
        point = int(np.flatnonzero(~np.isin(np.arange(trajectory.count), evaluation.index))[0])
        why = non_finite(pipeline.matcher.model_joints, q[point], qd[point], qdd[point], FIELDS) or NON_FINITE_RESULT
        return Rejection(why.reason, f"point {point}: {why.detail}")
    effort = np.zeros((trajectory.count, m)) if trajectory.effort is None else trajectory.effort.copy()
    effort[:, index[pipeline.out]] = evaluation.command  # the output order's columns, back to the trajectory's
    return Annotated(effort, evaluation)
