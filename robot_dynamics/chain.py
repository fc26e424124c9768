"""Chain: the plain arrays that the numerical kernels read (numpy only, no behaviour).

A RobotModel's chain holds read-only arrays: the compiled kernels' tables are built from them once, with the model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Matrix = NDArray[np.float64]
Vector = NDArray[np.float64]


@dataclass(frozen=True)
class Chain:
    """The arrays the numerical kernels read: everything about a model that the dynamics needs, nothing else."""

    kinds: NDArray[np.int64]  # (n,) REVOLUTE / PRISMATIC
    axes: Matrix  # (n, 3)
    before: Matrix  # (n, 4, 4)
    after: Matrix  # (n, 4, 4)
    pseudo_inertia: Matrix  # (n, 4, 4): J_j in frame j, payload included
    mass: Vector  # (n,)
    com: Matrix  # (n, 3): r̄_j in frame j
    gravity: Vector  # (3,)
    tip: Matrix  # (4, 4): the tip frame in frame n

    @property
    def dof(self) -> int:
        return len(self.kinds)
