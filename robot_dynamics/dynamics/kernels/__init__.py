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
    cache.py          the guard that clears numba's disk cache of these modules when any of their sources changed

This package's names below are the kernels' public face (fast.py and tables.py import them from here).
"""

from __future__ import annotations

from robot_dynamics.dynamics.kernels.cache import clear_if_stale

clear_if_stale()  # before the first module with compiled code is imported (terms.py compiles at its import)

from robot_dynamics.dynamics.kernels.algebra import unpack  # noqa: E402
from robot_dynamics.dynamics.kernels.configuration import (  # noqa: E402
    mass_matrix,
    mass_matrix_batch,
    tip_jacobian,
    tip_pose,
)
from robot_dynamics.dynamics.kernels.layout import (  # noqa: E402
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
from robot_dynamics.dynamics.kernels.terms import (  # noqa: E402
    block_rows,
    inverse_dynamics,
    inverse_dynamics_parallel,
)
from robot_dynamics.dynamics.kernels.trees import (  # noqa: E402
    tree_inverse_dynamics,
    tree_inverse_dynamics_parallel,
    tree_mass_matrix,
    tree_tip_jacobian,
    tree_tip_pose,
)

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
    "block_rows",
    "inverse_dynamics",
    "inverse_dynamics_parallel",
    "load_size",
    "mass_matrix",
    "mass_matrix_batch",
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
