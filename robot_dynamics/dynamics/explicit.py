"""The lecture's Lagrange–Euler terms exactly as it writes them: U_jk, U_jkm, D_ic, h_icd, C_i (readable numpy).

Indices here are the lecture's, 1-based: joints and links k = 1..n, T_0 = 1 the base. With A_a^b = A_{a+1} ⋯ A_b
(the pose of frame b in frame a) and Q_k joint k's generator in frame k−1,

    U_jk  = ∂T_j/∂q_k     = A_0^{k−1} Q_k A_{k−1}^j                          (k ≤ j, else 0)
    U_jkm = ∂U_jk/∂q_m    = A_0^{k−1} Q_k A_{k−1}^{m−1} Q_m A_{m−1}^j         (k ≤ m ≤ j; symmetric in k, m)
    D_ic  = Σ_{j=max(i,c)}^n   Tr(U_jc J_j U_jiᵀ)
    h_icd = Σ_{j=max(i,c,d)}^n Tr(U_jcd J_j U_jiᵀ)
    C_i   = Σ_{j=i}^n −m_j ḡ U_ji r̄_j

This is O(n⁴) and meant to be read and to check the fast form against, not to be fast.
"""

from __future__ import annotations

import numpy as np

from robot_dynamics.chain import Chain
from robot_dynamics.spatial import Matrix, generator, inverse_transform, joint_motion

Vector = np.ndarray


def link_transforms(chain: Chain, q: Vector) -> list[Matrix]:
    """A_k(q_k) = before_k · exp(Q_k q_k) · after_k, for k = 1..n (list index k−1)."""
    return [
        chain.before[k] @ joint_motion(int(chain.kinds[k]), chain.axes[k], float(q[k])) @ chain.after[k]
        for k in range(chain.dof)
    ]


def link_poses(chain: Chain, q: Vector) -> list[Matrix]:
    """T_j = A_1 ⋯ A_j, link j's pose in the base frame, for j = 1..n (list index j−1)."""
    poses, T = [], np.eye(4)
    for A in link_transforms(chain, q):
        T = T @ A
        poses.append(T)
    return poses


def generators(chain: Chain) -> list[Matrix]:
    """Q_k expressed in frame k−1: before_k · Q · before_k⁻¹, so that ∂A_k/∂q_k = Q_k A_k (the lecture's Q for DH)."""
    return [
        chain.before[k] @ generator(int(chain.kinds[k]), chain.axes[k]) @ inverse_transform(chain.before[k])
        for k in range(chain.dof)
    ]


class LectureTerms:
    """T, U_jk and U_jkm at one configuration, indexed 1-based as in the lecture."""

    def __init__(self, chain: Chain, q: Vector) -> None:
        self.n = chain.dof
        self.T = [np.eye(4)] + link_poses(chain, q)  # T[0] = base
        self.Q = [np.zeros((4, 4))] + generators(chain)  # Q[k] for k = 1..n

    def A(self, a: int, b: int) -> Matrix:
        """A_a^b = A_{a+1} ⋯ A_b = T_a⁻¹ T_b."""
        return inverse_transform(self.T[a]) @ self.T[b]

    def U(self, j: int, k: int) -> Matrix:
        """U_jk = ∂T_j/∂q_k = A_0^{k−1} Q_k A_{k−1}^j for k ≤ j, else 0."""
        if k > j:
            return np.zeros((4, 4))
        return self.T[k - 1] @ self.Q[k] @ self.A(k - 1, j)

    def U2(self, j: int, k: int, m: int) -> Matrix:
        """U_jkm = ∂U_jk/∂q_m = A_0^{k−1} Q_k A_{k−1}^{m−1} Q_m A_{m−1}^j for k ≤ m ≤ j (symmetric in k, m)."""
        k, m = min(k, m), max(k, m)
        if m > j:
            return np.zeros((4, 4))
        return self.T[k - 1] @ self.Q[k] @ self.A(k - 1, m - 1) @ self.Q[m] @ self.A(m - 1, j)


def coefficients(chain: Chain, q: Vector) -> tuple[Matrix, Matrix, Vector]:
    """The lecture's D_ic (n, n), h_icd (n, n, n) and C_i (n,) at one configuration q (0-based arrays)."""
    L = LectureTerms(chain, q)
    n = L.n
    J = [None] + list(chain.pseudo_inertia)  # J[j], 1-based
    m = [0.0] + list(chain.mass)
    r = [None] + [np.append(c, 1.0) for c in chain.com]  # r̄_j, homogeneous
    g = np.append(chain.gravity, 0.0)  # ḡ = (gx, gy, gz, 0)
    U = {(j, k): L.U(j, k) for j in range(1, n + 1) for k in range(1, j + 1)}

    D = np.zeros((n, n))
    for i in range(1, n + 1):
        for c in range(1, n + 1):
            D[i - 1, c - 1] = sum(np.trace(U[j, c] @ J[j] @ U[j, i].T) for j in range(max(i, c), n + 1))

    h = np.zeros((n, n, n))
    for j in range(1, n + 1):
        for c in range(1, j + 1):
            for d in range(c, j + 1):
                Ujcd_J = L.U2(j, c, d) @ J[j]
                for i in range(1, j + 1):
                    h[i - 1, c - 1, d - 1] += np.trace(Ujcd_J @ U[j, i].T)
    for c in range(n):  # h_icd = h_idc: U_jcd is symmetric in c, d
        for d in range(c + 1, n):
            h[:, d, c] = h[:, c, d]

    C = np.array([sum(-m[j] * (g @ U[j, i] @ r[j]) for j in range(i, n + 1)) for i in range(1, n + 1)])
    return D, h, C


def mass_matrix(chain: Chain, q: Vector) -> Matrix:
    """D(q) from the lecture's D_ic; (N, n, n) for a batch."""
    if q.ndim == 2:
        return np.array([mass_matrix(chain, row) for row in q])
    return coefficients(chain, q)[0]


def lagrange_terms(chain: Chain, q: Vector, qd: Vector, qdd: Vector) -> tuple[Vector, Vector, Vector]:
    """(Σ_c D_ic q̈_c, Σ_c Σ_d h_icd q̇_c q̇_d, C_i) for one state or, row by row, a batch."""
    if q.ndim == 2:
        rows = [lagrange_terms(chain, *state) for state in zip(q, qd, qdd)]
        return tuple(np.array(column) for column in zip(*rows))  # type: ignore[return-value]
    D, h, C = coefficients(chain, q)
    return D @ qdd, np.einsum("icd,c,d->i", h, qd, qd), C


def tip_jacobian(chain: Chain, q: Vector) -> Matrix:
    """Geometric Jacobian of the tip frame's origin p in the base frame, (6, n), from Δ_k = U_nk T_n⁻¹.

    Δ_k is joint k's twist in the base frame; a point p moves with Δ_k[:3, :3] p + Δ_k[:3, 3] per unit q̇_k.
    """
    L = LectureTerms(chain, q)
    n = L.n
    Tn_inv = inverse_transform(L.T[n])
    p = (L.T[n] @ chain.tip)[:3, 3]
    J = np.zeros((6, n))
    for k in range(1, n + 1):
        Delta = L.U(n, k) @ Tn_inv
        J[:3, k - 1] = Delta[:3, :3] @ p + Delta[:3, 3]
        J[3:, k - 1] = Delta[2, 1], Delta[0, 2], Delta[1, 0]
    return J
