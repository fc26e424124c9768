"""The compiled kernel a RobotModel calls, and its four entry points (dynamics.fast): a plain chain's, or for
mimic joints and branches the tree's, taken along the linkage's paths.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import partial
from typing import NamedTuple

from robot_dynamics.chain import Chain
from robot_dynamics.drives import Drives
from robot_dynamics.dynamics import fast
from robot_dynamics.linkage import Linkage
from robot_dynamics.parts import Friction, Wrench
from robot_dynamics.spatial import Matrix


class Compiled(NamedTuple):
    """The kernel's tables and scratch, and the functions that take it: function(kernel, q, …), but for the terms,
    the per-sample call, which is bound to it: terms(q, q̇, q̈)."""

    kernel: fast.Kernel | fast.TreeKernel
    terms: Callable[..., Matrix]  # (q, q̇, q̈) → the (7, …) or (4, …) block of Terms, bound to the kernel
    mass_matrix: Callable[..., Matrix]
    tip_jacobian: Callable[..., Matrix]
    tip_pose: Callable[..., Matrix]

    @classmethod
    def of(
        cls, linkage: Linkage, paths: Sequence[Chain], friction: Friction, wrench: Wrench, drives: Drives
    ) -> Compiled:
        """The kernel of the model's paths with its loads: one chain's, or the tree's when it has more."""
        n = linkage.dof
        loads = (friction.table(n), wrench.vector(), drives.table())
        if linkage.plain:
            kernel = fast.Kernel.of(paths[0], *loads)
            return cls(kernel, fast.terms_call(kernel), fast.mass_matrix, fast.tip_jacobian, fast.tip_pose)
        maps = [linkage.path_coordinates(p) for p in range(len(paths))]
        tree = fast.TreeKernel.of(list(paths), maps, n, *loads)
        terms = partial(fast.tree_inverse_dynamics, tree)
        return cls(tree, terms, fast.tree_mass_matrix, fast.tree_tip_jacobian, fast.tree_tip_pose)


__all__ = ["Compiled"]
