"""Terms: what RobotModel.inverse_dynamics returns, each term of τ for one state or a batch.

The compiled kernels write every term as a row of one (7, …) block — (4, …) for a model without friction, wrench
and drives, whose three rows would be zeros —; Terms holds that block as it is, its rows named (`Terms.of_block`),
so the public call costs no copy.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from robot_dynamics.spatial import Matrix

_new = object.__new__


def _row(k: int, doc: str) -> property:
    return property(lambda self: self.block[k], doc=doc)


def _load_row(k: int, doc: str) -> property:
    """A row that a plain block (PLAIN_NAMES) leaves out: zeros of the other rows' shape there."""

    def get(self: Terms) -> Matrix:
        block = self.block
        return block[k] if len(block) == len(Terms.NAMES) else np.zeros(block.shape[1:])

    return property(get, doc=doc)


class Terms:
    """The model's terms for one state (arrays of shape (n,)) or a batch (N, n); `total` is their sum.

    τ = D(q) q̈ + h(q, q̇) + C(q) + τ_f + Jᵀ w + τ_drive; leave `total` out and it is added up here, and leave
    `drive` out for a model without drives (zeros). Each term is a row of one block (7, …) in the order of NAMES,
    the compiled kernels' output as it is: `Terms.of_block` holds it without copying. A model without friction,
    wrench and drives gives a block of the 4 rows PLAIN_NAMES; its friction, external and drive are then zeros.
    """

    __slots__ = ("block",)
    NAMES = ("inertia", "coriolis", "gravity", "friction", "external", "drive", "total")
    PLAIN_NAMES = ("inertia", "coriolis", "gravity", "total")

    def __init__(
        self,
        inertia: ArrayLike,
        coriolis: ArrayLike,
        gravity: ArrayLike,
        friction: ArrayLike,
        external: ArrayLike,
        drive: ArrayLike | None = None,
        total: ArrayLike | None = None,
    ) -> None:
        parts = [np.asarray(x, dtype=np.float64) for x in (inertia, coriolis, gravity, friction, external)]
        if total is None:  # added in this order, as the kernels add them
            added = parts[0] + parts[1] + parts[2] + parts[3] + parts[4]
            total = added if drive is None else added + drive
        if drive is None:
            drive = np.zeros_like(parts[0])
        self.block: Matrix = np.stack([*parts, np.asarray(drive, np.float64), np.asarray(total, np.float64)])

    @staticmethod
    def of_block(block: Matrix) -> Terms:
        """The terms whose rows are block[0] … block[6] in the order of NAMES, or block[0] … block[3] in that of
        PLAIN_NAMES (held, not copied)."""
        terms = _new(Terms)  # not Terms.__new__(Terms): the public call's path, kept short
        terms.block = block
        return terms

    inertia = _row(0, "D(q) q̈")
    coriolis = _row(1, "h(q, q̇)")
    gravity = _row(2, "C(q)")
    friction = _load_row(3, "τ_f(q̇)")
    external = _load_row(4, "+Jᵀ w")
    drive = _load_row(5, "τ_drive(q̇, q̈): armature, motor friction")
    total = _row(-1, "τ, the sum of the others")  # the last row in both layouts

    @property
    def names(self) -> tuple[str, ...]:
        """What the block's rows hold: NAMES, or PLAIN_NAMES for a plain block."""
        return self.NAMES if len(self.block) == len(self.NAMES) else self.PLAIN_NAMES

    def rows(self, i: Any) -> Terms:
        """Every term (and the total) indexed alike: `terms.rows(keep)` for rows, `terms.rows((..., order))`."""
        return Terms.of_block(self.block[(slice(None), *i)] if isinstance(i, tuple) else self.block[:, i])

    def __repr__(self) -> str:
        return "Terms(" + ", ".join(f"{name}={getattr(self, name)!r}" for name in self.NAMES) + ")"


__all__ = ["Terms"]
