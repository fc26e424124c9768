"""Terms: what RobotModel.inverse_dynamics returns, each term of τ for one state or a batch.

The compiled kernels write every term as a row of one (7, …) block; Terms holds that block as it is, its rows
named (`Terms.of_block`), so the public call costs no copy.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from robot_dynamics.spatial import Matrix


def _row(k: int, doc: str) -> property:
    return property(lambda self: self.block[k], doc=doc)


class Terms:
    """The model's terms for one state (arrays of shape (n,)) or a batch (N, n); `total` is their sum.

    τ = D(q) q̈ + h(q, q̇) + C(q) + τ_f + Jᵀ w + τ_drive; leave `total` out and it is added up here, and leave
    `drive` out for a model without drives (zeros). Each term is a row of one block (7, …) in the order of NAMES,
    the compiled kernels' output as it is: `Terms.of_block` holds it without copying.
    """

    __slots__ = ("block",)
    NAMES = ("inertia", "coriolis", "gravity", "friction", "external", "drive", "total")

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

    @classmethod
    def of_block(cls, block: Matrix) -> Terms:
        """The terms whose rows are block[0] … block[6], in the order of NAMES (held, not copied)."""
        terms = cls.__new__(cls)
        terms.block = block
        return terms

    inertia = _row(0, "D(q) q̈")
    coriolis = _row(1, "h(q, q̇)")
    gravity = _row(2, "C(q)")
    friction = _row(3, "τ_f(q̇)")
    external = _row(4, "+Jᵀ w")
    drive = _row(5, "τ_drive(q̇, q̈): armature, motor friction")
    total = _row(6, "τ, the sum of the others")

    def rows(self, i: Any) -> Terms:
        """Every term (and the total) indexed alike: `terms.rows(keep)` for rows, `terms.rows((..., order))`."""
        return Terms.of_block(self.block[(slice(None), *i)] if isinstance(i, tuple) else self.block[:, i])

    def __repr__(self) -> str:
        return "Terms(" + ", ".join(f"{name}={row!r}" for name, row in zip(self.NAMES, self.block)) + ")"


__all__ = ["Terms"]
