"""The node's per-message pipeline for thousands of messages at once, with the node's numbers and reasons.

`FeedforwardPipeline.evaluate` (robot_dynamics.ros.conversions) handles one JointState in ~50 µs of Python; a bag
has 10⁵–10⁷ of them. `BatchEvaluator` gives the same results for a decoded batch:

- checks that depend only on a message's layout (empty, wrong lengths, missing or duplicate joints) run once per
  layout, through the node's own `read_joint_state`, and its verdict applies to every message of that layout;
- the NaN/Inf screen is vectorised, and each message it flags goes through `read_joint_state` again, so the
  reason and its detail are the node's own text;
- q̈ by differentiation: `differentiate` replays `VelocityDifferentiator.update` message by message in compiled
  code (same operations in the same order, so the same floats); a stamp that goes backwards is rejected with the
  node's own Rejection, made by a VelocityDifferentiator fed the two stamps;
- the node's `model_terms` computes the terms for the whole batch (the compiled kernel's rows equal its
  single-state results bit for bit, friction and the wrench term included); a row whose τ is not finite is
  rejected through `FeedforwardPipeline.evaluate_arrays`, and τ is reordered and clamped as `evaluate_arrays` does.

What the node checks against its clock (max_input_age) has no meaning offline and is not applied.
The batch differentiator and the layout-level validation belong next to their per-message forms in conversions.py;
they are here only because that module belongs to the node.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from numpy.typing import NDArray

from robot_dynamics.dynamics import fast
from robot_dynamics.model import Terms
from robot_dynamics.ros.conversions import (
    ALWAYS_PUBLISHED_TERMS,
    AccelerationSource,
    FeedforwardPipeline,
    JointInput,
    Reason,
    Rejection,
    VelocityDifferentiator,
    model_terms,
    read_joint_state,
)
from robot_dynamics.ros.jointstate_cdr import DecodedBatch, JointStateGroup

Array = NDArray[np.float64]
Index = NDArray[np.int64]

# Verdicts of read_joint_state that depend on the names and array lengths only, never on the numbers.
LAYOUT_REASONS = frozenset({Reason.EMPTY, Reason.WRONG_LENGTH, Reason.MISSING_JOINT, Reason.DUPLICATE_NAME})


# ---------------------------------------------------------------------------------------------- messages for the node's checks
@dataclass(frozen=True)
class _Stamp:
    sec: int
    nanosec: int


@dataclass(frozen=True)
class _Header:
    stamp: _Stamp
    frame_id: str


@dataclass(frozen=True)
class RowMessage:
    """One row of a decoded group, shaped like a JointState for the node's duck-typed `read_joint_state`."""

    header: _Header
    name: tuple[str, ...]
    position: Array
    velocity: Array
    effort: Array

    @classmethod
    def of(cls, group: JointStateGroup, row: int) -> RowMessage:
        sec, nanosec = divmod(int(group.stamp_ns[row]), 1_000_000_000)
        return cls(_Header(_Stamp(sec, nanosec), group.layout.frame_id), group.layout.names,
                   group.position[row], group.velocity[row], group.effort[row])


# ---------------------------------------------------------------------------------------------- q̈ by differentiation
@njit(cache=True)
def _differentiate(stamps, qd, time_constant, last_stamp, last_qd, last_qdd, started):  # pragma: no cover - compiled
    """VelocityDifferentiator.update for each row in turn; the state arrays are updated in place.

    Returns q̈ per row and which rows were rejected for a stamp that is not after the previous one.
    """
    n_rows, n = qd.shape
    out = np.zeros((n_rows, n))
    backwards = np.zeros(n_rows, dtype=np.bool_)
    for i in range(n_rows):
        if not started[0]:
            started[0] = True
            last_stamp[0] = stamps[i]
            for k in range(n):
                last_qd[k] = qd[i, k]
                last_qdd[k] = 0.0
            continue  # q̈ = 0 for the first message
        dt = (stamps[i] - last_stamp[0]) / 1e9
        if dt <= 0.0:
            backwards[i] = True
        else:
            alpha = dt / (dt + time_constant)
            for k in range(n):
                raw = (qd[i, k] - last_qd[k]) / dt
                last_qdd[k] = last_qdd[k] + alpha * (raw - last_qdd[k])
                out[i, k] = last_qdd[k]
        last_stamp[0] = stamps[i]
        for k in range(n):
            last_qd[k] = qd[i, k]
    return out, backwards


class BatchDifferentiator:
    """VelocityDifferentiator for a batch of rows at a time; its state carries from one batch to the next."""

    def __init__(self, cutoff_hz: float, dof: int) -> None:
        VelocityDifferentiator(cutoff_hz)  # the node's check of the cut-off, and its error
        self.cutoff_hz = cutoff_hz
        self.time_constant = 1.0 / (2.0 * math.pi * cutoff_hz)  # as VelocityDifferentiator computes it
        self._stamp = np.zeros(1, dtype=np.int64)
        self._qd = np.zeros(dof)
        self._qdd = np.zeros(dof)
        self._started = np.zeros(1, dtype=np.bool_)

    def update(self, stamps_ns: NDArray[np.int64], qd: Array) -> tuple[Array, dict[int, Rejection]]:
        """q̈ for each row, and the rows rejected (row → the node's Rejection) for a stamp that went back."""
        previous_stamp = self._stamp.copy()
        previous_qd = self._qd.copy()
        started = bool(self._started[0])
        qdd, backwards = _differentiate(np.ascontiguousarray(stamps_ns, dtype=np.int64), np.ascontiguousarray(qd, dtype=float),
                                        self.time_constant, self._stamp, self._qd, self._qdd, self._started)
        rejected = {}
        for row in np.flatnonzero(backwards).tolist():
            before = int(stamps_ns[row - 1]) if row > 0 else int(previous_stamp[0])
            prior_qd = qd[row - 1] if row > 0 else previous_qd
            assert row > 0 or started
            rejected[row] = _backwards_rejection(self.cutoff_hz, before, prior_qd, int(stamps_ns[row]), qd[row])
        return qdd, rejected


def _backwards_rejection(cutoff_hz: float, before_ns: int, before_qd: Array, stamp_ns: int, qd: Array) -> Rejection:
    """The node's own Rejection for a stamp that is not after the previous one (its text carries the Δt)."""
    d = VelocityDifferentiator(cutoff_hz)
    d.update(before_ns, np.asarray(before_qd, dtype=float))
    result = d.update(stamp_ns, np.asarray(qd, dtype=float))
    assert isinstance(result, Rejection)
    return result


# ---------------------------------------------------------------------------------------------- the batch pipeline
def _take(a: Array, rows: slice | Index, cols: Index | None) -> Array:
    """a[rows][:, cols], without the copies when rows is every row or cols is every column in order."""
    if not isinstance(rows, slice):
        a = a[rows]
    return a if cols is None else a[:, cols]


@dataclass
class Skipped:
    """Messages dropped, counted by reason, with the first detail seen for each reason."""

    counts: Counter[str] = field(default_factory=Counter)
    examples: dict[str, str] = field(default_factory=dict)

    def add(self, reason: str, detail: str, count: int = 1) -> None:
        self.counts[reason] += count
        self.examples.setdefault(reason, detail)

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def summary(self) -> str:
        """'missing_joint 3 (model joint(s) … not in the message …); non_finite 1 (…)'."""
        return "; ".join(f"{reason} {n} ({self.examples[reason]})" for reason, n in self.counts.most_common())


@dataclass(frozen=True)
class BatchResult:
    """The evaluations of a batch's accepted messages, in message order, arrays in the output (`joints`) order."""

    index: Index  # each accepted message's position in the batch
    layout: Index  # each accepted message's group number (same frame_id: same output layout)
    frame_ids: list[str]  # per group number
    stamp_ns: NDArray[np.int64]
    position: Array
    velocity: Array
    acceleration: Array
    command: Array
    terms: Terms
    clamped: NDArray[np.bool_]
    mass_matrix: Array | None  # (M, n, n) output order, when asked for

    @property
    def count(self) -> int:
        return len(self.index)

    def runs(self) -> list[slice]:
        """Consecutive rows that share a frame_id (their output messages have one byte layout)."""
        if not self.count:
            return []
        edges = np.flatnonzero(np.diff(self.layout)) + 1
        bounds = [0, *edges.tolist(), self.count]
        return [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:])]


class BatchEvaluator:
    """FeedforwardPipeline.evaluate for a decoded batch; holds the differentiator's state between batches."""

    def __init__(self, pipeline: FeedforwardPipeline, *, mass_matrix: bool = False) -> None:
        self.pipeline = pipeline
        self.model = pipeline.model
        self.settings = pipeline.settings
        self.source = self.settings.acceleration_source
        self.out = pipeline.out
        self.limits = self.model.effort_limits[self.out]  # as FeedforwardPipeline keeps them
        self.want_mass_matrix = mass_matrix
        n = self.model.dof
        self.differentiator = BatchDifferentiator(self.settings.cutoff_hz, n) if self.source == AccelerationSource.DIFFERENTIATE else None
        self.skipped = Skipped()
        self.clamped_messages = 0

    @property
    def reads_effort(self) -> bool:
        return self.source == AccelerationSource.MESSAGE

    def evaluate(self, decoded: DecodedBatch) -> BatchResult:
        n_msgs, n = decoded.count, self.model.dof
        for _, detail in sorted(decoded.errors.items()):
            self.skipped.add(Reason.UNDECODABLE.value, detail)
        accepted_rows = [self._accept(group) for group in decoded.groups]
        frame_ids = [group.layout.frame_id for group in decoded.groups]
        if self._as_is(decoded, accepted_rows):
            # The usual batch: one layout, the model's joints in the model's order, every message valid — the
            # decoder's arrays (its own copies) are used as they are.
            group = decoded.groups[0]
            qdd = group.effort if self.reads_effort else np.zeros((n_msgs, n))
            accepted = self._differentiated(np.arange(n_msgs), group.stamp_ns, group.velocity, qdd)
            return self._compute(accepted, np.zeros(n_msgs, dtype=np.int64), frame_ids, group.stamp_ns, group.position, group.velocity, qdd)
        q = np.zeros((n_msgs, n))
        qd = np.zeros((n_msgs, n))
        qdd = np.zeros((n_msgs, n))
        stamp = np.zeros(n_msgs, dtype=np.int64)
        layout = np.full(n_msgs, -1, dtype=np.int64)
        for number, (group, rows) in enumerate(zip(decoded.groups, accepted_rows)):
            if not len(rows):
                continue
            idx = self.pipeline.matcher.indices(group.layout.names)
            assert not isinstance(idx, Rejection)
            where = group.index[rows]
            q[where] = group.position[rows][:, idx]
            qd[where] = group.velocity[rows][:, idx]
            if self.reads_effort:
                qdd[where] = group.effort[rows][:, idx]
            stamp[where] = group.stamp_ns[rows]
            layout[where] = number
        accepted = np.flatnonzero(layout >= 0)
        accepted = self._differentiated(accepted, stamp, qd, qdd)
        return self._compute(accepted, layout, frame_ids, stamp, q, qd, qdd)

    def _as_is(self, decoded: DecodedBatch, accepted_rows: list[Index]) -> bool:
        """Whether the batch is one group, in the model's joint order, with every message accepted."""
        if decoded.errors or len(decoded.groups) != 1:
            return False
        group = decoded.groups[0]
        return group.layout.names == tuple(self.model.joint_names) and len(accepted_rows[0]) == len(group.index)

    # ------------------------------------------------------------------ validation
    def _accept(self, group: JointStateGroup) -> Index:
        """Rows of the group that pass read_joint_state; the others are counted with the node's reason."""
        rows = len(group.index)
        verdict = read_joint_state(RowMessage.of(group, 0), self.pipeline.matcher, effort_is_acceleration=self.reads_effort)
        if isinstance(verdict, Rejection) and verdict.reason in LAYOUT_REASONS:
            self.skipped.add(verdict.reason.value, verdict.detail, rows)
            return np.zeros(0, dtype=np.int64)
        idx = self.pipeline.matcher.indices(group.layout.names)
        assert not isinstance(idx, Rejection)
        arrays = [group.position, group.velocity] + ([group.effort] if self.reads_effort else [])
        finite = np.ones(rows, dtype=bool)
        for values in arrays:
            finite &= np.isfinite(values[:, idx]).all(axis=1)
        for row in np.flatnonzero(~finite).tolist():
            rejection = read_joint_state(RowMessage.of(group, row), self.pipeline.matcher, effort_is_acceleration=self.reads_effort)
            if not isinstance(rejection, Rejection):  # the screen and the node disagree: trust the node, keep the row
                finite[row] = True
                continue
            self.skipped.add(rejection.reason.value, rejection.detail)
        return np.flatnonzero(finite).astype(np.int64)

    def _differentiated(self, accepted: Index, stamp: NDArray[np.int64], qd: Array, qdd: Array) -> Index:
        """Fill q̈ of the accepted rows by differentiation (when that is the source); drop backwards stamps."""
        if self.differentiator is None or not len(accepted):
            return accepted
        values, rejected = self.differentiator.update(stamp[accepted], qd[accepted])
        qdd[accepted] = values
        keep = np.ones(len(accepted), dtype=bool)
        for row, rejection in rejected.items():
            keep[row] = False
            self.skipped.add(rejection.reason.value, rejection.detail)
        return accepted[keep]

    # ------------------------------------------------------------------ the model
    def _terms(self, q: Array, qd: Array, qdd: Array) -> Terms:
        """The node's model_terms for every row at once (the compiled kernel's rows equal its single-state results)."""
        if not len(q):
            empty = np.zeros((0, self.model.dof))
            return Terms(empty, empty, empty, empty, empty)
        return model_terms(self.model, q, qd, qdd)

    def _compute(self, accepted: Index, layout: Index, frame_ids: list[str], stamp: NDArray[np.int64], q: Array, qd: Array, qdd: Array) -> BatchResult:
        o = self.out
        if len(accepted) == len(q):  # every message accepted: no copies
            Q, QD, QDD = q, qd, qdd
        else:
            Q, QD, QDD = q[accepted], qd[accepted], qdd[accepted]
        terms = self._terms(Q, QD, QDD)
        total = terms.total
        finite = np.isfinite(total).all(axis=1)
        for row in np.flatnonzero(~finite).tolist():
            state = JointInput(int(stamp[accepted[row]]), frame_ids[layout[accepted[row]]], Q[row], QD[row], None)
            verdict = self.pipeline.evaluate_arrays(state, QDD[row])
            if isinstance(verdict, Rejection):
                self.skipped.add(verdict.reason.value, verdict.detail)
            else:  # pragma: no cover - the batch and single forms agree on finiteness
                finite[row] = True
        keep = np.flatnonzero(finite)
        accepted = accepted[keep]
        rows = slice(None) if len(keep) == len(Q) else keep
        cols = None if np.array_equal(o, np.arange(len(o))) else o

        def pick(a: Array) -> Array:  # the kept rows, columns in the output order
            return _take(a, rows, cols)

        tau = pick(total)
        if self.settings.clamp_to_effort_limits:
            command = np.clip(tau, -self.limits, self.limits)
            clamped = command != tau
        else:
            command, clamped = tau, np.zeros(tau.shape, dtype=bool)
        self.clamped_messages += int(clamped.any(axis=1).sum())
        D = None
        if self.want_mass_matrix:
            D = fast.mass_matrix(self.model.kernel, np.ascontiguousarray(Q[rows])) if len(keep) else np.zeros((0, self.model.dof, self.model.dof))
            if cols is not None:
                D = D[:, cols][:, :, cols]
        return BatchResult(
            index=accepted, layout=layout[accepted], frame_ids=frame_ids, stamp_ns=stamp[accepted],
            position=pick(Q), velocity=pick(QD), acceleration=pick(QDD), command=command,
            terms=Terms(pick(terms.inertia), pick(terms.coriolis), pick(terms.gravity), pick(terms.friction), pick(terms.external)),
            clamped=clamped, mass_matrix=D,
        )

    @property
    def published_terms(self) -> tuple[str, ...]:
        """The term topics, as Evaluation.published_terms decides them."""
        extra = (("friction",) if self.model.friction.active else ()) + (("external",) if self.model.wrench.active else ())
        return ALWAYS_PUBLISHED_TERMS + extra
