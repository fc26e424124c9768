"""One input's worth of joint state, or N of them, to the commanded τ and every term — or a Rejection.

    checks (names, lengths, finite numbers, age) → q̈ (message, differentiation, zero) → the model's terms
    → a finite τ → output order → clamping to the effort limits

`evaluate_one` is the node's path (one JointState per call, decoded from its CDR by `evaluate_serialized`);
`evaluate_batch` is the bag tools' (a decoded batch at once, the layout checks once per layout, the numbers
vectorised). Both go through the same checks, the same differentiator, the same model call and the same clamp, so a
bag processed offline gives the node's numbers bit for bit and rejects the same messages for the same reasons.
Nothing here imports ROS. The settings are `feedforward.settings`, the results `feedforward.evaluation`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.cdr import CdrError
from robot_dynamics.cdr.decode import DecodedBatch, JointStateGroup, JointStateReader, JointStateValues
from robot_dynamics.feedforward.acceleration import AccelerationSource, Differentiator
from robot_dynamics.feedforward.checks import (
    LAYOUT_REASONS,
    NON_FINITE_RESULT,
    JointMatcher,
    Lateness,
    Layout,
    Reason,
    Rejection,
    Tally,
    finite_rows,
    late,
    non_finite,
    output_order,
    too_old,
    undecodable,
)
from robot_dynamics.feedforward.evaluation import BatchEvaluation, Evaluation, Index, Vector
from robot_dynamics.feedforward.outputs import TERMS, Encoder, Output, published
from robot_dynamics.feedforward.settings import PipelineSettings
from robot_dynamics.feedforward.shortcut import CommandShortcut
from robot_dynamics.model import RobotModel
from robot_dynamics.terms import Terms


class FeedforwardPipeline:
    """Inputs → Evaluation | Rejection, for one model, output order and settings.

    Holds the only state between inputs (the differentiator). The node replaces `model` and `settings` when
    parameters change; a replacement takes effect on the next input.
    """

    def __init__(self, model: RobotModel, joints: Sequence[str] = (), settings: PipelineSettings | None = None) -> None:
        self.matcher = JointMatcher(model.joint_names)
        self.out = output_order(model.joint_names, joints)
        self._reorder = not np.array_equal(self.out, np.arange(model.dof))
        self.joint_names = [model.joint_names[k] for k in self.out]
        self._reader = JointStateReader()
        self._settings = settings or PipelineSettings()
        self._all_terms = self._settings.all_terms  # kept: the 1 kHz path asks for every input
        self._differentiator = Differentiator(self._settings.cutoff_hz, model.dof)
        self._lateness = Lateness()
        self._model = model
        self._limits_for(model)
        self._encoder = Encoder(self.joint_names)  # the shortcut's templates
        self._shortcut = self._new_shortcut()

    # ------------------------------------------------------------------ configuration
    @property
    def model(self) -> RobotModel:
        return self._model

    @model.setter
    def model(self, model: RobotModel) -> None:
        if model.joint_names != self._model.joint_names:
            raise ValueError("a replacement model must have the same joints")
        self._model = model
        self._limits_for(model)
        self._shortcut = self._new_shortcut()

    def _new_shortcut(self) -> CommandShortcut | None:
        return CommandShortcut.of(self._model, self._settings, self.out, self._bounds, self._clamps(), self._encoder)

    def _limits_for(self, model: RobotModel) -> None:
        # Kept, not recomputed per input: the 1 kHz path would otherwise pay for them every time.
        limits = model.effort_limits[self.out]
        self._bounds = np.stack([-limits, limits])  # (lower, upper) in output order, the shortcut's as well
        self._lower, self._limits = self._bounds
        self._has_limits = bool(np.isfinite(limits).any())

    def _clamps(self) -> bool:
        """Whether τ is clamped to the effort limits (the full path and the shortcut ask the same)."""
        return self._settings.clamp_to_effort_limits and self._has_limits

    @property
    def settings(self) -> PipelineSettings:
        return self._settings

    @settings.setter
    def settings(self, settings: PipelineSettings) -> None:
        old = self._settings
        self._settings = settings
        self._all_terms = settings.all_terms
        if settings.cutoff_hz != old.cutoff_hz or settings.acceleration_source != old.acceleration_source:
            # A new filter or a new source: the old filter state describes a different signal.
            self._differentiator = Differentiator(settings.cutoff_hz, self._model.dof)
        self._shortcut = self._new_shortcut()

    def outputs(self, mass_matrix: bool, live: bool = True) -> tuple[Output, ...]:
        """The outputs this model publishes, effort_commands first; `live`: the node's (else a bag's)."""
        return published(
            friction=self._model.friction.active,
            wrench=self._model.wrench.active,
            mass_matrix=mass_matrix,
            live=live,
            drive=self._model.drives.active,
        )

    @property
    def _reads_effort(self) -> bool:
        return self._settings.acceleration_source == AccelerationSource.MESSAGE

    # ------------------------------------------------------------------ one input
    def evaluate_serialized(self, raw: bytes, now_ns: int | None = None) -> Evaluation | Rejection:
        """`evaluate_one` for a serialized JointState (a raw subscription's bytes); bytes that are not one are
        rejected as undecodable, with the decoder's reason."""
        try:
            values = self._reader.read(raw)
        except CdrError as exc:
            return undecodable(len(raw), str(exc))
        result = self.evaluate_one(values, now_ns)
        layout = self._reader.layout
        if self._shortcut is not None and layout is not None and isinstance(result, Evaluation):
            self._shortcut.learn(raw, layout, self.matcher)
        return result

    def shortcut(self, raw: bytes, terms: bool = False) -> tuple[bytes, bytes | None] | None:
        """The effort_commands message of a serialized JointState (and, with `terms`, its ~/terms message), bit for
        bit what `evaluate_serialized` and the encoder give, in one compiled call — or None: that input (or these
        settings) needs `evaluate_serialized` (feedforward.shortcut)."""
        return None if self._shortcut is None else self._shortcut.messages(raw, terms)

    def evaluate_one(self, values: JointStateValues, now_ns: int | None = None) -> Evaluation | Rejection:
        """Check, match, find q̈, compute every term; `now_ns` (the node's clock) is needed for max_input_age and
        max_input_delay."""
        reads_effort = self._reads_effort
        lengths = (len(values.position), len(values.velocity), len(values.effort))
        layout = self.matcher.layout(values.names, lengths, reads_effort)
        if layout.rejection is not None:
            return layout.rejection
        idx = layout.index
        q, qd = values.position[idx], values.velocity[idx]
        qdd = values.effort[idx] if reads_effort else None
        bad = non_finite(self.matcher.model_joints, q, qd, qdd)
        if bad is not None:
            return bad
        if now_ns is not None:
            s = self._settings
            old = too_old(values.stamp_ns, now_ns, s.max_input_age) or late(
                self._lateness.of(values.stamp_ns, now_ns), s.max_input_delay
            )
            if old is not None:
                return old
        source = self._settings.acceleration_source
        if source == AccelerationSource.DIFFERENTIATE:
            qdd = self._differentiator.update_one(values.stamp_ns, qd)
            if isinstance(qdd, Rejection):
                return qdd
        elif source == AccelerationSource.ZERO:
            qdd = np.zeros_like(q)
        assert qdd is not None
        terms = self._model.inverse_dynamics(q, qd, qdd)
        total = terms.total
        if not math.isfinite(total.sum()) and not np.isfinite(total).all():
            # Finite inputs can still overflow (q̇ = 1e200): never put a non-finite number on the wire.
            return NON_FINITE_RESULT
        q_model = q
        if self._reorder:
            terms, q, qd, qdd = self._reordered(terms), q[self.out], qd[self.out], qdd[self.out]
        command, clamped = self._clamp(self._commanded(terms))
        return Evaluation(values.stamp_ns, values.frame_id, q, qd, qdd, command, terms, clamped, q_model)

    def mass_matrix(self, evaluation: Evaluation) -> NDArray[np.float64]:
        """D(q) (+ the drives' armature on the diagonal) at the evaluation's configuration, in the output order."""
        D = self._model.mass_matrix(evaluation.q_model, armature=True)
        return D[np.ix_(self.out, self.out)] if self._reorder else D

    # ------------------------------------------------------------------ states given as arrays
    def evaluate_states(
        self,
        q: Vector,
        qd: Vector,
        qdd: Vector,
        tally: Tally,
        labels: tuple[str, str, str] = ("position", "velocity", "acceleration"),
    ) -> BatchEvaluation:
        """N states with q̈ given — a trajectory's points —, arrays (N, n) in the model's joint order: the batch
        path's checks on the numbers, model call, command terms and clamp; never the differentiator. `labels`
        name the three fields in a rejection's detail."""
        finite = finite_rows(q, qd, qdd)
        for row in np.flatnonzero(~finite).tolist():
            rejection = non_finite(self.matcher.model_joints, q[row], qd[row], qdd[row], labels)
            if rejection is None:  # the screen and the single check disagree: trust the single check
                finite[row] = True
            else:
                tally.add(rejection)
        accepted = np.flatnonzero(finite).astype(np.int64)
        rows = len(q)
        return self._compute(
            accepted, np.zeros(rows, dtype=np.int64), [""], np.zeros(rows, dtype=np.int64), q, qd, qdd, tally, False
        )

    def gravity_command(self, q_model: Vector) -> Vector:
        """C(q) at a configuration (model order) as a command: in the output order and clamped — what holds the
        arm where it is (friction is zero at rest; the tip wrench is left out)."""
        zero = np.zeros_like(q_model)
        gravity = self._model.inverse_dynamics(q_model, zero, zero).gravity
        return self._clamp(gravity[self.out] if self._reorder else gravity)[0]

    # ------------------------------------------------------------------ shared by both paths
    def _reordered(self, terms: Terms) -> Terms:
        """The terms in the output order (last axis), the kernel's total carried along rather than added again."""
        return terms.rows((..., self.out))

    def _commanded(self, terms: Terms) -> Vector:
        """The command before clamping: the kernel's total, or the sum of the selected command_terms."""
        if self._all_terms:
            return terms.total
        selected = [getattr(terms, t) for t in TERMS if t in self._settings.command_terms]
        command = selected[0].copy()
        for term in selected[1:]:
            command += term
        return command

    def _clamp(self, total: Vector) -> tuple[Vector, NDArray[np.bool_]]:
        """τ as commanded and which entries the clamp changed; (n,) or (N, n)."""
        if self._clamps():
            command = np.minimum(np.maximum(total, self._lower), self._limits)  # np.clip, at a third of its overhead
            return command, command != total
        return total, np.zeros(total.shape, dtype=bool)

    # ------------------------------------------------------------------ a batch
    def evaluate_batch(self, decoded: DecodedBatch, tally: Tally, *, mass_matrix: bool = False) -> BatchEvaluation:
        """Every input of a decoded batch; the rejected ones are counted in `tally`. max_input_age is not applied."""
        for _, detail in sorted(decoded.errors.items()):
            tally.add(Rejection(Reason.UNDECODABLE, detail))  # the decoder's own text: no size to add
        n_inputs, n = decoded.count, self._model.dof
        accepted_rows = [self._accepted(group, tally) for group in decoded.groups]
        frame_ids = [group.layout.frame_id for group in decoded.groups]
        if self._as_is(decoded, accepted_rows):
            # The usual batch: one layout, the model's joints in the model's order, every input valid — the
            # decoder's arrays (its own copies) are used as they are.
            group = decoded.groups[0]
            qdd = group.effort if self._reads_effort else np.zeros((n_inputs, n))
            accepted = self._differentiated(np.arange(n_inputs), group.stamp_ns, group.velocity, qdd, tally)
            layout = np.zeros(n_inputs, dtype=np.int64)
            return self._compute(
                accepted, layout, frame_ids, group.stamp_ns, group.position, group.velocity, qdd, tally, mass_matrix
            )
        q, qd, qdd = np.zeros((n_inputs, n)), np.zeros((n_inputs, n)), np.zeros((n_inputs, n))
        stamp = np.zeros(n_inputs, dtype=np.int64)
        layout = np.full(n_inputs, -1, dtype=np.int64)
        for number, (group, rows) in enumerate(zip(decoded.groups, accepted_rows)):
            if not len(rows):
                continue
            idx = self._index(group)
            where = group.index[rows]
            q[where] = group.position[rows][:, idx]
            qd[where] = group.velocity[rows][:, idx]
            if self._reads_effort:
                qdd[where] = group.effort[rows][:, idx]
            stamp[where] = group.stamp_ns[rows]
            layout[where] = number
        accepted = self._differentiated(np.flatnonzero(layout >= 0), stamp, qd, qdd, tally)
        return self._compute(accepted, layout, frame_ids, stamp, q, qd, qdd, tally, mass_matrix)

    def _layout(self, group: JointStateGroup) -> Layout:
        lengths = (group.position.shape[1], group.velocity.shape[1], group.effort.shape[1])
        return self.matcher.layout(group.layout.names, lengths, self._reads_effort)

    def _index(self, group: JointStateGroup) -> NDArray[np.intp]:
        index = self._layout(group).index
        assert index is not None
        return index

    def _as_is(self, decoded: DecodedBatch, accepted_rows: list[Index]) -> bool:
        """Whether the batch is one group, in the model's joint order, with every input accepted."""
        if decoded.errors or len(decoded.groups) != 1:
            return False
        group = decoded.groups[0]
        return group.layout.names == tuple(self._model.joint_names) and len(accepted_rows[0]) == len(group.index)

    def _accepted(self, group: JointStateGroup, tally: Tally) -> Index:
        """Rows of the group that pass the checks; the others are counted with the single path's Rejection."""
        rows = len(group.index)
        verdict = self._layout(group)
        if verdict.rejection is not None and verdict.rejection.reason in LAYOUT_REASONS:
            tally.add(verdict.rejection, rows)
            return np.zeros(0, dtype=np.int64)
        idx = self._index(group)
        arrays = [group.position[:, idx], group.velocity[:, idx]] + (
            [group.effort[:, idx]] if self._reads_effort else []
        )
        finite = finite_rows(*arrays)
        for row in np.flatnonzero(~finite).tolist():
            rejection = non_finite(
                self.matcher.model_joints, *[a[row] for a in arrays[:2]], arrays[2][row] if self._reads_effort else None
            )
            if rejection is None:  # the screen and the single path disagree: trust the single path
                finite[row] = True
            else:
                tally.add(rejection)
        return np.flatnonzero(finite).astype(np.int64)

    def _differentiated(
        self, accepted: Index, stamp: NDArray[np.int64], qd: Vector, qdd: Vector, tally: Tally
    ) -> Index:
        """Fill q̈ of the accepted rows by differentiation (when that is the source); reject backwards stamps."""
        if self._settings.acceleration_source != AccelerationSource.DIFFERENTIATE or not len(accepted):
            return accepted
        values, rejected = self._differentiator.update(stamp[accepted], qd[accepted])
        qdd[accepted] = values
        keep = np.ones(len(accepted), dtype=bool)
        for row, rejection in rejected.items():
            keep[row] = False
            tally.add(rejection)
        return accepted[keep]

    def _compute(
        self,
        accepted: Index,
        layout: Index,
        frame_ids: list[str],
        stamp: NDArray[np.int64],
        q: Vector,
        qd: Vector,
        qdd: Vector,
        tally: Tally,
        mass_matrix: bool,
    ) -> BatchEvaluation:
        if len(accepted) != len(q):  # some rejected: the accepted rows, copied
            q, qd, qdd = q[accepted], qd[accepted], qdd[accepted]
        if len(q):
            terms = self._model.inverse_dynamics(q, qd, qdd)
        else:
            empty = np.zeros((0, self._model.dof))
            terms = Terms(empty, empty, empty, empty, empty, empty, empty)
        finite = finite_rows(terms.total)
        if not finite.all():
            tally.add(NON_FINITE_RESULT, int((~finite).sum()))
            keep = np.flatnonzero(finite)
            accepted, q, qd, qdd = accepted[keep], q[keep], qd[keep], qdd[keep]
            terms = terms.rows(keep)
        D = self._model.mass_matrix(q, armature=True) if mass_matrix and len(q) else None
        if mass_matrix and D is None:
            D = np.zeros((0, self._model.dof, self._model.dof))
        if self._reorder:
            o = self.out
            terms, q, qd, qdd = self._reordered(terms), q[:, o], qd[:, o], qdd[:, o]
            D = None if D is None else D[:, o][:, :, o]
        command, clamped = self._clamp(self._commanded(terms))
        return BatchEvaluation(
            accepted, layout[accepted], frame_ids, stamp[accepted], q, qd, qdd, command, terms, clamped, D
        )
