"""The derivation: the lecture's D_ic, h_icd and C_i of a SymbolicChain as polynomials, and the ClosedForm.

What is derived is exactly what `dynamics/explicit.py` computes (docs/model.md's notation, 1-based in formulas):

    U_jk  = ∂T_j/∂q_k = Δ_k T_j,   U_jcd = Δ_min(c,d) Δ_max(c,d) T_j      (Δ_k: joint k's generator, base frame)
    D_ic  = Σ_{j≥max(i,c)}   Tr(U_jc J_j U_jiᵀ)   = Tr(Δ_c S_max(i,c) Δ_iᵀ)
    h_icd = Σ_{j≥max(i,c,d)} Tr(U_jcd J_j U_jiᵀ)  = Tr(Δ_c Δ_d S_max(i,c,d) Δ_iᵀ)      (c ≤ d; h_idc = h_icd)
    C_i   = Σ_{j≥i} −m_j ḡ U_ji r̄_j              = −ḡ Δ_i Σ_{j≥i} m_j T_j r̄_j
    τ_i   = Σ_c D_ic q̈_c + Σ_c Σ_d h_icd q̇_c q̇_d + C_i,      S_k = Σ_{j≥k} T_j J_j T_jᵀ

The right-hand sides are the lecture's sums with the order of summation changed (docs/model.md, "The same terms in
O(n)"). Two facts keep the expressions small enough for a 6-joint arm:

- Every trace is evaluated in the frame of link min(i, c, d), not the base frame. Tr(X Yᵀ) with X, Y of zero last
  row does not change when all its factors are moved to another frame by a rigid transform G (GᵀG has the identity
  as its rotation block, and only that block meets X Yᵀ), and in that frame no joint before min(i, c, d) appears:
  the base-frame form would carry q_1 … through every product and rely on cancellations to remove it again.
- The arithmetic is the trig algebra of algebra.py: polynomials in cos q_k, sin q_k, q_k and the parameters,
  reduced after every product, so that what cancels does cancel.

Numeric models: coefficients that outgrow 256 bits are rounded to doubles (they carry no more information than the
doubles they came from), terms below 1e-13 of the largest coefficient of their kind are dropped as rounding residue,
and results are shown as floats.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import sympy

from robot_dynamics.model import RobotModel
from robot_dynamics.spatial import PRISMATIC, REVOLUTE, inverse_transform
from robot_dynamics.symbolic.algebra import Poly, PolyMatrix, TrigAlgebra
from robot_dynamics.symbolic.chains import SymbolicChain, symbolic_chain

Expr = sympy.Expr

# In numeric models, terms below this fraction of the largest coefficient of their kind (D and h together, C
# alone) are rounding residue of a cancellation (a double-precision rotation is orthogonal only to ~1e-16).
_RESIDUE = 1e-13


@dataclass(frozen=True)
class ClosedForm:
    """τ = D(q) q̈ + h(q, q̇) + C(q) in closed form: the lecture's coefficients and the grouped torques.

    Indices are 0-based: D[i, c] is the lecture's D_{i+1,c+1}, h[i, c, d] its h_{i+1,c+1,d+1}, C[i] its C_{i+1}.
    H[i, c, d] (c ≤ d, else 0) is the coefficient of the product q̇_c q̇_d in τ_i: h_icc, or h_icd + h_idc = 2 h_icd.
    `symbols` maps every name used ("q1", "qd1", "qdd1", and with symbolic=True the file's parameters such as
    "m1", "L1", "r", "g") to its sympy symbol; `values` gives the file's numbers for the parameter symbols.
    """

    name: str
    source: str
    symbolic: bool
    slender: bool
    q: tuple[sympy.Symbol, ...]
    qd: tuple[sympy.Symbol, ...]
    qdd: tuple[sympy.Symbol, ...]
    D: sympy.ImmutableMatrix
    h: sympy.ImmutableDenseNDimArray
    C: sympy.ImmutableMatrix
    H: sympy.ImmutableDenseNDimArray  # H[i, c, d], c ≤ d: the coefficient of q̇_c q̇_d in τ_i (h_icc, or 2 h_icd)
    tau: sympy.ImmutableMatrix
    inertia: sympy.ImmutableMatrix  # Σ_c D_ic q̈_c
    coriolis: sympy.ImmutableMatrix  # Σ_c Σ_d h_icd q̇_c q̇_d
    gravity: sympy.ImmutableMatrix  # C_i
    symbols: Mapping[str, sympy.Symbol]
    values: Mapping[str, float]

    @property
    def dof(self) -> int:
        return len(self.q)

    @property
    def parameters(self) -> list[sympy.Symbol]:
        """The parameter symbols (symbolic=True), in the file's order."""
        return [self.symbols[name] for name in self.values]

    def terms(self, i: int) -> list[tuple[Expr, Expr]]:
        """τ_i grouped as the lecture groups it: (q̈_c, D_ic), (q̇_c q̇_d, h_icd + h_idc) for c ≤ d, (1, C_i).

        Zero coefficients are left out."""
        n = self.dof
        out: list[tuple[Expr, Expr]] = [(self.qdd[c], self.D[i, c]) for c in range(n)]
        out += [(self.qd[c] * self.qd[d], self.H[i, c, d]) for c in range(n) for d in range(c, n)]
        out.append((sympy.Integer(1), self.C[i]))
        return [(factor, coefficient) for factor, coefficient in out if coefficient != 0]


def derive(model: str | Path | RobotModel, *, symbolic: bool = False, slender: bool = False) -> ClosedForm:
    """The closed form of a model: a DH/URDF file path (or URDF text) or a loaded RobotModel (see chains.py)."""
    return derive_chain(symbolic_chain(model, symbolic=symbolic, slender=slender))


# ---------------------------------------------------------------------------------------------- matrices of the ring
def _identity(alg: TrigAlgebra) -> PolyMatrix:
    return [[alg.one if i == j else alg.zero for j in range(4)] for i in range(4)]


def _skew(w: Sequence[Poly], alg: TrigAlgebra) -> list[list[Poly]]:
    """[w]×."""
    x, y, z = w
    return [[alg.zero, -z, y], [z, alg.zero, -x], [-y, x, alg.zero]]


def _twist_matrix(w: Sequence[Poly], v: Sequence[Poly], alg: TrigAlgebra) -> PolyMatrix:
    """Δ = [[[w]×, v], [0, 0]]."""
    K = _skew(w, alg)
    return [K[0] + [v[0]], K[1] + [v[1]], K[2] + [v[2]], [alg.zero] * 4]


def _transform_twist(
    X: PolyMatrix, w: Sequence[Poly], v: Sequence[Poly], alg: TrigAlgebra
) -> tuple[list[Poly], list[Poly]]:
    """X Δ X⁻¹ for X = [[R, p], [0, 1]]: ω' = R ω, v' = R v + p × ω'."""
    R = [row[:3] for row in X[:3]]
    p = [X[i][3] for i in range(3)]
    w2 = [alg.dot(R[i], w) for i in range(3)]
    Rv = [alg.dot(R[i], v) for i in range(3)]
    cross = [p[1] * w2[2] - p[2] * w2[1], p[2] * w2[0] - p[0] * w2[2], p[0] * w2[1] - p[1] * w2[0]]
    return w2, [alg.reduce(Rv[i] + cross[i]) for i in range(3)]


def _motion(kind: int, axis: Sequence[Poly], k: int, alg: TrigAlgebra) -> PolyMatrix:
    """exp(Q q_k): R = 1 + s K + (1 − c) K² about the unit axis (Rodrigues), or a shift q_k along it.

    spatial.joint_motion in the ring, where cos q_k and sin q_k are the generators c_k, s_k.
    """
    M = _identity(alg)
    if kind == PRISMATIC:
        for i in range(3):
            M[i][3] = axis[i] * alg.variable(k)
        return M
    K = _skew(axis, alg)
    K2 = [[alg.dot(K[i], [K[0][j], K[1][j], K[2][j]]) for j in range(3)] for i in range(3)]
    c, s = alg.cos(k), alg.sin(k)
    for i in range(3):
        for j in range(3):
            M[i][j] = M[i][j] + s * K[i][j] + (alg.one - c) * K2[i][j]
    return M


def _axis_twist(kind: int, axis: Sequence[Poly], alg: TrigAlgebra) -> tuple[list[Poly], list[Poly]]:
    """Q as a twist (ω, v): (a, 0) for a revolute joint, (0, a) for a prismatic one."""
    zero = [alg.zero] * 3
    return (list(axis), zero) if kind == REVOLUTE else (zero, list(axis))


def _trace_ab(X: PolyMatrix, Y: PolyMatrix, alg: TrigAlgebra) -> Poly:
    """Tr(X Yᵀ) = Σ_ab X_ab Y_ab (only the top 3 rows: Y, a generator, has a zero last row)."""
    return alg.dot([x for row in X[:3] for x in row], [y for row in Y[:3] for y in row])


# ---------------------------------------------------------------------------------------------- the derivation
class Derivation:
    """The lecture's coefficients of one chain, as reduced polynomials (0-based indices throughout).

    `algebra` is the polynomial arithmetic; bench/derive.py passes variants that reduce with sympy's own functions.
    """

    def __init__(self, chain: SymbolicChain, algebra: type[TrigAlgebra] = TrigAlgebra) -> None:
        self.chain = chain
        self.n = n = chain.dof
        inverse_after = [inverse_transform(chain.after[k], xp=sympy) for k in range(n)]
        constants = _constants(chain) + [x for M in inverse_after for x in M]
        self.alg = alg = algebra(chain.kinds, constants, rounding=not chain.symbolic)
        self.before = [alg.matrix(chain.before[k]) for k in range(n)]
        self.after = [alg.matrix(chain.after[k]) for k in range(n)]
        self.J = [alg.matrix(chain.pseudo_inertia[k]) for k in range(n)]
        axes = [[alg.const(x) for x in chain.axes[k]] for k in range(n)]
        # A_k = before_k · exp(Q_k q_k) · after_k
        self.A = [
            alg.matmul(alg.matmul(self.before[k], _motion(chain.kinds[k], axes[k], k, alg)), self.after[k])
            for k in range(n)
        ]
        # Joint k's generator in its own link frame k: after_k⁻¹ Q_k after_k (constant), and in the frame between
        # before_k and the joint's motion, seen from frame k−1: before_k Q_k before_k⁻¹ (constant too).
        twists = [_axis_twist(chain.kinds[k], axes[k], alg) for k in range(n)]
        self.own = [_transform_twist(alg.matrix(inverse_after[k]), *twists[k], alg) for k in range(n)]
        self.entry = [_transform_twist(self.before[k], *twists[k], alg) for k in range(n)]

    def frame(self, m: int) -> tuple[list[PolyMatrix], list[PolyMatrix], list[PolyMatrix]]:
        """In link frame m: poses L_j = A_{m+1} ⋯ A_j, generators Δ_k and S_k = Σ_{j≥k} L_j J_j L_jᵀ (k, j ≥ m)."""
        alg, n = self.alg, self.n
        L: list[PolyMatrix] = [_identity(alg)] * (m + 1)
        for j in range(m + 1, n):
            L.append(alg.matmul(L[j - 1], self.A[j]))
        Delta: list[PolyMatrix] = [[]] * n
        Delta[m] = _twist_matrix(*self.own[m], alg)
        for k in range(m + 1, n):  # Δ_k = L_{k−1} (before_k Q_k before_k⁻¹) L_{k−1}⁻¹: no q_k in it
            Delta[k] = _twist_matrix(*_transform_twist(L[k - 1], *self.entry[k], alg), alg)
        S: list[PolyMatrix] = [[]] * (n + 1)
        S[n] = [[alg.zero] * 4 for _ in range(4)]
        for j in range(n - 1, m - 1, -1):
            P = alg.matmul(alg.matmul(L[j], self.J[j]), [list(col) for col in zip(*L[j])])
            S[j] = [[alg.reduce(S[j + 1][a][b] + P[a][b]) for b in range(4)] for a in range(4)]
        return L, Delta, S

    def coefficients(self) -> tuple[list[list[Poly]], list[list[list[Poly]]], list[Poly]]:
        """D_ic, h_icd and C_i, each computed in the frame of link min(i, c, d)."""
        alg, n = self.alg, self.n
        D = [[alg.zero] * n for _ in range(n)]
        h = [[[alg.zero] * n for _ in range(n)] for _ in range(n)]
        C = [alg.zero] * n
        gravity = [alg.const(g) for g in self.chain.gravity]
        for m in range(n):
            L, Delta, S = self.frame(m)
            gravity = [alg.dot([self.A[m][r][i] for r in range(3)], gravity) for i in range(3)]  # g⁽ᵐ⁾ = R_mᵀ g⁽ᵐ⁻¹⁾
            for c in range(m, n):  # D_mc = Tr(Δ_c S_c Δ_mᵀ), c ≥ m
                D[m][c] = D[c][m] = _trace_ab(alg.matmul(Delta[c], S[c]), Delta[m], alg)
            products: dict[tuple[int, int], PolyMatrix] = {}
            for i in range(m, n):
                for c in range(m, n):
                    if i != m and c != m:
                        continue  # min(i, c, d) = min(i, c) must be m for this frame
                    for d in range(c, n):
                        if (c, d) not in products:
                            products[c, d] = alg.matmul(Delta[c], Delta[d])
                        value = _trace_ab(alg.matmul(products[c, d], S[max(i, d)]), Delta[i], alg)
                        h[i][c][d] = h[i][d][c] = value
            C[m] = self.gravity_term(m, L, Delta, gravity)
        return D, h, C

    def gravity_term(self, i: int, L: list[PolyMatrix], Delta: list[PolyMatrix], gravity: list[Poly]) -> Poly:
        """C_i = −ḡ Δ_i Σ_{j≥i} m_j T_j r̄_j, in frame i: −g⁽ⁱ⁾ · ([Δ_i]₃ₓ₄ Σ_j m_j L_j r̄_j)."""
        alg, chain = self.alg, self.chain
        moment = [alg.zero] * 4
        for j in range(i, self.n):
            r = [alg.const(x) for x in chain.com[j]] + [alg.one]
            mass = alg.const(chain.mass[j])
            for a in range(4):
                moment[a] = moment[a] + mass * alg.dot(L[j][a], r)
        moment = [alg.reduce(x) for x in moment]
        pulled = [alg.dot(Delta[i][a], moment) for a in range(3)]
        return -alg.dot(gravity, pulled)


def _constants(chain: SymbolicChain) -> list[Expr]:
    """Every constant the derivation reads."""
    out: list[Expr] = list(chain.gravity) + list(chain.mass)
    for k in range(chain.dof):
        out += list(chain.axes[k]) + list(chain.com[k])
        out += list(chain.before[k]) + list(chain.after[k]) + list(chain.pseudo_inertia[k])
    return out


def _without_residue(
    alg: TrigAlgebra, D: list[list[Poly]], h: list[list[list[Poly]]], C: list[Poly]
) -> tuple[Any, Any, Any]:
    """D, h and C with rounding residue dropped (terms below _RESIDUE of the largest of their kind)."""
    n = len(C)
    flat = [D[i][c] for i in range(n) for c in range(n)]
    flat += [h[i][c][d] for i in range(n) for c in range(n) for d in range(n)]
    kept = iter(alg.pruned(flat, _RESIDUE))
    D = [[next(kept) for _ in range(n)] for _ in range(n)]
    h = [[[next(kept) for _ in range(n)] for _ in range(n)] for _ in range(n)]
    return D, h, alg.pruned(C, _RESIDUE)


def derive_chain(chain: SymbolicChain) -> ClosedForm:
    """The closed form of a SymbolicChain: coefficients derived, turned into Expr, torques grouped."""
    derivation = Derivation(chain)
    D_poly, h_poly, C_poly = derivation.coefficients()
    alg, n = derivation.alg, chain.dof
    if not chain.symbolic:
        D_poly, h_poly, C_poly = _without_residue(alg, D_poly, h_poly, C_poly)
    as_float = not chain.symbolic

    def expr(p: Poly) -> Expr:
        return alg.to_expr(p, as_float)

    D = sympy.ImmutableMatrix(n, n, lambda i, c: expr(D_poly[i][c]) if i <= c else 0)
    D = sympy.ImmutableMatrix(n, n, lambda i, c: D[min(i, c), max(i, c)])
    h_list = [[[sympy.Integer(0)] * n for _ in range(n)] for _ in range(n)]
    H_list = [[[sympy.Integer(0)] * n for _ in range(n)] for _ in range(n)]
    for i in range(n):
        for c in range(n):
            for d in range(c, n):
                h_list[i][c][d] = h_list[i][d][c] = expr(h_poly[i][c][d])
                # h_icd q̇_c q̇_d and h_idc q̇_d q̇_c are one product; doubling the polynomial is cheaper than 2·Expr
                H_list[i][c][d] = h_list[i][c][d] if c == d else expr(h_poly[i][c][d] * 2)
    h = sympy.ImmutableDenseNDimArray(h_list, (n, n, n))
    H = sympy.ImmutableDenseNDimArray(H_list, (n, n, n))
    C = sympy.ImmutableMatrix(n, 1, [expr(p) for p in C_poly])
    q = alg.q
    qd = tuple(sympy.Symbol(f"qd{k + 1}") for k in range(n))
    qdd = tuple(sympy.Symbol(f"qdd{k + 1}") for k in range(n))
    inertia = [sympy.Add(*[D[i, c] * qdd[c] for c in range(n)]) for i in range(n)]
    coriolis = [sympy.Add(*[H[i, c, d] * qd[c] * qd[d] for c in range(n) for d in range(c, n)]) for i in range(n)]
    symbols = {s.name: s for s in (*q, *qd, *qdd)}
    symbols.update(chain.parameters)
    return ClosedForm(
        name=chain.name,
        source=chain.source,
        symbolic=chain.symbolic,
        slender=chain.slender,
        q=q,
        qd=qd,
        qdd=qdd,
        D=D,
        h=h,
        C=C,
        H=H,
        tau=sympy.ImmutableMatrix([inertia[i] + coriolis[i] + C[i] for i in range(n)]),
        inertia=sympy.ImmutableMatrix(inertia),
        coriolis=sympy.ImmutableMatrix(coriolis),
        gravity=C,
        symbols=symbols,
        values=dict(chain.values),
    )
