"""The shared forward pass, from the base out, and the pose and body algebra it is made of.

Poses are 3x4 affine blocks held in registers as row-major 12-tuples. `_forward_pass` works out Δ_k for every
joint and, in the mode its kernel asks for (layout.py: GEOMETRY, BODIES, TERMS), the pseudo-inertias P_k or the
wrenches of A_k P_k and V_k P_k and m_k T_k r̄_k, and leaves in `work` what the kernel's backward pass reads.
Every function here is `inline="always"`: left to LLVM they stay calls that pass tuples through memory.
"""

from __future__ import annotations

import numpy as np

from robot_dynamics.dynamics.kernels.algebra import _add, _at, _axpy, _cross, _dot, _store, _sym_apply
from robot_dynamics.dynamics.kernels.jit import njit
from robot_dynamics.dynamics.kernels.layout import (
    _IDENTITY,
    BODIES,
    FIRST,
    FRAME,
    GRAVITY_FIRST,
    GRAVITY_MASS,
    KIND,
    LOAD_TIP,
    MASS,
    SIGMA,
    TERMS,
    WORK_CORIOLIS,
    WORK_FIRST,
    WORK_GRAVITY_MASS,
    WORK_INERTIA,
    WORK_M,
    WORK_MC,
    WORK_OMEGA,
    WORK_SIGMA,
    WORK_V,
)
from robot_dynamics.spatial import REVOLUTE


# ====================================================================== poses and bodies
@njit(cache=True, inline="always")
def _row_times_frame(m0, m1, m2, m3, links, k):
    """One row of M F_k: (m0 m1 m2 m3) times the fixed 3x4 transform F_k (with its implicit last row 0 0 0 1)."""
    f = FRAME
    return (
        m0 * links[k, f + 0] + m1 * links[k, f + 4] + m2 * links[k, f + 8],
        m0 * links[k, f + 1] + m1 * links[k, f + 5] + m2 * links[k, f + 9],
        m0 * links[k, f + 2] + m1 * links[k, f + 6] + m2 * links[k, f + 10],
        m0 * links[k, f + 3] + m1 * links[k, f + 7] + m2 * links[k, f + 11] + m3,
    )


@njit(cache=True, inline="always")
def _compose(M, links, k):
    """B_k = M_{k−1} F_k, 3x4 affine blocks as row-major 12-tuples."""
    return (
        _row_times_frame(M[0], M[1], M[2], M[3], links, k)
        + _row_times_frame(M[4], M[5], M[6], M[7], links, k)
        + _row_times_frame(M[8], M[9], M[10], M[11], links, k)
    )


@njit(cache=True, inline="always")
def _joint_motion(B, prismatic, q):
    """M = B exp(Q_z q): B turned by q about its z axis (revolute) or shifted by q along it (prismatic)."""
    if prismatic:
        return (
            B[0], B[1], B[2], B[3] + q * B[2],
            B[4], B[5], B[6], B[7] + q * B[6],
            B[8], B[9], B[10], B[11] + q * B[10],
        )  # fmt: skip
    c, s = np.cos(q), np.sin(q)
    return (
        c * B[0] + s * B[1], c * B[1] - s * B[0], B[2], B[3],
        c * B[4] + s * B[5], c * B[5] - s * B[4], B[6], B[7],
        c * B[8] + s * B[9], c * B[9] - s * B[8], B[10], B[11],
    )  # fmt: skip


@njit(cache=True, inline="always")
def _generator_twist(B, prismatic):
    """Δ_k = B Q_z B⁻¹ as a twist (ω, v): revolute ω = z_B, v = p_B × ω; prismatic ω = 0, v = z_B."""
    z = (B[2], B[6], B[10])
    if prismatic:
        return (0.0, 0.0, 0.0), z
    return z, _cross((B[3], B[7], B[11]), z)


@njit(cache=True, inline="always")
def _pseudo_inertia(M, links, k):
    """P_k = M J' Mᵀ = [[Σ, m c], [m cᵀ, m]]: Σ = R Σ' Rᵀ + h pᵀ + p hᵀ + m p pᵀ, m c = h + m p, h = R (m c)'."""
    S = (
        links[k, SIGMA], links[k, SIGMA + 1], links[k, SIGMA + 2],
        links[k, SIGMA + 3], links[k, SIGMA + 4], links[k, SIGMA + 5],
    )  # fmt: skip
    h = (links[k, FIRST], links[k, FIRST + 1], links[k, FIRST + 2])
    m = links[k, MASS]
    r0, r1, r2 = (M[0], M[1], M[2]), (M[4], M[5], M[6]), (M[8], M[9], M[10])
    p = (M[3], M[7], M[11])
    u0, u1, u2 = _sym_apply(S, r0), _sym_apply(S, r1), _sym_apply(S, r2)  # Σ' Rᵀ, column by column
    c = (_dot(r0, h), _dot(r1, h), _dot(r2, h))  # the docstring's h: the first moment about p, in base axes
    mp = (m * p[0], m * p[1], m * p[2])
    e = _axpy(0.5, mp, c)  # c pᵀ + p cᵀ + m p pᵀ = e pᵀ + p eᵀ, one product fewer
    sigma = (
        _dot(r0, u0) + 2.0 * e[0] * p[0],
        _dot(r1, u1) + 2.0 * e[1] * p[1],
        _dot(r2, u2) + 2.0 * e[2] * p[2],
        _dot(r0, u1) + e[0] * p[1] + p[0] * e[1],
        _dot(r0, u2) + e[0] * p[2] + p[0] * e[2],
        _dot(r1, u2) + e[1] * p[2] + p[1] * e[2],
    )
    return sigma, _add(c, mp), m


@njit(cache=True, inline="always")
def _twist_wrench(omega, v, sigma, mc, m):
    """(n, f) of X P, X = [[ω×, v], [0, 0]]: n = axial(ω× Σ) + m c × v = tr(Σ) ω − Σ ω + m c × v, f = ω × m c + m v."""
    tr = sigma[0] + sigma[1] + sigma[2]
    s_omega = _sym_apply(sigma, omega)
    n = _add(_axpy(tr, omega, (-s_omega[0], -s_omega[1], -s_omega[2])), _cross(mc, v))
    f = _axpy(m, v, _cross(omega, mc))
    return n, f


@njit(cache=True, inline="always")
def _velocity_product_wrench(G_omega, G_nu, Omega, nu, sigma, mc, m):
    """(n, f) of V P for V = G + W² = [[G_ω× + Ω×Ω×, u], [0, 0]], u = G_ν + Ω × ν (the twist G plus the square of W).

    n = tr(Σ) G_ω − Σ G_ω + (Σ Ω) × Ω + m c × u,  f = G_ω × m c + Ω × (Ω × m c) + m u;
    (Σ Ω) × Ω = axial(Ω×Ω× Σ) is the gyroscopic moment Ω × I Ω about the base origin.
    """
    u = _add(G_nu, _cross(Omega, nu))
    tr = sigma[0] + sigma[1] + sigma[2]
    s_g = _sym_apply(sigma, G_omega)
    gyroscopic = _cross(_sym_apply(sigma, Omega), Omega)
    n = _add(_axpy(tr, G_omega, (-s_g[0], -s_g[1], -s_g[2])), _add(gyroscopic, _cross(mc, u)))
    f = _axpy(m, u, _add(_cross(G_omega, mc), _cross(Omega, _cross(Omega, mc))))
    return n, f


@njit(cache=True, inline="always")
def _tip_point(M, loads):
    """The tip origin in the base frame: M_n applied to the tip frame's origin in M_n."""
    t = LOAD_TIP
    return (
        M[0] * loads[t + 3] + M[1] * loads[t + 7] + M[2] * loads[t + 11] + M[3],
        M[4] * loads[t + 3] + M[5] * loads[t + 7] + M[6] * loads[t + 11] + M[7],
        M[8] * loads[t + 3] + M[9] * loads[t + 7] + M[10] * loads[t + 11] + M[11],
    )


# ====================================================================== the shared forward pass
@njit(cache=True, inline="always")
def _forward_pass(links, q, qd, qdd, s, work, mode):
    """From the base out, joint by joint: Δ_k into work, and what `mode` asks for besides; returns M_n.

    States are one (n,) or sample s of a batch (N, n), read in place (a view per call costs); q̇ and q̈ are read
    in mode TERMS only (the other modes pass q for them). Everything of joint k is used while it is in registers:
    only what a later, backward pass needs goes to `work`.
    """
    M = _IDENTITY
    zero = (0.0, 0.0, 0.0)
    W_omega, W_nu = zero, zero  # W_{k−1}
    G_omega, G_nu = zero, zero  # Σ_{k≤j} [W_{k−1}, Δ_k] q̇_k, the twist part of V_j = G_j + W_j²
    A_omega, A_nu = zero, zero  # A_j
    for k in range(links.shape[0]):
        prismatic = links[k, KIND] != REVOLUTE
        B = _compose(M, links, k)  # joint k's frame before its motion: T_{k−1} before_k
        omega, v = _generator_twist(B, prismatic)  # Δ_k
        M = _joint_motion(B, prismatic, _at(q, s, k))
        _store(work, k, WORK_OMEGA, omega)
        _store(work, k, WORK_V, v)
        if mode == BODIES:
            sigma, mc, m = _pseudo_inertia(M, links, k)  # P_k
            for i in range(6):
                work[k, WORK_SIGMA + i] = sigma[i]
            _store(work, k, WORK_MC, mc)
            work[k, WORK_M] = m
        elif mode == TERMS:
            qd_k, qdd_k = _at(qd, s, k), _at(qdd, s, k)
            # [W_{k−1}, Δ_k] = (Ω × ω, Ω × v − ω × ν)
            G_omega = _axpy(qd_k, _cross(W_omega, omega), G_omega)
            G_nu = _axpy(qd_k, _add(_cross(W_omega, v), _cross(W_nu, omega)), G_nu)
            W_omega, W_nu = _axpy(qd_k, omega, W_omega), _axpy(qd_k, v, W_nu)
            A_omega, A_nu = _axpy(qdd_k, omega, A_omega), _axpy(qdd_k, v, A_nu)
            sigma, mc, m = _pseudo_inertia(M, links, k)  # P_k
            n_a, f_a = _twist_wrench(A_omega, A_nu, sigma, mc, m)  # A_k P_k
            n_v, f_v = _velocity_product_wrench(G_omega, G_nu, W_omega, W_nu, sigma, mc, m)  # V_k P_k
            g0, gm = GRAVITY_FIRST, links[k, GRAVITY_MASS]
            first = (  # m_k T_k r̄_k = R_M after'(m r̄) + m p_M
                M[0] * links[k, g0] + M[1] * links[k, g0 + 1] + M[2] * links[k, g0 + 2] + gm * M[3],
                M[4] * links[k, g0] + M[5] * links[k, g0 + 1] + M[6] * links[k, g0 + 2] + gm * M[7],
                M[8] * links[k, g0] + M[9] * links[k, g0 + 1] + M[10] * links[k, g0 + 2] + gm * M[11],
            )
            _store(work, k, WORK_INERTIA, n_a)
            _store(work, k, WORK_INERTIA + 3, f_a)
            _store(work, k, WORK_CORIOLIS, n_v)
            _store(work, k, WORK_CORIOLIS + 3, f_v)
            _store(work, k, WORK_FIRST, first)
            work[k, WORK_GRAVITY_MASS] = gm
    return M
