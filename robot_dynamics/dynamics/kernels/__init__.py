"""The compiled passes (numba): one forward pass over the joints, and the kernels built on it.

Every kernel reads the (n, 27) chain table `links` and the `loads` vector that tables.py builds, writes into
arrays its caller allocated, and works in a per-model scratch table `work` (one row per joint) instead of
allocating; a chain's entry points take all three as one packed buffer (layout.packed_size, cut by `unpack`): one
argument for a call to unbox instead of three (a parallel entry point takes a scratch table per chunk beside it).
The forward pass goes from the base out, in the mode its kernel asks for, and leaves in `work` what the kernel's
backward pass reads (see fast.py's docstring for the sums). The kernels keep the GIL, so one model's scratch is
never in use by two calls at once.

    layout.py         the columns of `links` and `work`, the loads vector, the forward pass's modes, the output rows
    algebra.py        3-vectors in registers; reads and writes of states, scratch and output blocks; unpack
    checks.py         the entry points' checks of their arguments (StateError)
    forward.py        the pose and body algebra, and the shared forward pass
    terms.py          the terms of a chain: inverse_dynamics, inverse_dynamics_parallel
    configuration.py  mass_matrix, mass_matrix_batch, tip_jacobian, tip_pose
    trees.py          the same for mimic joints and moving branches: tree_*
    message.py        the node's shortcut: a serialized JointState to τ and its messages in one call
    cache.py          the guard that clears numba's disk cache of these modules when any of their sources changed
    jit.py            numba's decorators, which every module above imports after the guard has run
    ahead.py          the node's entry points compiled ahead of time, so that its process need not import numba

This package's names below are the kernels' public face (fast.py and tables.py import them from here); a compiled
one is imported at its first use.
"""

from __future__ import annotations

import sys
from typing import Any

from robot_dynamics.dynamics.kernels import ahead
from robot_dynamics.dynamics.kernels.layout import (
    DRIVE_COLUMNS,
    FIRST,
    FRAME,
    FRICTION_COLUMNS,
    GRAVITY_FIRST,
    GRAVITY_MASS,
    KIND,
    LINK_COLUMNS,
    LOAD_DRIVEN,
    LOAD_FRICTION,
    LOAD_GRAVITY,
    LOAD_TIP,
    LOAD_WRENCH,
    MASS,
    PLAIN_ROWS,
    ROWS,
    SIGMA,
    WORK_COLUMNS,
    load_size,
    packed_size,
)
from robot_dynamics.lazy import lazy_names

# The compiled entry points and the module of each, imported at the first use of one of its names, not with this
# package: that imports numba, which a process using only the kernels compiled ahead (ahead.py) never does.
_ENTRY_POINTS = {
    "unpack": "algebra",
    "mass_matrix": "configuration",
    "mass_matrix_batch": "configuration",
    "tip_jacobian": "configuration",
    "tip_pose": "configuration",
    "block_rows": "terms",
    "inverse_dynamics": "terms",
    "inverse_dynamics_parallel": "terms",
    "tree_inverse_dynamics": "trees",
    "tree_inverse_dynamics_parallel": "trees",
    "tree_mass_matrix": "trees",
    "tree_tip_jacobian": "trees",
    "tree_tip_pose": "trees",
    "command_from_message": "message",
}


__getattr__, __dir__ = lazy_names(__name__, _ENTRY_POINTS)


def one_state() -> Any:
    """Where this process's calls for one state go: the module compiled ahead if it chose it (ahead.choose), else
    this package, the JIT. Both have unpack, block_rows, inverse_dynamics (the module: one state, and
    inverse_dynamics_batch for a small batch), mass_matrix (one configuration) and command_from_message."""
    module = ahead.chosen()
    return sys.modules[__name__] if module is None else module


def in_use() -> str:
    """What this process's kernels run on so far, in words (the node's ready line)."""
    jit = "numba" in sys.modules
    if ahead.chosen() is None:
        return "numba JIT"
    return "compiled ahead and numba JIT" if jit else "compiled ahead"


__all__ = [
    "DRIVE_COLUMNS",
    "FIRST",
    "FRAME",
    "FRICTION_COLUMNS",
    "GRAVITY_FIRST",
    "GRAVITY_MASS",
    "KIND",
    "LINK_COLUMNS",
    "LOAD_DRIVEN",
    "LOAD_FRICTION",
    "LOAD_GRAVITY",
    "LOAD_TIP",
    "LOAD_WRENCH",
    "MASS",
    "PLAIN_ROWS",
    "ROWS",
    "SIGMA",
    "WORK_COLUMNS",
    "ahead",
    "block_rows",
    "command_from_message",
    "in_use",
    "inverse_dynamics",
    "inverse_dynamics_parallel",
    "load_size",
    "mass_matrix",
    "mass_matrix_batch",
    "one_state",
    "packed_size",
    "tip_jacobian",
    "tip_pose",
    "tree_inverse_dynamics",
    "tree_inverse_dynamics_parallel",
    "tree_mass_matrix",
    "tree_tip_jacobian",
    "tree_tip_pose",
    "unpack",
]
