"""The lecture's Lagrange–Euler terms with the sums reordered: O(n) per sample, compiled with numba.

These are the same D(q) q̈, h(q, q̇) and C(q) as `explicit.py` (MODEL.md, "The same terms in O(n)"):

    Δ_k = M_k Q_k M_k⁻¹                      joint k's generator in the base frame, a twist (ω_k, v_k)
    P_j = T_j J_j T_jᵀ                       link j's pseudo-inertia in the base frame
    W_j = Σ_{k≤j} Δ_k q̇_k                    Ṫ_j = W_j T_j
    V_j = Σ_{k≤j} [W_{k−1}, Δ_k] q̇_k + W_j²  Σ_{c,d} U_jcd q̇_c q̇_d = V_j T_j
    A_j = Σ_{k≤j} Δ_k q̈_k                    Σ_c U_jc q̈_c = A_j T_j
    h_i = ⟨Σ_{j≥i} V_j P_j, Δ_i⟩,   (D q̈)_i = ⟨Σ_{j≥i} A_j P_j, Δ_i⟩
    C_i = −ḡ Δ_i Σ_{j≥i} m_j T_j r̄_j
    D_ic = ⟨Δ_c Σ_{j≥max(i,c)} P_j, Δ_i⟩

Structure used for speed (none of it changes the numbers beyond rounding):
- Every Δ and X ∈ {V_j, A_j} has a zero last row, so only the top 3x4 block of X P_j enters ⟨X P_j, Δ⟩, and only
  six numbers of it: ⟨F, Δ⟩ = n·ω + f·v with n = axial(F[:3, :3]), f = F[:3, 3]. The backward sums are therefore
  sums of these 6-vectors ("wrenches"), and the Frobenius product is a 6-term dot product.
- Each joint's axis is turned onto z once per chain (before_k ← before_k R_a, after_k ← R_aᵀ after_k), so
  exp(Q_k q_k) is a plane rotation or a z shift; after_k and before_{k+1} are merged into one fixed transform per
  joint, and link j's pseudo-inertia is stored in the joint frame M_j (after_j J_j after_jᵀ), so T_j is never formed.
- Poses are 3x4 affine blocks held in registers as 12-tuples (row-major); vectors are 3-tuples. The larger helpers
  are `inline="always"`: left to LLVM they stay calls that pass tuples through memory (~30 % slower).
- Everything a kernel reads about the chain is one (n, 27) table and the gravity vector (the feedforward kernel,
  which adds friction and Jᵀw, also one `loads` vector: tip frame, wrench, friction), and outputs are allocated
  by the caller: each array a numba call unboxes or returns costs 0.05–0.3 µs, which matters at 1 kHz.
- The kernels check the states themselves (shapes agree, values finite; StateError otherwise): they do no bounds
  checks, and the check costs nanoseconds there against microseconds in numpy.

The derived arrays are computed once per `Chain` object and stored on it (a Chain is treated as immutable: model.py
builds a new one whenever payload or gravity change, so a cached table can never describe an older chain; mutating a
Chain's arrays in place is not supported). Importing this module compiles nothing: the first call compiles, and
`cache=True` keeps the machine code on disk for later processes.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import get_num_threads, njit, parallel_chunksize, prange
from numpy.typing import NDArray

from robot_dynamics.chain import Chain
from robot_dynamics.errors import ModelError, StateError
from robot_dynamics.spatial import PRISMATIC, REVOLUTE

Vector = NDArray[np.float64]
Matrix = NDArray[np.float64]

# Below this many samples the thread pool's start-up costs more than the second core gives back.
_PARALLEL_MIN_SAMPLES = 64


# Columns of the per-joint table `links` that every kernel reads (one row per joint k):
_KIND = 0  # REVOLUTE / PRISMATIC as a float; the joint's axis is z of its frame
_FRAME = 1  # 12 columns: F_k = after'_{k−1} before'_k as a row-major 3x4 block, so B_k = M_{k−1} F_k (after'_0 = 1)
_SIGMA = 13  # 6 columns: Σ' = J'[:3, :3] as (xx yy zz xy xz yz), J' = after'_k J_k after'_kᵀ (link k in frame M_k)
_FIRST = 19  # 3 columns: J'[:3, 3] = m c in frame M_k
_MASS = 22  # J'[3, 3] = m
_GRAVITY_FIRST = 23  # 3 columns: after'_k (m_k r̄_k) from `mass` and `com`: C reads these, as explicit.py does
_GRAVITY_MASS = 26  # m_k from `mass`
_LINK_COLUMNS = 27
# Columns of the per-sample scratch table: Δ_k (6), inertia wrench (6), Coriolis wrench (6), first moment (4).
_WORK_COLUMNS = 22
# Rows of a terms kernel's output block: D q̈, h, C; [their sum]; or D q̈, h, C, τ_f, Jᵀw, their sum.
_TERMS, _TERMS_AND_SUM, _FEEDFORWARD = 3, 4, 6
# The loads vector of the 6-row kernels, one array (each array a call unboxes costs time at 1 kHz):
# [the tip frame in M_n (3x4, row-major) | wrench f, m, in_tip | per joint: viscous, coulomb, smoothing],
# in_tip = 1.0 when (f, m) are given in the tip frame, 0.0 in the base frame.
_LOAD_TIP, _LOAD_WRENCH, _LOAD_FRICTION = 0, 12, 19
_AXIS_TOLERANCE = 1e-9


class Derived(NamedTuple):
    """A chain's arrays in the form the kernels read (see the module docstring and the column constants)."""

    links: Matrix  # (n, 27), columns as above
    gravity: Vector  # (3,)
    tip: Matrix  # (3, 4): after'_n · tip, the tip frame in joint frame M_n
    dof: int


# ====================================================================== per-chain preparation (numpy, once)
def derived(chain: Chain) -> Derived:
    """The chain's kernel arrays, computed on first use and kept on the Chain object itself."""
    try:
        return chain._fast_derived  # type: ignore[attr-defined]
    except AttributeError:
        pass
    d = _derive(chain)
    object.__setattr__(chain, "_fast_derived", d)  # Chain is frozen; this is a cache, not a field
    return d


def _derive(chain: Chain) -> Derived:
    """The per-joint table: axes turned onto z, after_k merged with before_{k+1}, bodies moved into frame M_k."""
    if not np.all(np.isin(chain.kinds, (REVOLUTE, PRISMATIC))):
        raise ModelError(f"joint kinds must be {REVOLUTE} (revolute) or {PRISMATIC} (prismatic), got {chain.kinds}")
    n = chain.dof
    links = np.zeros((n, _LINK_COLUMNS))
    after_prev = np.eye(4)
    for k in range(n):
        Ra = _rotation_onto_z(chain.axes[k], k)
        before = chain.before[k] @ Ra
        after = Ra.T @ chain.after[k]
        links[k, _KIND] = float(chain.kinds[k])
        links[k, _FRAME : _FRAME + 12] = (after_prev @ before)[:3].ravel()
        J = after @ chain.pseudo_inertia[k] @ after.T
        links[k, _SIGMA : _SIGMA + 6] = J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]
        links[k, _FIRST : _FIRST + 3] = J[:3, 3]
        links[k, _MASS] = J[3, 3]
        m = float(chain.mass[k])
        links[k, _GRAVITY_FIRST : _GRAVITY_FIRST + 3] = m * (after[:3, :3] @ chain.com[k] + after[:3, 3])
        links[k, _GRAVITY_MASS] = m
        after_prev = after
    return Derived(
        links=links,
        gravity=np.ascontiguousarray(chain.gravity, dtype=np.float64),
        tip=np.ascontiguousarray((after_prev @ chain.tip)[:3]),
        dof=n,
    )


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


# ====================================================================== small algebra in registers
@njit(cache=True, fastmath=False)
def _cross(a, b):
    """a × b."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True, fastmath=False)
def _dot(a, b):
    """a · b."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, fastmath=False)
def _axpy(s, a, b):
    """s a + b."""
    return (s * a[0] + b[0], s * a[1] + b[1], s * a[2] + b[2])


@njit(cache=True, fastmath=False)
def _add(a, b):
    """a + b."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True, fastmath=False)
def _sym_apply(S, x):
    """S x for a symmetric S stored as (xx yy zz xy xz yz)."""
    return (
        S[0] * x[0] + S[3] * x[1] + S[4] * x[2],
        S[3] * x[0] + S[1] * x[1] + S[5] * x[2],
        S[4] * x[0] + S[5] * x[1] + S[2] * x[2],
    )


@njit(cache=True, fastmath=False, inline="always")
def _row_times_frame(m0, m1, m2, m3, links, k):
    """One row of M F_k: (m0 m1 m2 m3) times the fixed 3x4 transform F_k (with its implicit last row 0 0 0 1)."""
    f = _FRAME
    return (
        m0 * links[k, f + 0] + m1 * links[k, f + 4] + m2 * links[k, f + 8],
        m0 * links[k, f + 1] + m1 * links[k, f + 5] + m2 * links[k, f + 9],
        m0 * links[k, f + 2] + m1 * links[k, f + 6] + m2 * links[k, f + 10],
        m0 * links[k, f + 3] + m1 * links[k, f + 7] + m2 * links[k, f + 11] + m3,
    )


@njit(cache=True, fastmath=False, inline="always")
def _compose(M, links, k):
    """B_k = M_{k−1} F_k, 3x4 affine blocks as row-major 12-tuples."""
    return (
        _row_times_frame(M[0], M[1], M[2], M[3], links, k)
        + _row_times_frame(M[4], M[5], M[6], M[7], links, k)
        + _row_times_frame(M[8], M[9], M[10], M[11], links, k)
    )


@njit(cache=True, fastmath=False, inline="always")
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


@njit(cache=True, fastmath=False, inline="always")
def _generator_twist(B, prismatic):
    """Δ_k = B Q_z B⁻¹ as a twist (ω, v): revolute ω = z_B, v = p_B × ω; prismatic ω = 0, v = z_B."""
    z = (B[2], B[6], B[10])
    if prismatic:
        return (0.0, 0.0, 0.0), z
    return z, _cross((B[3], B[7], B[11]), z)


@njit(cache=True, fastmath=False, inline="always")
def _pseudo_inertia(M, links, k):
    """P_k = M J' Mᵀ = [[Σ, m c], [m cᵀ, m]]: Σ = R Σ' Rᵀ + h pᵀ + p hᵀ + m p pᵀ, m c = h + m p, h = R (m c)'."""
    S = (
        links[k, _SIGMA], links[k, _SIGMA + 1], links[k, _SIGMA + 2],
        links[k, _SIGMA + 3], links[k, _SIGMA + 4], links[k, _SIGMA + 5],
    )  # fmt: skip
    h = (links[k, _FIRST], links[k, _FIRST + 1], links[k, _FIRST + 2])
    m = links[k, _MASS]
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


@njit(cache=True, fastmath=False, inline="always")
def _twist_wrench(omega, v, sigma, mc, m):
    """(n, f) of X P, X = [[ω×, v], [0, 0]]: n = axial(ω× Σ) + m c × v = tr(Σ) ω − Σ ω + m c × v, f = ω × m c + m v."""
    tr = sigma[0] + sigma[1] + sigma[2]
    s_omega = _sym_apply(sigma, omega)
    n = _add(_axpy(tr, omega, (-s_omega[0], -s_omega[1], -s_omega[2])), _cross(mc, v))
    f = _axpy(m, v, _cross(omega, mc))
    return n, f


@njit(cache=True, fastmath=False, inline="always")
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


@njit(cache=True, fastmath=False)
def _store(work, k, col, a):
    """work[k, col:col+3] = a."""
    work[k, col] = a[0]
    work[k, col + 1] = a[1]
    work[k, col + 2] = a[2]


@njit(cache=True, fastmath=False)
def _load(work, k, col):
    """work[k, col:col+3] as a 3-tuple."""
    return (work[k, col], work[k, col + 1], work[k, col + 2])


@njit(cache=True, fastmath=False)
def _all_finite(x):
    """True unless x holds a NaN or an infinity (a loop: no temporary array, unlike np.isfinite(x).all())."""
    for value in x.flat:  # flat, not ravel(): no copy, no shape arithmetic
        if not np.isfinite(value):
            return False
    return True


@njit(cache=True, fastmath=False)
def _check_states(n, q, qd, qdd, out, loads):
    """Raise StateError unless q, q̇, q̈ are finite and share a shape (…, n) that fits out (3, 4 or 6, …, n),
    and, for 6 rows, `loads` has its 19 + 3n values.

    The kernels do no bounds checks, so the shapes are checked here whoever the caller is.
    """
    if q.shape != qd.shape or q.shape != qdd.shape or q.shape[-1] != n:
        raise StateError("q, qd and qdd must share a shape (n,) or (N, n), n the chain's number of joints")
    rows = out.shape[0]
    if out.shape[1:] != q.shape or not (rows == _TERMS or rows == _TERMS_AND_SUM or rows == _FEEDFORWARD):
        raise StateError("the output block does not fit the states")
    if rows == _FEEDFORWARD and loads.shape[0] != _LOAD_FRICTION + 3 * n:
        raise StateError("the loads vector must have 19 + 3n values (see fast.feedforward_loads)")
    if not (_all_finite(q) and _all_finite(qd) and _all_finite(qdd)):
        raise StateError("q, qd or qdd contains NaN or Inf")


@njit(cache=True, fastmath=False)
def _check_configurations(n, q, out_fits):
    """Raise StateError unless q is finite and of shape (n,) or (N, n), and the caller's output check passed."""
    if q.shape[-1] != n:
        raise StateError("q must have shape (n,) or (N, n), n the chain's number of joints")
    if not out_fits:
        raise StateError("the output block does not fit the configurations")
    if not _all_finite(q):
        raise StateError("q contains NaN or Inf")


# ====================================================================== the terms
@njit(cache=True, fastmath=False)
def _at(x, s, k):
    """x[k] for one state (n,), x[s, k] for a batch (N, n): numba prunes the other branch at compile time."""
    if x.ndim == 1:
        return x[k]
    return x[s, k]


@njit(cache=True, fastmath=False)
def _get(out, row, s, k):
    """out[row, k] of one state's (rows, n) block, out[row, s, k] of a batch's (rows, N, n)."""
    if out.ndim == 2:
        return out[row, k]
    return out[row, s, k]


@njit(cache=True, fastmath=False)
def _put(out, row, s, k, value):
    """out[row, k] = value for one state's (rows, n) block, out[row, s, k] for a batch's (rows, N, n)."""
    if out.ndim == 2:
        out[row, k] = value
    else:
        out[row, s, k] = value


@njit(cache=True, fastmath=False, inline="always")
def _terms_into(links, gravity, q, qd, qdd, s, out, work):
    """out[:3, s] ← ⟨Σ_{j≥i} A_j P_j, Δ_i⟩, ⟨Σ_{j≥i} V_j P_j, Δ_i⟩, −ḡ Δ_i Σ_{j≥i} m_j T_j r̄_j [, out[3, s] their sum
    when out has 4 rows]; returns M_n, and leaves Δ_k in work[k, :6].

    States are (n,) with out (rows, n), or sample s of (N, n) with out (rows, N, n): indexing in place is
    cheaper than a view or a reshape per call, each of which costs 50 ns.
    """
    n = links.shape[0]
    M = (1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)  # M_0 = T_0 = 1
    zero = (0.0, 0.0, 0.0)
    W_omega, W_nu = zero, zero  # W_{k−1}
    G_omega, G_nu = zero, zero  # Σ_{k≤j} [W_{k−1}, Δ_k] q̇_k, the twist part of V_j = G_j + W_j²
    A_omega, A_nu = zero, zero  # A_j
    for k in range(n):
        prismatic = links[k, _KIND] != REVOLUTE
        B = _compose(M, links, k)  # joint k's frame before its motion: T_{k−1} before_k
        omega, v = _generator_twist(B, prismatic)  # Δ_k
        M = _joint_motion(B, prismatic, _at(q, s, k))
        qd_k, qdd_k = _at(qd, s, k), _at(qdd, s, k)
        # [W_{k−1}, Δ_k] = (Ω × ω, Ω × v − ω × ν)
        G_omega = _axpy(qd_k, _cross(W_omega, omega), G_omega)
        G_nu = _axpy(qd_k, _add(_cross(W_omega, v), _cross(W_nu, omega)), G_nu)
        W_omega, W_nu = _axpy(qd_k, omega, W_omega), _axpy(qd_k, v, W_nu)
        A_omega, A_nu = _axpy(qdd_k, omega, A_omega), _axpy(qdd_k, v, A_nu)
        sigma, mc, m = _pseudo_inertia(M, links, k)  # P_k
        n_a, f_a = _twist_wrench(A_omega, A_nu, sigma, mc, m)  # A_k P_k
        n_v, f_v = _velocity_product_wrench(G_omega, G_nu, W_omega, W_nu, sigma, mc, m)  # V_k P_k
        g0, gm = _GRAVITY_FIRST, links[k, _GRAVITY_MASS]
        first = (  # m_k T_k r̄_k = R_M after'(m r̄) + m p_M
            M[0] * links[k, g0] + M[1] * links[k, g0 + 1] + M[2] * links[k, g0 + 2] + gm * M[3],
            M[4] * links[k, g0] + M[5] * links[k, g0 + 1] + M[6] * links[k, g0 + 2] + gm * M[7],
            M[8] * links[k, g0] + M[9] * links[k, g0 + 1] + M[10] * links[k, g0 + 2] + gm * M[11],
        )
        _store(work, k, 0, omega)
        _store(work, k, 3, v)
        _store(work, k, 6, n_a)
        _store(work, k, 9, f_a)
        _store(work, k, 12, n_v)
        _store(work, k, 15, f_v)
        _store(work, k, 18, first)
        work[k, 21] = gm
    g = (gravity[0], gravity[1], gravity[2])
    with_sum = out.shape[0] == _TERMS_AND_SUM
    na, fa, nc, fc, y = zero, zero, zero, zero, zero
    mass = 0.0
    for k in range(n - 1, -1, -1):  # the backward running sums over j ≥ i
        omega, v = _load(work, k, 0), _load(work, k, 3)
        na, fa = _add(na, _load(work, k, 6)), _add(fa, _load(work, k, 9))
        nc, fc = _add(nc, _load(work, k, 12)), _add(fc, _load(work, k, 15))
        y, mass = _add(y, _load(work, k, 18)), mass + work[k, 21]
        inertia = _dot(na, omega) + _dot(fa, v)  # ⟨(n, f), Δ_k⟩ = n·ω + f·v
        coriolis = _dot(nc, omega) + _dot(fc, v)
        grav = -_dot(g, _axpy(mass, v, _cross(omega, y)))  # −ḡ Δ_k (y, m̄)
        _put(out, 0, s, k, inertia)
        _put(out, 1, s, k, coriolis)
        _put(out, 2, s, k, grav)
        if with_sum:
            _put(out, 3, s, k, inertia + coriolis + grav)  # the order numpy's a + b + c adds in
    return M


@njit(cache=True, fastmath=False, inline="always")
def _friction_into(n, loads, qd, s, out):
    """out[3, s] ← τ_f = viscous q̇ + coulomb tanh(q̇ / smoothing); exactly 0 for a joint without friction."""
    for k in range(n):
        at = _LOAD_FRICTION + 3 * k
        viscous, coulomb = loads[at], loads[at + 1]
        value = 0.0
        if viscous != 0.0 or coulomb != 0.0:
            x = _at(qd, s, k)
            value = viscous * x + coulomb * np.tanh(x / loads[at + 2])
        _put(out, 3, s, k, value)


@njit(cache=True, fastmath=False, inline="always")
def _external_into(n, M, loads, work, s, out):
    """out[4, s] ← Jᵀw = (v_k + ω_k × p)·f + ω_k·m, with p the tip origin, Δ_k = (ω_k, v_k) from work[k, :6]
    and w = (f, m) turned into the base frame (R_tip f, R_tip m) when it is given in the tip frame."""
    w = _LOAD_WRENCH
    f = (loads[w], loads[w + 1], loads[w + 2])
    m = (loads[w + 3], loads[w + 4], loads[w + 5])
    if f == (0.0, 0.0, 0.0) and m == (0.0, 0.0, 0.0):
        for k in range(n):
            _put(out, 4, s, k, 0.0)
        return
    tip = loads[_LOAD_TIP : _LOAD_TIP + 12]  # row-major 3x4: tip[4 r + c]
    p = (
        M[0] * tip[3] + M[1] * tip[7] + M[2] * tip[11] + M[3],
        M[4] * tip[3] + M[5] * tip[7] + M[6] * tip[11] + M[7],
        M[8] * tip[3] + M[9] * tip[7] + M[10] * tip[11] + M[11],
    )
    if loads[w + 6] != 0.0:  # given in the tip frame: R_tip = R_M · tip[:, :3]
        R0 = (M[0] * tip[0] + M[1] * tip[4] + M[2] * tip[8], M[0] * tip[1] + M[1] * tip[5] + M[2] * tip[9],
              M[0] * tip[2] + M[1] * tip[6] + M[2] * tip[10])  # fmt: skip
        R1 = (M[4] * tip[0] + M[5] * tip[4] + M[6] * tip[8], M[4] * tip[1] + M[5] * tip[5] + M[6] * tip[9],
              M[4] * tip[2] + M[5] * tip[6] + M[6] * tip[10])  # fmt: skip
        R2 = (M[8] * tip[0] + M[9] * tip[4] + M[10] * tip[8], M[8] * tip[1] + M[9] * tip[5] + M[10] * tip[9],
              M[8] * tip[2] + M[9] * tip[6] + M[10] * tip[10])  # fmt: skip
        f = (_dot(R0, f), _dot(R1, f), _dot(R2, f))
        m = (_dot(R0, m), _dot(R1, m), _dot(R2, m))
    for k in range(n):
        omega, v = _load(work, k, 0), _load(work, k, 3)
        _put(out, 4, s, k, _dot(_add(v, _cross(omega, p)), f) + _dot(omega, m))


@njit(cache=True, fastmath=False, inline="always")
def _sample_into(links, gravity, loads, q, qd, qdd, s, out, work):
    """One sample's output block: the three Lagrange–Euler terms [and their sum]; with 6 rows also τ_f, Jᵀw and
    τ = D q̈ + h + C + τ_f + Jᵀw (added in that order, as Terms adds them)."""
    M = _terms_into(links, gravity, q, qd, qdd, s, out, work)
    if out.shape[0] == _FEEDFORWARD:
        n = links.shape[0]
        _friction_into(n, loads, qd, s, out)
        _external_into(n, M, loads, work, s, out)
        for k in range(n):
            total = _get(out, 0, s, k) + _get(out, 1, s, k) + _get(out, 2, s, k) + _get(out, 3, s, k) + _get(out, 4, s, k)
            _put(out, 5, s, k, total)


@njit(cache=True, fastmath=False)
def _terms_single(links, gravity, q, qd, qdd, out):
    """out (3 or 4, n) ← (D q̈, h, C[, their sum]) for one state."""
    n = links.shape[0]
    _check_states(n, q, qd, qdd, out, gravity)  # gravity: a stand-in for the loads, which 3 or 4 rows never read
    _terms_into(links, gravity, q, qd, qdd, 0, out, np.empty((n, _WORK_COLUMNS)))


@njit(cache=True, fastmath=False)
def _feedforward_single(links, gravity, loads, q, qd, qdd, out):
    """out (6, n) ← (D q̈, h, C, τ_f, Jᵀw, τ) for one state."""
    n = links.shape[0]
    _check_states(n, q, qd, qdd, out, loads)
    _sample_into(links, gravity, loads, q, qd, qdd, 0, out, np.empty((n, _WORK_COLUMNS)))


@njit(cache=True, fastmath=False)
def _terms_rows(links, gravity, loads, q, qd, qdd, out, start, stop):
    """out[:, s] ← sample s's block, for s in start..stop−1."""
    work = np.empty((links.shape[0], _WORK_COLUMNS))
    for s in range(start, stop):
        _sample_into(links, gravity, loads, q, qd, qdd, s, out, work)


@njit(cache=True, fastmath=False)
def _terms_batch_serial(links, gravity, loads, q, qd, qdd, out):
    """out (rows, N, n) ← the blocks of N states, one thread."""
    _check_states(links.shape[0], q, qd, qdd, out, loads)
    _terms_rows(links, gravity, loads, q, qd, qdd, out, 0, q.shape[0])


@njit(cache=True, fastmath=False, parallel=True)
def _terms_batch_parallel(links, gravity, loads, q, qd, qdd, out, chunks):
    """out (rows, N, n) ← the blocks of N states, in `chunks` contiguous pieces over the thread pool."""
    _check_states(links.shape[0], q, qd, qdd, out, loads)
    N = q.shape[0]
    for c in prange(chunks):
        _terms_rows(links, gravity, loads, q, qd, qdd, out, c * N // chunks, (c + 1) * N // chunks)


# ====================================================================== the mass matrix
@njit(cache=True, fastmath=False)
def _mass_matrix_into(links, q, D, work):
    """D_ic = D_ci = ⟨Δ_c P̄_c, Δ_i⟩ for i ≤ c, with P̄_c = Σ_{j≥c} P_j the composite pseudo-inertia."""
    n = links.shape[0]
    M = (1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    for k in range(n):
        prismatic = links[k, _KIND] != REVOLUTE
        B = _compose(M, links, k)
        omega, v = _generator_twist(B, prismatic)
        M = _joint_motion(B, prismatic, q[k])
        sigma, mc, m = _pseudo_inertia(M, links, k)
        _store(work, k, 0, omega)
        _store(work, k, 3, v)
        for i in range(6):
            work[k, 6 + i] = sigma[i]
        _store(work, k, 12, mc)
        work[k, 15] = m
    sigma = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    mc = (0.0, 0.0, 0.0)
    m = 0.0
    for c in range(n - 1, -1, -1):
        sigma = (
            sigma[0] + work[c, 6], sigma[1] + work[c, 7], sigma[2] + work[c, 8],
            sigma[3] + work[c, 9], sigma[4] + work[c, 10], sigma[5] + work[c, 11],
        )  # fmt: skip
        mc = _add(mc, _load(work, c, 12))
        m += work[c, 15]
        n_c, f_c = _twist_wrench(_load(work, c, 0), _load(work, c, 3), sigma, mc, m)  # Δ_c P̄_c
        for i in range(c + 1):
            D[i, c] = _dot(n_c, _load(work, i, 0)) + _dot(f_c, _load(work, i, 3))
            D[c, i] = D[i, c]


@njit(cache=True, fastmath=False)
def _mass_matrix_single(links, q, D):
    """D ← D(q), (n, n)."""
    n = links.shape[0]
    _check_configurations(n, q, D.shape == (n, n))
    _mass_matrix_into(links, q, D, np.empty((n, _WORK_COLUMNS)))


@njit(cache=True, fastmath=False, parallel=True)
def _mass_matrix_batch(links, q, D, chunks):
    """D ← D(q) for N configurations, (N, n, n), in `chunks` pieces over the thread pool."""
    n, N = links.shape[0], q.shape[0]
    _check_configurations(n, q, D.shape == (N, n, n))
    for c in prange(chunks):
        work = np.empty((n, _WORK_COLUMNS))
        for s in range(c * N // chunks, (c + 1) * N // chunks):
            _mass_matrix_into(links, q[s], D[s], work)


# ====================================================================== the tip's Jacobian
@njit(cache=True, fastmath=False)
def _tip_jacobian_into(links, tip, q, J):
    """J[:, k] = (ω_k × p + v_k, ω_k): Δ_k applied to the tip origin p, linear rows first."""
    n = links.shape[0]
    M = (1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    for k in range(n):
        prismatic = links[k, _KIND] != REVOLUTE
        B = _compose(M, links, k)
        omega, v = _generator_twist(B, prismatic)
        M = _joint_motion(B, prismatic, q[k])
        for i in range(3):
            J[i, k] = v[i]  # ω × p is added once the tip origin p is known
            J[3 + i, k] = omega[i]
    p = (
        M[0] * tip[0, 3] + M[1] * tip[1, 3] + M[2] * tip[2, 3] + M[3],
        M[4] * tip[0, 3] + M[5] * tip[1, 3] + M[6] * tip[2, 3] + M[7],
        M[8] * tip[0, 3] + M[9] * tip[1, 3] + M[10] * tip[2, 3] + M[11],
    )
    for k in range(n):
        w = _cross((J[3, k], J[4, k], J[5, k]), p)
        for i in range(3):
            J[i, k] += w[i]


@njit(cache=True, fastmath=False)
def _tip_jacobian_single(links, tip, q, J):
    """J (6, n) ← the tip Jacobian at q (n,)."""
    n = links.shape[0]
    _check_configurations(n, q, J.shape == (6, n))
    _tip_jacobian_into(links, tip, q, J)


@njit(cache=True, fastmath=False)
def _tip_jacobian_batch(links, tip, q, J):
    """J (N, 6, n) ← the tip Jacobian at each row of q (N, n)."""
    n = links.shape[0]
    _check_configurations(n, q, J.shape == (q.shape[0], 6, n))
    for s in range(q.shape[0]):
        _tip_jacobian_into(links, tip, q[s], J[s])


@njit(cache=True, fastmath=False)
def _tip_pose_into(links, tip, q, T):
    """T (4, 4) ← T_n · tip = M_n · (after'_n tip): the tip frame in the base frame."""
    M = (1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    for k in range(links.shape[0]):
        M = _joint_motion(_compose(M, links, k), links[k, _KIND] != REVOLUTE, q[k])
    for r in range(3):
        for c in range(4):
            T[r, c] = M[4 * r] * tip[0, c] + M[4 * r + 1] * tip[1, c] + M[4 * r + 2] * tip[2, c]
        T[r, 3] += M[4 * r + 3]
    T[3, 0], T[3, 1], T[3, 2], T[3, 3] = 0.0, 0.0, 0.0, 1.0


@njit(cache=True, fastmath=False)
def _tip_pose_single(links, tip, q, T):
    """T (4, 4) ← the tip pose at q (n,)."""
    _check_configurations(links.shape[0], q, T.shape == (4, 4))
    _tip_pose_into(links, tip, q, T)


@njit(cache=True, fastmath=False)
def _tip_pose_batch(links, tip, q, T):
    """T (N, 4, 4) ← the tip pose at each row of q (N, n)."""
    _check_configurations(links.shape[0], q, T.shape == (q.shape[0], 4, 4))
    for s in range(q.shape[0]):
        _tip_pose_into(links, tip, q[s], T[s])


# ====================================================================== public API (numpy in, numpy out)
def lagrange_terms(chain: Chain, q: Vector, qd: Vector, qdd: Vector) -> tuple[Vector, Vector, Vector]:
    """(D(q) q̈, h(q, q̇), C(q)) for one state (n,) or a batch (N, n) of C-contiguous float64 arrays (model.py's)."""
    out = _terms(chain, q, qd, qdd, _TERMS, None)
    return out[0], out[1], out[2]


def lagrange_terms_and_sum(chain: Chain, q: Vector, qd: Vector, qdd: Vector) -> tuple[Vector, Vector, Vector, Vector]:
    """(D q̈, h, C, D q̈ + h + C): `lagrange_terms` and the sum of its three terms, added inside the kernel."""
    out = _terms(chain, q, qd, qdd, _TERMS_AND_SUM, None)
    return out[0], out[1], out[2], out[3]


def feedforward_loads(chain: Chain, friction: Matrix, wrench: Vector) -> Vector:
    """The loads vector `feedforward_terms` reads: the chain's tip frame, the wrench and the friction coefficients.

    friction: (n, 3) rows (viscous, coulomb, smoothing), τ_f = viscous q̇ + coulomb tanh(q̇ / smoothing);
    wrench: (7,) = (f, m, 1.0 if given in the tip frame else 0.0), the wrench the robot exerts at the tip origin.
    """
    d = derived(chain)
    friction, wrench = np.asarray(friction, dtype=np.float64), np.asarray(wrench, dtype=np.float64)
    if friction.shape != (d.dof, 3) or wrench.shape != (7,):
        raise ModelError(f"feedforward_loads: friction must be ({d.dof}, 3) and the wrench (7,), got {friction.shape} and {wrench.shape}")
    return np.concatenate([d.tip.ravel(), wrench, friction.ravel()])


def feedforward_terms(chain: Chain, q: Vector, qd: Vector, qdd: Vector, loads: Vector) -> tuple[Vector, ...]:
    """(D q̈, h, C, τ_f, Jᵀw, τ) in one compiled pass, τ their sum; `loads` from `feedforward_loads`."""
    out = _terms(chain, q, qd, qdd, _FEEDFORWARD, loads)
    return out[0], out[1], out[2], out[3], out[4], out[5]


def _terms(chain: Chain, q: Vector, qd: Vector, qdd: Vector, rows: int, loads: Vector | None) -> Matrix:
    """The (rows, n) or (rows, N, n) output block; `loads` only for 6 rows."""
    try:  # the 1 kHz path: one cache lookup, one allocation, one compiled call
        links, gravity, _, n = chain._fast_derived  # type: ignore[attr-defined]
    except AttributeError:
        links, gravity, _, n = derived(chain)
    if q.ndim == 1:
        out = np.empty((rows, n))  # allocated here: cheaper than a new array returned by the kernel
        if loads is None:
            _terms_single(links, gravity, q, qd, qdd, out)
        else:
            _feedforward_single(links, gravity, loads, q, qd, qdd, out)
        return out
    if q.ndim != 2:
        raise StateError(f"q must have shape (n,) or (N, n), got {q.shape}")
    out = np.empty((rows, q.shape[0], n))
    loads = gravity if loads is None else loads  # a stand-in of the right type: 3 or 4 rows never read it
    if q.shape[0] >= _PARALLEL_MIN_SAMPLES and get_num_threads() > 1:
        with parallel_chunksize(1):  # hand out the chunks one by one: the machine's other core may be busy
            _terms_batch_parallel(links, gravity, loads, q, qd, qdd, out, _chunks(q.shape[0]))
    else:
        _terms_batch_serial(links, gravity, loads, q, qd, qdd, out)
    return out


def mass_matrix(chain: Chain, q: Vector) -> Matrix:
    """D(q), (n, n) — or (N, n, n) for a batch (N, n) of configurations."""
    d = derived(chain)
    if q.ndim == 1:
        D = np.empty((d.dof, d.dof))
        _mass_matrix_single(d.links, q, D)
    elif q.ndim == 2:
        D = np.empty((q.shape[0], d.dof, d.dof))
        with parallel_chunksize(1):
            _mass_matrix_batch(d.links, q, D, _chunks(q.shape[0]))
    else:
        raise StateError(f"q must have shape (n,) or (N, n), got {q.shape}")
    return D


def tip_jacobian(chain: Chain, q: Vector) -> Matrix:
    """The tip's geometric Jacobian in the base frame, rows (velocity of the tip origin; ω): (6, n) or (N, 6, n)."""
    d = derived(chain)
    if q.ndim == 1:
        J = np.empty((6, d.dof))
        _tip_jacobian_single(d.links, d.tip, q, J)
    elif q.ndim == 2:
        J = np.empty((q.shape[0], 6, d.dof))
        _tip_jacobian_batch(d.links, d.tip, q, J)
    else:
        raise StateError(f"q must have shape (n,) or (N, n), got {q.shape}")
    return J


def tip_pose(chain: Chain, q: Vector) -> Matrix:
    """The tip frame's pose in the base frame, T_n · tip: (4, 4) or (N, 4, 4)."""
    d = derived(chain)
    if q.ndim == 1:
        T = np.empty((4, 4))
        _tip_pose_single(d.links, d.tip, q, T)
    elif q.ndim == 2:
        T = np.empty((q.shape[0], 4, 4))
        _tip_pose_batch(d.links, d.tip, q, T)
    else:
        raise StateError(f"q must have shape (n,) or (N, n), got {q.shape}")
    return T


def _chunks(samples: int) -> int:
    """A few contiguous chunks per thread, taken dynamically, so a busy core does not hold the batch back; 1 if small."""
    if samples < _PARALLEL_MIN_SAMPLES:
        return 1
    return min(samples, 4 * get_num_threads())


__all__ = [
    "Derived", "derived", "feedforward_loads", "feedforward_terms", "lagrange_terms", "lagrange_terms_and_sum",
    "mass_matrix", "tip_jacobian", "tip_pose",
]  # fmt: skip
