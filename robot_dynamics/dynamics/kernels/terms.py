"""The terms' kernels: D q̈, h, C, τ_f, Jᵀw, τ_drive and τ of one state or a batch, one thread or the pool.

Each sample is one forward pass (mode TERMS) and one backward pass that sums the wrenches over j ≥ i and adds the
friction, the external wrench and the drives as it goes; a plain chain's block has only the rows D q̈, h, C and τ.
`inverse_dynamics` is compiled when this module is imported, for its two C-contiguous layouts only; the parallel
kernel compiles (or loads) at its first call.
"""

from __future__ import annotations

import numpy as np

from robot_dynamics.dynamics.kernels.algebra import _add, _at, _axpy, _cross, _dot, _load, _put, unpack
from robot_dynamics.dynamics.kernels.checks import _check_states
from robot_dynamics.dynamics.kernels.forward import _forward_pass, _tip_point
from robot_dynamics.dynamics.kernels.jit import njit, prange, types
from robot_dynamics.dynamics.kernels.layout import (
    DRIVE_COLUMNS,
    FRICTION_COLUMNS,
    LOAD_DRIVEN,
    LOAD_FRICTION,
    LOAD_GRAVITY,
    LOAD_TIP,
    LOAD_WRENCH,
    PLAIN_ROWS,
    PLAIN_TOTAL,
    ROW_CORIOLIS,
    ROW_DRIVE,
    ROW_EXTERNAL,
    ROW_FRICTION,
    ROW_GRAVITY,
    ROW_INERTIA,
    ROW_TOTAL,
    ROWS,
    TERMS,
    WORK_CORIOLIS,
    WORK_FIRST,
    WORK_GRAVITY_MASS,
    WORK_INERTIA,
    WORK_OMEGA,
    WORK_V,
)


@njit(cache=True, inline="always")
def _sample_into(links, loads, q, qd, qdd, s, out, work, zeroed, plain):
    """out[:, s] ← D q̈ = ⟨Σ_{j≥i} A_j P_j, Δ_i⟩, h = ⟨Σ_{j≥i} V_j P_j, Δ_i⟩, C = −ḡ Δ_i Σ_{j≥i} m_j T_j r̄_j,
    τ_f, Jᵀw, τ_drive and τ = D q̈ + h + C + τ_f + Jᵀw + τ_drive (added in that order, as Terms adds them).

    `zeroed`: `out` came zero-filled, so the rows of a load the chain does not have (no friction, no wrench, no
    drives) are left as they are. `plain`: the chain has none of those loads and `out` is its 4-row block (D q̈, h,
    C, τ: layout.PLAIN_ROWS); a constant at each call site, so that the compiler leaves their work out of that copy
    of the pass."""
    M = _forward_pass(links, q, qd, qdd, s, work, TERMS)
    g = (loads[LOAD_GRAVITY], loads[LOAD_GRAVITY + 1], loads[LOAD_GRAVITY + 2])
    zero = (0.0, 0.0, 0.0)
    na, fa, nc, fc, y = zero, zero, zero, zero, zero
    mass = 0.0
    n = links.shape[0]
    with_wrench, f, m, p = False, zero, zero, zero
    write_friction = driven = False
    if not plain:
        with_wrench, f, m = _wrench_on_base(M, loads)
        p = _tip_point(M, loads)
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
        friction = 0.0 if plain else _friction(loads, k, _at(qd, s, k))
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
        _put(out, PLAIN_TOTAL if plain else ROW_TOTAL, s, k, total)


@njit(cache=True)
def block_rows(loads, n):
    """The rows of the chain's output block: PLAIN_ROWS for a plain chain (see _is_plain), ROWS otherwise."""
    return PLAIN_ROWS if _is_plain(loads, n) else ROWS


@njit(cache=True, inline="always")
def _is_plain(loads, n):
    """Whether the chain has no friction, no external wrench and no drives (τ_f, Jᵀw and τ_drive exactly 0)."""
    w = LOAD_WRENCH
    for i in range(6):
        if loads[w + i] != 0.0:
            return False
    return loads[LOAD_DRIVEN] == 0.0 and not _has_friction(loads, n)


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
    """Samples start..stop−1 of a batch; a call, not inlined, so that parfors never analyses the pass. A plain chain
    (no friction, wrench or drives: most chains), whose block has 4 rows, takes a copy of the pass compiled without
    that work, chosen once per call instead of per sample and joint."""
    if out.shape[0] == PLAIN_ROWS:
        for s in range(start, stop):
            _sample_into(links, loads, q, qd, qdd, s, out, work, True, True)
    else:
        for s in range(start, stop):
            _sample_into(links, loads, q, qd, qdd, s, out, work, zeroed, False)


_C1, _C2, _C3 = types.float64[::1], types.float64[:, ::1], types.float64[:, :, ::1]


# Compiled for C-contiguous float64 states only, (n,) or (N, n): any other argument is a TypeError at the call, so
# the caller's fast path needs no checks of its own and an odd array never starts a compilation.
@njit(
    [
        types.void(_C1, _C1, _C1, _C1, _C2, types.boolean),
        types.void(_C1, _C2, _C2, _C2, _C3, types.boolean),
    ],
    cache=True,
)
def inverse_dynamics(packed, q, qd, qdd, out, zeroed):
    """out (rows, n) ← the terms of one state (n,), or out (rows, N, n) ← those of N states (N, n), one thread;
    rows is block_rows: 4 for a plain chain, else 7. The chain's tables and scratch come packed in one buffer."""
    links, loads, work = unpack(packed)
    _check_states(links.shape[0], q, qd, qdd, out, block_rows(loads, links.shape[0]))
    _samples_into(links, loads, q, qd, qdd, out, work, 0, 1 if q.ndim == 1 else q.shape[0], zeroed)


@njit(cache=True, parallel=True)
def inverse_dynamics_parallel(packed, chunk_work, q, qd, qdd, out, chunks, zeroed):
    """out (rows, N, n) ← the terms of N states, in `chunks` contiguous pieces over the thread pool, each with its
    own scratch (packed's own is left alone)."""
    links, loads, _ = unpack(packed)
    _check_states(links.shape[0], q, qd, qdd, out, block_rows(loads, links.shape[0]))
    N = q.shape[0]
    for c in prange(chunks):
        start, stop = c * N // chunks, (c + 1) * N // chunks
        _samples_into(links, loads, q, qd, qdd, out, chunk_work[c], start, stop, zeroed)
