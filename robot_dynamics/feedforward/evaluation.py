"""What the feedforward pipeline gives for accepted inputs: `Evaluation` for one, `BatchEvaluation` for a batch
(a row per accepted input, split into runs that share a frame_id). Arrays are in the output (`joints`) order.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.terms import Terms

Vector = NDArray[np.float64]
Index = NDArray[np.int64]


@dataclass(frozen=True)
class Evaluation:
    """What one accepted input's outputs need, arrays in the output (`joints`) order."""

    stamp_ns: int
    frame_id: str
    position: Vector
    velocity: Vector
    acceleration: Vector
    command: Vector  # τ as commanded: the command_terms' sum, clamped to the effort limits when clamping is on
    terms: Terms  # unclamped
    clamped: NDArray[np.bool_]  # which joints the clamp changed
    q_model: Vector  # q in the model's order (for the mass matrix)


@dataclass(frozen=True)
class BatchEvaluation:
    """The accepted inputs of a batch in input order: `Evaluation`'s arrays with a row per input."""

    index: Index  # each accepted input's position in the batch
    layout: Index  # each accepted input's group (one frame_id per group)
    frame_ids: list[str]  # per group
    stamp_ns: NDArray[np.int64]
    position: Vector
    velocity: Vector
    acceleration: Vector
    command: Vector
    terms: Terms
    clamped: NDArray[np.bool_]
    mass_matrix: NDArray[np.float64] | None  # (M, n, n) in the output order, when asked for

    @property
    def count(self) -> int:
        return len(self.index)

    def runs(self) -> list[BatchEvaluation]:
        """Consecutive rows that share a frame_id (their output messages have one layout), as batches."""
        if not self.count:
            return []
        edges = np.flatnonzero(np.diff(self.layout)) + 1
        bounds = [0, *edges.tolist(), self.count]
        return [self.rows(slice(a, b)) for a, b in zip(bounds[:-1], bounds[1:])]

    def rows(self, rows: slice) -> BatchEvaluation:
        terms = self.terms.rows(rows)
        return replace(
            self,
            index=self.index[rows],
            layout=self.layout[rows],
            stamp_ns=self.stamp_ns[rows],
            position=self.position[rows],
            velocity=self.velocity[rows],
            acceleration=self.acceleration[rows],
            command=self.command[rows],
            terms=terms,
            clamped=self.clamped[rows],
            mass_matrix=None if self.mass_matrix is None else self.mass_matrix[rows],
        )
