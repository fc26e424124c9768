"""The kernels of a configuration q alone: the mass matrix D(q) (one or a batch over the pool), the tip's
Jacobian and the tip's pose, each a forward pass (mode BODIES or GEOMETRY) and a backward pass over `work`."""

from __future__ import annotations

from robot_dynamics.dynamics.kernels.algebra import _add, _cross, _dot, _load, unpack
from robot_dynamics.dynamics.kernels.checks import _check_configurations
from robot_dynamics.dynamics.kernels.forward import _forward_pass, _tip_point, _twist_wrench
from robot_dynamics.dynamics.kernels.jit import njit, prange
from robot_dynamics.dynamics.kernels.layout import (
    BODIES,
    GEOMETRY,
    LOAD_TIP,
    WORK_M,
    WORK_MC,
    WORK_OMEGA,
    WORK_SIGMA,
    WORK_V,
)


# ====================================================================== the mass matrix
@njit(cache=True)
def _mass_matrix_into(links, q, D, work):
    """D_ic = D_ci = ⟨Δ_c P̄_c, Δ_i⟩ for i ≤ c, with P̄_c = Σ_{j≥c} P_j the composite pseudo-inertia."""
    n = links.shape[0]
    _forward_pass(links, q, q, q, 0, work, BODIES)
    sigma = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    mc = (0.0, 0.0, 0.0)
    m = 0.0
    for c in range(n - 1, -1, -1):
        S = WORK_SIGMA
        sigma = (
            sigma[0] + work[c, S], sigma[1] + work[c, S + 1], sigma[2] + work[c, S + 2],
            sigma[3] + work[c, S + 3], sigma[4] + work[c, S + 4], sigma[5] + work[c, S + 5],
        )  # fmt: skip
        mc = _add(mc, _load(work, c, WORK_MC))
        m += work[c, WORK_M]
        n_c, f_c = _twist_wrench(_load(work, c, WORK_OMEGA), _load(work, c, WORK_V), sigma, mc, m)  # Δ_c P̄_c
        for i in range(c + 1):
            D[i, c] = _dot(n_c, _load(work, i, WORK_OMEGA)) + _dot(f_c, _load(work, i, WORK_V))
            D[c, i] = D[i, c]


@njit(cache=True)
def mass_matrix(packed, q, D):
    """D (n, n) ← D(q)."""
    links, _, work = unpack(packed)
    n = links.shape[0]
    _check_configurations(n, q, q.ndim == 1 and D.shape == (n, n))
    _mass_matrix_into(links, q, D, work)


@njit(cache=True, parallel=True)
def mass_matrix_batch(packed, chunk_work, q, D, chunks):
    """D (N, n, n) ← D(q) for N configurations (N, n), in `chunks` pieces over the thread pool."""
    links = unpack(packed)[0]
    n, N = links.shape[0], q.shape[0]
    _check_configurations(n, q, D.shape == (N, n, n))
    for c in prange(chunks):
        work = chunk_work[c]
        for s in range(c * N // chunks, (c + 1) * N // chunks):
            _mass_matrix_into(links, q[s], D[s], work)


# ====================================================================== the tip's pose and Jacobian
@njit(cache=True)
def _tip_jacobian_into(links, loads, q, J, work):
    """J[:, k] = (v_k + ω_k × p, ω_k): Δ_k applied to the tip origin p, linear rows first."""
    p = _tip_point(_forward_pass(links, q, q, q, 0, work, GEOMETRY), loads)
    for k in range(links.shape[0]):
        omega, v = _load(work, k, WORK_OMEGA), _load(work, k, WORK_V)
        w = _cross(omega, p)
        for i in range(3):
            J[i, k] = v[i] + w[i]
            J[3 + i, k] = omega[i]


@njit(cache=True)
def tip_jacobian(packed, q, J):
    """J (6, n) ← the tip Jacobian at q (n,), or J (N, 6, n) ← those at the rows of q (N, n)."""
    links, loads, work = unpack(packed)
    n = links.shape[0]
    if q.ndim == 1:
        _check_configurations(n, q, J.shape == (6, n))
        _tip_jacobian_into(links, loads, q, J, work)
    else:
        _check_configurations(n, q, J.shape == (q.shape[0], 6, n))
        for s in range(q.shape[0]):
            _tip_jacobian_into(links, loads, q[s], J[s], work)


@njit(cache=True)
def _tip_pose_into(links, loads, q, T, work):
    """T (4, 4) ← T_n · tip = M_n · (after'_n tip): the tip frame in the base frame."""
    M = _forward_pass(links, q, q, q, 0, work, GEOMETRY)
    tip = loads[LOAD_TIP : LOAD_TIP + 12]
    for r in range(3):
        for c in range(4):
            T[r, c] = M[4 * r] * tip[c] + M[4 * r + 1] * tip[4 + c] + M[4 * r + 2] * tip[8 + c]
        T[r, 3] += M[4 * r + 3]
    T[3, 0], T[3, 1], T[3, 2], T[3, 3] = 0.0, 0.0, 0.0, 1.0


@njit(cache=True)
def tip_pose(packed, q, T):
    """T (4, 4) ← the tip pose at q (n,), or T (N, 4, 4) ← those at the rows of q (N, n)."""
    links, loads, work = unpack(packed)
    n = links.shape[0]
    if q.ndim == 1:
        _check_configurations(n, q, T.shape == (4, 4))
        _tip_pose_into(links, loads, q, T, work)
    else:
        _check_configurations(n, q, T.shape == (q.shape[0], 4, 4))
        for s in range(q.shape[0]):
            _tip_pose_into(links, loads, q[s], T[s], work)
