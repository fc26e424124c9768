"""The compiled passes (numba): one forward pass over the joints, and the kernels built on it.

Every kernel reads the (n, 27) chain table `links` and the `loads` vector that tables.py builds, writes into
arrays its caller allocated, and works in a per-model scratch table `work` (one row per joint) instead of
allocating. The forward pass goes from the base out, in the mode its kernel asks for, and leaves in `work` what
the kernel's backward pass reads (see fast.py's docstring for the sums). The kernels keep the GIL, so one model's
scratch is never in use by two calls at once.

All compiled code lives in this one file on purpose: numba's on-disk cache of a function is invalidated only by
changes to the function's own file, so a helper or a constant in another module could change unnoticed.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange, types

from robot_dynamics.errors import StateError
from robot_dynamics.spatial import REVOLUTE

# Columns of the chain table `links`, one row per joint k (its axis turned onto z of its frame):
KIND = 0  # REVOLUTE / PRISMATIC as a float
FRAME = 1  # 12 columns: F_k = after'_{k−1} before'_k as a row-major 3x4 block, so B_k = M_{k−1} F_k (after'_0 = 1)
SIGMA = 13  # 6 columns: Σ' = J'[:3, :3] as (xx yy zz xy xz yz), J' = after'_k J_k after'_kᵀ (link k in frame M_k)
FIRST = 19  # 3 columns: J'[:3, 3] = m c in frame M_k
MASS = 22  # J'[3, 3] = m
GRAVITY_FIRST = 23  # 3 columns: after'_k (m_k r̄_k) from `mass` and `com`: C reads these, as explicit.py does
GRAVITY_MASS = 26  # m_k from `mass`
LINK_COLUMNS = 27

# The loads vector, one array for everything that is not per joint geometry (each array a call unboxes costs time):
# [gravity ḡ | the tip frame in M_n (3x4, row-major) | wrench f, m, in_tip | driven | per joint: viscous, coulomb,
#  smoothing | per joint: armature, viscous, coulomb for q̇ ≥ 0, coulomb for q̇ < 0 (the drives, joint side)],
# in_tip = 1.0 when (f, m) are given in the tip frame, 0.0 in the base frame; driven = 1.0 when any joint has a
# drive (one test per sample instead of one per joint for the chains that have none).
LOAD_GRAVITY = 0
LOAD_TIP = 3
LOAD_WRENCH = 15
LOAD_DRIVEN = 22
LOAD_FRICTION = 23
FRICTION_COLUMNS = 3
DRIVE_COLUMNS = 4

# What the forward pass works out besides Δ_k (a constant at each call site, so the compiler drops the rest):
GEOMETRY = 0  # Δ_k alone (the tip's pose and Jacobian)
BODIES = 1  # and P_k (the mass matrix)
TERMS = 2  # and the wrenches of A_k P_k and V_k P_k, and m_k T_k r̄_k (the terms)

# Columns of the scratch table `work`, one row per joint k, as the forward pass fills them:
WORK_OMEGA = 0  # 3: ω_k and
WORK_V = 3  # 3: v_k of the twist Δ_k (every mode)
WORK_SIGMA = 6  # 6: Σ (xx yy zz xy xz yz),
WORK_MC = 12  # 3: m c and
WORK_M = 15  # m of P_k in the base frame (BODIES)
WORK_INERTIA = 6  # 6: (n, f) of A_k P_k,
WORK_CORIOLIS = 12  # 6: (n, f) of V_k P_k,
WORK_FIRST = 18  # 3: m_k T_k r̄_k and
WORK_GRAVITY_MASS = 21  # m_k, for C (TERMS)
WORK_COLUMNS = 22

# Rows of the inverse-dynamics output block: D q̈, h, C, τ_f, Jᵀw, τ_drive and their sum τ.
ROW_INERTIA, ROW_CORIOLIS, ROW_GRAVITY, ROW_FRICTION, ROW_EXTERNAL, ROW_DRIVE, ROW_TOTAL = range(7)
ROWS = 7


def load_size(n: int) -> int:
    """The length of the loads vector of an n-joint chain."""
    return LOAD_FRICTION + (FRICTION_COLUMNS + DRIVE_COLUMNS) * n


_IDENTITY = (1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)  # M_0 = T_0 = 1 as a 3x4 block


# ====================================================================== small algebra in registers
@njit(cache=True)
def _cross(a, b):
    """a × b."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True)
def _dot(a, b):
    """a · b."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def _axpy(s, a, b):
    """s a + b."""
    return (s * a[0] + b[0], s * a[1] + b[1], s * a[2] + b[2])


@njit(cache=True)
def _add(a, b):
    """a + b."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True)
def _sym_apply(S, x):
    """S x for a symmetric S stored as (xx yy zz xy xz yz)."""
    return (
        S[0] * x[0] + S[3] * x[1] + S[4] * x[2],
        S[3] * x[0] + S[1] * x[1] + S[5] * x[2],
        S[4] * x[0] + S[5] * x[1] + S[2] * x[2],
    )


@njit(cache=True)
def _store(work, k, col, a):
    """work[k, col:col+3] = a."""
    work[k, col] = a[0]
    work[k, col + 1] = a[1]
    work[k, col + 2] = a[2]


@njit(cache=True)
def _load(work, k, col):
    """work[k, col:col+3] as a 3-tuple."""
    return (work[k, col], work[k, col + 1], work[k, col + 2])


@njit(cache=True)
def _at(x, s, k):
    """x[k] for one state (n,), x[s, k] for a batch (N, n): numba prunes the other branch at compile time."""
    if x.ndim == 1:
        return x[k]
    return x[s, k]


@njit(cache=True)
def _put(out, row, s, k, value):
    """out[row, k] = value for one state's (rows, n) block, out[row, s, k] for a batch's (rows, N, n)."""
    if out.ndim == 2:
        out[row, k] = value
    else:
        out[row, s, k] = value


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


# ====================================================================== checks (the kernels do no bounds checks)
@njit(cache=True)
def _all_finite(x):
    """True unless x holds a NaN or an infinity (a loop: no temporary array, unlike np.isfinite(x).all())."""
    for value in x.flat:  # flat, not ravel(): no copy, no shape arithmetic
        if not np.isfinite(value):
            return False
    return True


@njit(cache=True)
def _check_states(n, q, qd, qdd, out):
    """Raise StateError unless q, q̇, q̈ are finite and share a shape (…, n) that fits out (ROWS, …, n)."""
    if q.shape != qd.shape or q.shape != qdd.shape or q.shape[-1] != n:
        raise StateError("q, qd and qdd must share a shape (n,) or (N, n), n the chain's number of joints")
    if out.shape[0] != ROWS or out.shape[1:] != q.shape:
        raise StateError("the output block does not fit the states")
    if not (_all_finite(q) and _all_finite(qd) and _all_finite(qdd)):
        raise StateError("q, qd or qdd contains NaN or Inf")


@njit(cache=True)
def _check_configurations(n, q, out_fits):
    """Raise StateError unless q is finite and of shape (n,) or (N, n), and the caller's output check passed."""
    if q.shape[-1] != n:
        raise StateError("q must have shape (n,) or (N, n), n the chain's number of joints")
    if not out_fits:
        raise StateError("the output block does not fit the configurations")
    if not _all_finite(q):
        raise StateError("q contains NaN or Inf")


# ====================================================================== the terms
@njit(cache=True, inline="always")
def _sample_into(links, loads, q, qd, qdd, s, out, work, zeroed):
    """out[:, s] ← D q̈ = ⟨Σ_{j≥i} A_j P_j, Δ_i⟩, h = ⟨Σ_{j≥i} V_j P_j, Δ_i⟩, C = −ḡ Δ_i Σ_{j≥i} m_j T_j r̄_j,
    τ_f, Jᵀw, τ_drive and τ = D q̈ + h + C + τ_f + Jᵀw + τ_drive (added in that order, as Terms adds them).

    `zeroed`: `out` came zero-filled, so the rows of a load the chain does not have (no friction, no wrench, no
    drives) are left as they are: a large batch's untouched pages then cost nothing."""
    M = _forward_pass(links, q, qd, qdd, s, work, TERMS)
    g = (loads[LOAD_GRAVITY], loads[LOAD_GRAVITY + 1], loads[LOAD_GRAVITY + 2])
    with_wrench, f, m = _wrench_on_base(M, loads)
    p = _tip_point(M, loads)
    zero = (0.0, 0.0, 0.0)
    na, fa, nc, fc, y = zero, zero, zero, zero, zero
    mass = 0.0
    n = links.shape[0]
    write_friction = not zeroed or _has_friction(loads, n)
    driven = loads[LOAD_DRIVEN] != 0.0
    for k in range(n - 1, -1, -1):  # the backward running sums over j ≥ i
        omega, v = _load(work, k, WORK_OMEGA), _load(work, k, WORK_V)
        na, fa = _add(na, _load(work, k, WORK_INERTIA)), _add(fa, _load(work, k, WORK_INERTIA + 3))
        nc, fc = _add(nc, _load(work, k, WORK_CORIOLIS)), _add(fc, _load(work, k, WORK_CORIOLIS + 3))
        y, mass = _add(y, _load(work, k, WORK_FIRST)), mass + work[k, WORK_GRAVITY_MASS]
        inertia = _dot(na, omega) + _dot(fa, v)  # ⟨(n, f), Δ_k⟩ = n·ω + f·v
        coriolis = _dot(nc, omega) + _dot(fc, v)
        gravity = -_dot(g, _axpy(mass, v, _cross(omega, y)))  # −ḡ Δ_k (y, m̄)
        friction = _friction(loads, k, _at(qd, s, k))
        external = 0.0
        if with_wrench:  # Jᵀw = (v_k + ω_k × p)·f + ω_k·m, p the tip origin
            external = _dot(_add(v, _cross(omega, p)), f) + _dot(omega, m)
        _put(out, ROW_INERTIA, s, k, inertia)
        _put(out, ROW_CORIOLIS, s, k, coriolis)
        _put(out, ROW_GRAVITY, s, k, gravity)
        if write_friction:
            _put(out, ROW_FRICTION, s, k, friction)
        if with_wrench or not zeroed:
            _put(out, ROW_EXTERNAL, s, k, external)
        total = inertia + coriolis + gravity + friction + external
        if driven:  # without drives τ is the sum above exactly, not that sum + 0.0 (which turns −0.0 into 0.0)
            drive = _drive(loads, n, k, _at(qd, s, k), _at(qdd, s, k))
            _put(out, ROW_DRIVE, s, k, drive)
            total = total + drive
        elif not zeroed:
            _put(out, ROW_DRIVE, s, k, 0.0)
        _put(out, ROW_TOTAL, s, k, total)


@njit(cache=True, inline="always")
def _has_friction(loads, n):
    """Whether any joint has a friction coefficient (otherwise τ_f is exactly 0 everywhere)."""
    for k in range(n):
        at = LOAD_FRICTION + FRICTION_COLUMNS * k
        if loads[at] != 0.0 or loads[at + 1] != 0.0:
            return True
    return False


@njit(cache=True, inline="always")
def _friction(loads, k, qd_k):
    """τ_f of joint k = viscous q̇ + coulomb tanh(q̇ / smoothing); exactly 0 for a joint without friction."""
    at = LOAD_FRICTION + FRICTION_COLUMNS * k
    viscous, coulomb = loads[at], loads[at + 1]
    if viscous != 0.0 or coulomb != 0.0:
        return viscous * qd_k + coulomb * np.tanh(qd_k / loads[at + 2])
    return 0.0


@njit(cache=True, inline="always")
def _drive(loads, n, k, qd_k, qdd_k):
    """τ_drive of joint k = armature q̈ + viscous q̇ + coulomb(direction of q̇) tanh(q̇ / smoothing), joint side,
    the smoothing being the friction's."""
    at = LOAD_FRICTION + FRICTION_COLUMNS * n + DRIVE_COLUMNS * k
    tau = loads[at] * qdd_k + loads[at + 1] * qd_k
    coulomb = loads[at + 2] if qd_k >= 0.0 else loads[at + 3]
    if coulomb != 0.0:
        tau += coulomb * np.tanh(qd_k / loads[LOAD_FRICTION + FRICTION_COLUMNS * k + 2])
    return tau


@njit(cache=True, inline="always")
def _wrench_on_base(M, loads):
    """(whether there is a wrench, f, m): w = (f, m) in the base frame, turned (R_tip f, R_tip m) when it is given
    in the tip frame, R_tip = R_M · tip[:, :3]."""
    w = LOAD_WRENCH
    f = (loads[w], loads[w + 1], loads[w + 2])
    m = (loads[w + 3], loads[w + 4], loads[w + 5])
    if f == (0.0, 0.0, 0.0) and m == (0.0, 0.0, 0.0):
        return False, f, m
    if loads[w + 6] != 0.0:
        tip = loads[LOAD_TIP : LOAD_TIP + 12]  # row-major 3x4: tip[4 r + c]
        R0 = (M[0] * tip[0] + M[1] * tip[4] + M[2] * tip[8], M[0] * tip[1] + M[1] * tip[5] + M[2] * tip[9],
              M[0] * tip[2] + M[1] * tip[6] + M[2] * tip[10])  # fmt: skip
        R1 = (M[4] * tip[0] + M[5] * tip[4] + M[6] * tip[8], M[4] * tip[1] + M[5] * tip[5] + M[6] * tip[9],
              M[4] * tip[2] + M[5] * tip[6] + M[6] * tip[10])  # fmt: skip
        R2 = (M[8] * tip[0] + M[9] * tip[4] + M[10] * tip[8], M[8] * tip[1] + M[9] * tip[5] + M[10] * tip[9],
              M[8] * tip[2] + M[9] * tip[6] + M[10] * tip[10])  # fmt: skip
        f = (_dot(R0, f), _dot(R1, f), _dot(R2, f))
        m = (_dot(R0, m), _dot(R1, m), _dot(R2, m))
    return True, f, m


@njit(cache=True)
def _samples_into(links, loads, q, qd, qdd, out, work, start, stop, zeroed):
    """Samples start..stop−1 of a batch; a call, not inlined, so that parfors never analyses the pass."""
    for s in range(start, stop):
        _sample_into(links, loads, q, qd, qdd, s, out, work, zeroed)


_C1, _C2, _C3 = types.float64[::1], types.float64[:, ::1], types.float64[:, :, ::1]


# Compiled for C-contiguous float64 states only, (n,) or (N, n): any other argument is a TypeError at the call, so
# the caller's fast path needs no checks of its own and an odd array never starts a compilation.
@njit(
    [
        types.void(_C2, _C1, _C2, _C1, _C1, _C1, _C2, types.boolean),
        types.void(_C2, _C1, _C2, _C2, _C2, _C2, _C3, types.boolean),
    ],
    cache=True,
)
def inverse_dynamics(links, loads, work, q, qd, qdd, out, zeroed):
    """out (7, n) ← the terms of one state (n,), or out (7, N, n) ← those of N states (N, n), one thread."""
    _check_states(links.shape[0], q, qd, qdd, out)
    for s in range(1 if q.ndim == 1 else q.shape[0]):
        _sample_into(links, loads, q, qd, qdd, s, out, work, zeroed)


@njit(cache=True, parallel=True)
def inverse_dynamics_parallel(links, loads, chunk_work, q, qd, qdd, out, chunks, zeroed):
    """out (7, N, n) ← the terms of N states, in `chunks` contiguous pieces over the thread pool."""
    _check_states(links.shape[0], q, qd, qdd, out)
    N = q.shape[0]
    for c in prange(chunks):
        start, stop = c * N // chunks, (c + 1) * N // chunks
        _samples_into(links, loads, q, qd, qdd, out, chunk_work[c], start, stop, zeroed)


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
def mass_matrix(links, work, q, D):
    """D (n, n) ← D(q)."""
    n = links.shape[0]
    _check_configurations(n, q, q.ndim == 1 and D.shape == (n, n))
    _mass_matrix_into(links, q, D, work)


@njit(cache=True, parallel=True)
def mass_matrix_batch(links, chunk_work, q, D, chunks):
    """D (N, n, n) ← D(q) for N configurations (N, n), in `chunks` pieces over the thread pool."""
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
def tip_jacobian(links, loads, work, q, J):
    """J (6, n) ← the tip Jacobian at q (n,), or J (N, 6, n) ← those at the rows of q (N, n)."""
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
def tip_pose(links, loads, work, q, T):
    """T (4, 4) ← the tip pose at q (n,), or T (N, 4, 4) ← those at the rows of q (N, n)."""
    n = links.shape[0]
    if q.ndim == 1:
        _check_configurations(n, q, T.shape == (4, 4))
        _tip_pose_into(links, loads, q, T, work)
    else:
        _check_configurations(n, q, T.shape == (q.shape[0], 4, 4))
        for s in range(q.shape[0]):
            _tip_pose_into(links, loads, q[s], T[s], work)


# ====================================================================== trees: mimic joints and moving branches
# A model with mimic joints or moving branches is a tree, taken as paths (docs/model.md#mimic-joints): each path is a
# chain from the base to a leaf with its own rows of `links` and its own loads, run through the chain passes above.
# Path row r is driven by independent joint d = coords[r, 0] as q_r = coords[r, 1] q_d + coords[r, 2] (q̇, q̈ by the
# multiplier alone), and its torques go back through the same multiplier: τ = Gᵀ τ_full, D = Gᵀ D_full G. A body
# belongs to one path only (its rows in the others are massless), so summing over the paths counts it once.
# `bounds` (2, P + 1): each path's first row in `links` and first entry in `path_loads`; path 0 is the chain to the
# tip and carries the tip and the wrench; the friction and the drives are the independent joints' own (`loads`).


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
    _check_states(_tree_dof(loads), q, qd, qdd, out)
    for s in range(1 if q.ndim == 1 else q.shape[0]):
        _tree_sample_into(links, bounds, path_loads, coords, loads, q, qd, qdd, s, out, work, states, partial)


@njit(cache=True, parallel=True)
def tree_inverse_dynamics_parallel(
    links, bounds, path_loads, coords, loads, chunk_work, chunk_states, chunk_partial, q, qd, qdd, out, chunks
):
    """out (7, N, n) ← the terms of N states, in `chunks` contiguous pieces over the thread pool."""
    _check_states(_tree_dof(loads), q, qd, qdd, out)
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
