"""The tree kernels: mimic joints and moving branches (terms, mass matrix, tip Jacobian and pose).

A model with mimic joints or moving branches is a tree, taken as paths (docs/model.md#mimic-joints): each path is a
chain from the base to a leaf with its own rows of `links` and its own loads, run through the chain passes (terms.py,
configuration.py).
Path row r is driven by independent joint d = coords[r, 0] as q_r = coords[r, 1] q_d + coords[r, 2] (q̇, q̈ by the
multiplier alone), and its torques go back through the same multiplier: τ = Gᵀ τ_full, D = Gᵀ D_full G. A body
belongs to one path only (its rows in the others are massless), so summing over the paths counts it once.
`bounds` (2, P + 1): each path's first row in `links` and first entry in `path_loads`; path 0 is the chain to the
tip and carries the tip and the wrench; the friction and the drives are the independent joints' own (`loads`).
"""

from __future__ import annotations

from robot_dynamics.dynamics.kernels.algebra import _at, _put
from robot_dynamics.dynamics.kernels.checks import _check_configurations, _check_states
from robot_dynamics.dynamics.kernels.configuration import _mass_matrix_into, _tip_jacobian_into, _tip_pose_into
from robot_dynamics.dynamics.kernels.jit import njit, prange
from robot_dynamics.dynamics.kernels.layout import (
    DRIVE_COLUMNS,
    FRICTION_COLUMNS,
    LOAD_DRIVEN,
    LOAD_FRICTION,
    ROW_CORIOLIS,
    ROW_DRIVE,
    ROW_EXTERNAL,
    ROW_FRICTION,
    ROW_GRAVITY,
    ROW_INERTIA,
    ROW_TOTAL,
    ROWS,
)
from robot_dynamics.dynamics.kernels.terms import _drive, _friction, _sample_into


@njit(cache=True, inline="always")
def _tree_dof(loads):
    """The number of independent joints: the joint loads vector holds their friction and drives."""
    return (loads.shape[0] - LOAD_FRICTION) // (FRICTION_COLUMNS + DRIVE_COLUMNS)


@njit(cache=True)  # not inlined: numba prunes the other ndim branch only in a function of its own, as in _put
def _add_at(out, row, s, k, value):
    """out[row, k] += value for one state's block, out[row, s, k] += value for a batch's."""
    if out.ndim == 2:
        out[row, k] += value
    else:
        out[row, s, k] += value


@njit(cache=True)
def _value(out, row, s, k):
    """out[row, k] for one state's block, out[row, s, k] for a batch's."""
    if out.ndim == 2:
        return out[row, k]
    return out[row, s, k]


@njit(cache=True, inline="always")
def _gather(coords, x, s, states, row, stop, offset):
    """states[row, r] ← multiplier · x_d (+ offset) for the path rows r < stop: the full state from the independent."""
    for r in range(stop):
        value = coords[r, 1] * _at(x, s, int(coords[r, 0]))
        states[row, r] = value + coords[r, 2] if offset else value


@njit(cache=True, inline="always")
def _tree_sample_into(links, bounds, path_loads, coords, loads, q, qd, qdd, s, out, work, states, partial):
    """out[:, s] ← every term of the independent joints: each path's terms (D q̈, h, C, Jᵀw) projected by Gᵀ, then
    τ_f and τ_drive of the independent joints, and τ (added in the order Terms adds them)."""
    R, n = links.shape[0], q.shape[-1]
    _gather(coords, q, s, states, 0, R, True)
    _gather(coords, qd, s, states, 1, R, False)
    _gather(coords, qdd, s, states, 2, R, False)
    for p in range(bounds.shape[1] - 1):
        a, b = bounds[0, p], bounds[0, p + 1]
        _sample_into(
            links[a:b],
            path_loads[bounds[1, p] : bounds[1, p + 1]],
            states[0, a:b],
            states[1, a:b],
            states[2, a:b],
            0,
            partial[:, a:b],
            work[a:b],
            False,
            False,
        )
    for k in range(n):
        for row in range(ROWS):
            _put(out, row, s, k, 0.0)
    for r in range(R):
        d, multiplier = int(coords[r, 0]), coords[r, 1]
        for row in (ROW_INERTIA, ROW_CORIOLIS, ROW_GRAVITY, ROW_EXTERNAL):
            _add_at(out, row, s, d, multiplier * partial[row, r])
    driven = loads[LOAD_DRIVEN] != 0.0
    for k in range(n):
        qd_k = _at(qd, s, k)
        friction = _friction(loads, k, qd_k)
        _put(out, ROW_FRICTION, s, k, friction)
        total = (
            _value(out, ROW_INERTIA, s, k)
            + _value(out, ROW_CORIOLIS, s, k)
            + _value(out, ROW_GRAVITY, s, k)
            + friction
            + _value(out, ROW_EXTERNAL, s, k)
        )
        if driven:
            drive = _drive(loads, n, k, qd_k, _at(qdd, s, k))
            _put(out, ROW_DRIVE, s, k, drive)
            total = total + drive
        _put(out, ROW_TOTAL, s, k, total)


@njit(cache=True)
def _tree_samples_into(links, bounds, path_loads, coords, loads, q, qd, qdd, out, work, states, partial, start, stop):
    """Samples start..stop−1 of a batch; a call, not inlined, so that parfors never analyses the pass."""
    for s in range(start, stop):
        _tree_sample_into(links, bounds, path_loads, coords, loads, q, qd, qdd, s, out, work, states, partial)


@njit(cache=True)
def tree_inverse_dynamics(links, bounds, path_loads, coords, loads, work, states, partial, q, qd, qdd, out):
    """out (7, n) ← the terms of one state (n,), or out (7, N, n) ← those of N states (N, n), one thread."""
    _check_states(_tree_dof(loads), q, qd, qdd, out, ROWS)
    for s in range(1 if q.ndim == 1 else q.shape[0]):
        _tree_sample_into(links, bounds, path_loads, coords, loads, q, qd, qdd, s, out, work, states, partial)


@njit(cache=True, parallel=True)
def tree_inverse_dynamics_parallel(
    links, bounds, path_loads, coords, loads, chunk_work, chunk_states, chunk_partial, q, qd, qdd, out, chunks
):
    """out (7, N, n) ← the terms of N states, in `chunks` contiguous pieces over the thread pool."""
    _check_states(_tree_dof(loads), q, qd, qdd, out, ROWS)
    N = q.shape[0]
    for c in prange(chunks):
        start, stop = c * N // chunks, (c + 1) * N // chunks
        _tree_samples_into(
            links,
            bounds,
            path_loads,
            coords,
            loads,
            q,
            qd,
            qdd,
            out,
            chunk_work[c],
            chunk_states[c],
            chunk_partial[c],
            start,
            stop,
        )


@njit(cache=True)
def _tree_mass_matrix_into(links, bounds, coords, q, D, work, states, block):
    """D = Σ_paths G_pᵀ D_p G_p: each path's mass matrix, its rows and columns sent to their independent joints."""
    _gather(coords, q, 0, states, 0, links.shape[0], True)
    D[:, :] = 0.0
    for p in range(bounds.shape[1] - 1):
        a, b = bounds[0, p], bounds[0, p + 1]
        m = b - a
        _mass_matrix_into(links[a:b], states[0, a:b], block[:m, :m], work[a:b])
        for i in range(m):
            di, mi = int(coords[a + i, 0]), coords[a + i, 1]
            for c in range(m):
                D[di, int(coords[a + c, 0])] += mi * coords[a + c, 1] * block[i, c]


@njit(cache=True)
def tree_mass_matrix(links, bounds, coords, loads, work, states, block, q, D):
    """D (n, n) ← D(q) at q (n,), or D (N, n, n) ← D at the rows of q (N, n)."""
    n = _tree_dof(loads)
    if q.ndim == 1:
        _check_configurations(n, q, D.shape == (n, n))
        _tree_mass_matrix_into(links, bounds, coords, q, D, work, states, block)
    else:
        _check_configurations(n, q, D.shape == (q.shape[0], n, n))
        for s in range(q.shape[0]):
            _tree_mass_matrix_into(links, bounds, coords, q[s], D[s], work, states, block)


@njit(cache=True)
def _tree_tip_jacobian_into(links, bounds, path_loads, coords, q, J, work, states, jacobian):
    """J = J_0 G_0: the Jacobian of path 0 (the chain to the tip), its columns sent to their independent joints."""
    b, lb = bounds[0, 1], bounds[1, 1]
    _gather(coords, q, 0, states, 0, b, True)
    _tip_jacobian_into(links[:b], path_loads[:lb], states[0, :b], jacobian, work[:b])
    J[:, :] = 0.0
    for r in range(b):
        d, multiplier = int(coords[r, 0]), coords[r, 1]
        for i in range(6):
            J[i, d] += multiplier * jacobian[i, r]


@njit(cache=True)
def tree_tip_jacobian(links, bounds, path_loads, coords, loads, work, states, jacobian, q, J):
    """J (6, n) ← the tip Jacobian at q (n,), or J (N, 6, n) ← those at the rows of q (N, n)."""
    n = _tree_dof(loads)
    if q.ndim == 1:
        _check_configurations(n, q, J.shape == (6, n))
        _tree_tip_jacobian_into(links, bounds, path_loads, coords, q, J, work, states, jacobian)
    else:
        _check_configurations(n, q, J.shape == (q.shape[0], 6, n))
        for s in range(q.shape[0]):
            _tree_tip_jacobian_into(links, bounds, path_loads, coords, q[s], J[s], work, states, jacobian)


@njit(cache=True)
def tree_tip_pose(links, bounds, path_loads, coords, loads, work, states, q, T):
    """T (4, 4) ← the tip pose at q (n,), or T (N, 4, 4) ← those at the rows of q (N, n): path 0's."""
    n = _tree_dof(loads)
    b, lb = bounds[0, 1], bounds[1, 1]
    if q.ndim == 1:
        _check_configurations(n, q, T.shape == (4, 4))
        _gather(coords, q, 0, states, 0, b, True)
        _tip_pose_into(links[:b], path_loads[:lb], states[0, :b], T, work[:b])
    else:
        _check_configurations(n, q, T.shape == (q.shape[0], 4, 4))
        for s in range(q.shape[0]):
            _gather(coords, q, s, states, 0, b, True)
            _tip_pose_into(links[:b], path_loads[:lb], states[0, :b], T[s], work[:b])
