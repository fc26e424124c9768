"""The arrays the compiled kernels read, built once from a Chain and its loads (numpy, no compiled code).

- `links` (n, 27): each joint's axis turned onto z of its frame (before_k ← before_k R_a, after_k ← R_aᵀ after_k),
  so that exp(Q_k q_k) is a plane rotation or a z shift; after_k and before_{k+1} merged into one fixed transform
  per joint; link k's pseudo-inertia stored in the joint frame M_k (after_k J_k after_kᵀ), so T_k is never formed.
- `loads` (22 + 3n,): gravity, the tip frame in M_n, the external wrench and the friction coefficients.

The column layouts are kernels.py's constants (defined there, next to the code that reads them).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.chain import Chain
from robot_dynamics.dynamics.kernels import (
    FIRST,
    FRAME,
    GRAVITY_FIRST,
    GRAVITY_MASS,
    KIND,
    LINK_COLUMNS,
    LOAD_FRICTION,
    LOAD_GRAVITY,
    LOAD_TIP,
    LOAD_WRENCH,
    MASS,
    SIGMA,
)
from robot_dynamics.errors import ModelError
from robot_dynamics.spatial import PRISMATIC, REVOLUTE

Vector = NDArray[np.float64]
Matrix = NDArray[np.float64]

_AXIS_TOLERANCE = 1e-9


class Tables(NamedTuple):
    """A chain's kernel arrays: `links` (n, 27) and `loads` (22 + 3n,), laid out as kernels.py's constants say."""

    links: Matrix
    loads: Vector


def chain_tables(chain: Chain, friction: Matrix | None = None, wrench: Vector | None = None) -> Tables:
    """The kernel arrays of a chain with its loads.

    friction: (n, 3) rows (viscous, coulomb, smoothing), τ_f = viscous q̇ + coulomb tanh(q̇ / smoothing), default none;
    wrench: (7,) = (f, m, 1.0 if given in the tip frame else 0.0), the wrench the robot exerts at the tip origin,
    default none.
    """
    n = chain.dof
    friction = np.zeros((n, 3)) if friction is None else np.asarray(friction, dtype=np.float64)
    wrench = np.zeros(7) if wrench is None else np.asarray(wrench, dtype=np.float64)
    if friction.shape != (n, 3) or wrench.shape != (7,):
        raise ModelError(
            f"kernel tables: friction must be ({n}, 3) and the wrench (7,), got {friction.shape} and {wrench.shape}"
        )
    links, tip = _links(chain)
    loads = np.zeros(LOAD_FRICTION + 3 * n)
    loads[LOAD_GRAVITY : LOAD_GRAVITY + 3] = chain.gravity
    loads[LOAD_TIP:LOAD_WRENCH] = tip.ravel()
    loads[LOAD_WRENCH:LOAD_FRICTION] = wrench
    loads[LOAD_FRICTION:] = friction.ravel()
    return Tables(links, loads)


def _links(chain: Chain) -> tuple[Matrix, Matrix]:
    """The per-joint table, and the tip frame in the last joint frame M_n as a 3x4 block."""
    if not np.all(np.isin(chain.kinds, (REVOLUTE, PRISMATIC))):
        raise ModelError(f"joint kinds must be {REVOLUTE} (revolute) or {PRISMATIC} (prismatic), got {chain.kinds}")
    n = chain.dof
    links = np.zeros((n, LINK_COLUMNS))
    after_prev = np.eye(4)
    for k in range(n):
        Ra = _rotation_onto_z(chain.axes[k], k)
        before = chain.before[k] @ Ra
        after = Ra.T @ chain.after[k]
        links[k, KIND] = float(chain.kinds[k])
        links[k, FRAME : FRAME + 12] = (after_prev @ before)[:3].ravel()
        J = after @ chain.pseudo_inertia[k] @ after.T
        links[k, SIGMA : SIGMA + 6] = J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]
        links[k, FIRST : FIRST + 3] = J[:3, 3]
        links[k, MASS] = J[3, 3]
        m = float(chain.mass[k])
        links[k, GRAVITY_FIRST : GRAVITY_FIRST + 3] = m * (after[:3, :3] @ chain.com[k] + after[:3, 3])
        links[k, GRAVITY_MASS] = m
        after_prev = after
    return links, (after_prev @ chain.tip)[:3]


def _rotation_onto_z(axis: Vector, k: int) -> Matrix:
    """A rotation R_a (4x4) with R_a e_z = a, so that exp(Q_a q) = R_a exp(Q_z q) R_aᵀ."""
    a = np.asarray(axis, dtype=float)
    norm = float(np.linalg.norm(a))
    if not abs(norm - 1.0) <= _AXIS_TOLERANCE:
        raise ModelError(f"joint {k + 1}: axis {a.tolist()} is not a unit vector (|a| = {norm:.12g})")
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = helper - (helper @ a) * a
    x /= np.linalg.norm(x)
    R = np.eye(4)
    R[:3, 0], R[:3, 1], R[:3, 2] = x, np.cross(a, x), a
    return R
