"""The arrays the compiled kernels read, built once from a Chain and its loads (numpy, no compiled code).

- `links` (n, 27): each joint's axis turned onto z of its frame (before_k ← before_k R_a, after_k ← R_aᵀ after_k),
  so that exp(Q_k q_k) is a plane rotation or a z shift; after_k and before_{k+1} merged into one fixed transform
  per joint; link k's pseudo-inertia stored in the joint frame M_k (after_k J_k after_kᵀ), so T_k is never formed.
- `loads` (23 + 7n,): gravity, the tip frame in M_n, the external wrench, the friction coefficients and the drives.
- a tree (mimic joints, moving branches): every path's `links` one after the other, each path's loads, and the
  coordinate map of every path row (`tree_tables`).

The column layouts are the constants of kernels/layout.py (the kernels read them from there).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.chain import Chain
from robot_dynamics.dynamics.kernels import (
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
    SIGMA,
    load_size,
)
from robot_dynamics.errors import ModelError
from robot_dynamics.spatial import PRISMATIC, REVOLUTE

Vector = NDArray[np.float64]
Matrix = NDArray[np.float64]

_AXIS_TOLERANCE = 1e-9


class Tables(NamedTuple):
    """A chain's kernel arrays: `links` (n, 27) and `loads` (23 + 7n,), laid out as kernels/layout.py says."""

    links: Matrix
    loads: Vector


class TreeTables(NamedTuple):
    """A tree's kernel arrays (kernels/trees.py): every path's chain table and loads, one after the other, the
    path bounds (2, P + 1), the coordinate map (R, 3) of the path rows, and the independent joints' loads."""

    links: Matrix
    bounds: NDArray[np.int64]
    path_loads: Vector
    coordinates: Matrix
    loads: Vector


def chain_tables(
    chain: Chain, friction: Matrix | None = None, wrench: Vector | None = None, drives: Matrix | None = None
) -> Tables:
    """The kernel arrays of a chain with its loads.

    friction: (n, 3) rows (viscous, coulomb, smoothing), τ_f = viscous q̇ + coulomb tanh(q̇ / smoothing), default none;
    wrench: (7,) = (f, m, 1.0 if given in the tip frame else 0.0), the wrench the robot exerts at the tip origin,
    default none; drives: (n, 4) rows (armature, viscous, coulomb for q̇ ≥ 0, for q̇ < 0), joint side, default none.
    """
    n = chain.dof
    links, tip = _links(chain)
    return Tables(links, _loads(n, chain.gravity, tip, friction, wrench, drives))


def tree_tables(
    paths: list[Chain],
    coordinates: list[Matrix],
    dof: int,
    friction: Matrix | None = None,
    wrench: Vector | None = None,
    drives: Matrix | None = None,
) -> TreeTables:
    """The kernel arrays of a tree given as paths: path 0 (the chain to the tip) carries the tip and the wrench;
    coordinates[p] (n_p, 3) holds each path row's (independent joint, multiplier, offset); friction (dof, 3) and
    drives (dof, 4) are the independent joints' own."""
    if len(paths) != len(coordinates) or not paths:
        raise ModelError(f"kernel tables: {len(paths)} paths but {len(coordinates)} coordinate maps")
    tables = []
    for p, chain in enumerate(paths):
        if coordinates[p].shape != (chain.dof, 3):
            raise ModelError(
                f"kernel tables: path {p} has {chain.dof} joints but a coordinate map {coordinates[p].shape}"
            )
        tables.append(chain_tables(chain, wrench=wrench if p == 0 else None))
    rows = np.cumsum([0] + [t.links.shape[0] for t in tables])
    entries = np.cumsum([0] + [t.loads.shape[0] for t in tables])
    coords = np.concatenate(coordinates)
    if np.any(coords[:, 0] < 0) or np.any(coords[:, 0] >= dof) or np.any(coords[:, 0] != np.round(coords[:, 0])):
        raise ModelError(f"kernel tables: the coordinate map names joints outside 0 … {dof - 1}")
    joint_loads = _loads(dof, np.zeros(3), np.eye(4)[:3], friction, None, drives)
    return TreeTables(
        np.concatenate([t.links for t in tables]),
        np.array([rows, entries], dtype=np.int64),
        np.concatenate([t.loads for t in tables]),
        np.ascontiguousarray(coords, dtype=np.float64),
        joint_loads,
    )


def _loads(
    n: int, gravity: Vector, tip: Matrix, friction: Matrix | None, wrench: Vector | None, drives: Matrix | None
) -> Vector:
    """The loads vector (see kernels/layout.py): gravity, the tip block, the wrench, friction and drives, checked."""
    friction = np.zeros((n, FRICTION_COLUMNS)) if friction is None else np.asarray(friction, dtype=np.float64)
    wrench = np.zeros(7) if wrench is None else np.asarray(wrench, dtype=np.float64)
    drives = np.zeros((n, DRIVE_COLUMNS)) if drives is None else np.asarray(drives, dtype=np.float64)
    if friction.shape != (n, FRICTION_COLUMNS) or wrench.shape != (7,) or drives.shape != (n, DRIVE_COLUMNS):
        raise ModelError(
            f"kernel tables: friction must be ({n}, 3), the wrench (7,) and the drives ({n}, 4), got "
            f"{friction.shape}, {wrench.shape} and {drives.shape}"
        )
    loads = np.zeros(load_size(n))
    loads[LOAD_GRAVITY : LOAD_GRAVITY + 3] = gravity
    loads[LOAD_TIP:LOAD_WRENCH] = tip.ravel()
    loads[LOAD_WRENCH:LOAD_DRIVEN] = wrench
    loads[LOAD_DRIVEN] = 1.0 if np.any(drives) else 0.0
    loads[LOAD_FRICTION : LOAD_FRICTION + FRICTION_COLUMNS * n] = friction.ravel()
    loads[LOAD_FRICTION + FRICTION_COLUMNS * n :] = drives.ravel()
    return loads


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
