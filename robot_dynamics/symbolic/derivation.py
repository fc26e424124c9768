"""Closed forms of the Lagrange–Euler torques: the lecture's D_ic, h_icd and C_i as sympy expressions, and code.

    >>> from robot_dynamics.symbolic import derive
    >>> form = derive("config/two_link_arm.yaml", symbolic=True)
    >>> form.D[0, 1]          # D_12, 0-based indices
    L1*L2*m2*cos(q2)/2 + L2**2*m2/3 + m2*r**2/4

What is derived is exactly what `dynamics/explicit.py` computes (MODEL.md's notation, 1-based in formulas):

    U_jk  = ∂T_j/∂q_k = Δ_k T_j,   U_jcd = Δ_min(c,d) Δ_max(c,d) T_j      (Δ_k: joint k's generator, base frame)
    D_ic  = Σ_{j≥max(i,c)}   Tr(U_jc J_j U_jiᵀ)   = Tr(Δ_c S_max(i,c) Δ_iᵀ)
    h_icd = Σ_{j≥max(i,c,d)} Tr(U_jcd J_j U_jiᵀ)  = Tr(Δ_c Δ_d S_max(i,c,d) Δ_iᵀ)      (c ≤ d; h_idc = h_icd)
    C_i   = Σ_{j≥i} −m_j ḡ U_ji r̄_j              = −ḡ Δ_i Σ_{j≥i} m_j T_j r̄_j
    τ_i   = Σ_c D_ic q̈_c + Σ_c Σ_d h_icd q̇_c q̇_d + C_i,      S_k = Σ_{j≥k} T_j J_j T_jᵀ

The right-hand sides are the lecture's sums with the order of summation changed (MODEL.md, "The same terms in
O(n)"). Two facts keep the expressions small enough for a 6-joint arm:

- Every trace is evaluated in the frame of link min(i, c, d), not the base frame. Tr(X Yᵀ) with X, Y of zero last
  row does not change when all its factors are moved to another frame by a rigid transform G (GᵀG has the identity
  as its rotation block, and only that block meets X Yᵀ), and in that frame no joint before min(i, c, d) appears:
  the base-frame form would carry q_1 … through every product and rely on cancellations to remove it again.
- The arithmetic is done on polynomials in c_k = cos q_k, s_k = sin q_k (revolute), q_k (prismatic) and the
  parameters, with exact rational coefficients (sympy's sparse `PolyRing`, far faster than `Expr`), reduced after
  every product modulo s_k² + c_k² − 1 (no s_k above the first power). That normal form is unique, so terms that
  cancel do cancel, and a coefficient that is zero comes out as 0 (the lecture's h_212 = h_221 = h_222 = 0).

Numbers. With `symbolic=True` (DH files only) every parameter the file gives as a plain number stays a symbol named
as in the file (m1, L1, r, g …); parameters given as expressions are their expressions, and numbers written in the
file are read exactly (0.5 → 1/2). Otherwise the derivation reads the loaded model's numeric `Chain` (URDF, DH, or a
RobotModel, payload included): each float is taken as the exact decimal it prints as (0.4318 → 2159/5000), and the
fixed joint frames' entries below 1e-14 as the 0 they stand for (cos(π/2) is 6e-17 in floating point), which keeps
exact cancellation working. Coefficients that outgrow 256 bits are rounded to doubles (they carry no more
information than the doubles they came from), terms below 1e-13 of the largest coefficient of their kind are dropped
as rounding residue, and results are shown as floats. `slender=True` is the lecture's L ≫ r: DH cylinders get
radius 0 (a rod), which drops exactly the r² terms.

The closed form covers D(q) q̈ + h(q, q̇) + C(q), the Lagrange–Euler terms; friction and an external wrench, which a
RobotModel may also carry, are not part of it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from operator import itemgetter
from pathlib import Path
from typing import Any

import numpy as np
import sympy
from sympy.polys.domains import QQ
from sympy.polys.orderings import lex
from sympy.polys.rings import PolyElement, PolyRing

from robot_dynamics.errors import ModelError
from robot_dynamics.model import RobotModel
from robot_dynamics.spatial import PRISMATIC, REVOLUTE

Expr = sympy.Expr
Poly = PolyElement
PolyMatrix = list[list[PolyElement]]

SYMPY_MATH: Mapping[str, Any] = {"pi": sympy.pi, "sqrt": sympy.sqrt, "sin": sympy.sin, "cos": sympy.cos}
FORMATS = ("text", "latex", "python", "c")

# Fixed-frame entries this small are rounding residue of exact zeros (cos(π/2) = 6.1e-17): rotation entries are
# O(1) and translations are in metres, so 1e-14 is far below anything physical.
_FRAME_ZERO = 1e-14
# Coefficients of numeric models above this many bits (numerator + denominator) are rounded to doubles.
_EXACT_BITS = 256
# In numeric models, terms below this fraction of the largest coefficient of their kind (D and h together, C
# alone) are rounding residue of a cancellation (a double-precision rotation is orthogonal only to ~1e-16).
_RESIDUE = 1e-13


# ---------------------------------------------------------------------------------------------- plain data
@dataclass(frozen=True)
class SymbolicChain:
    """What the derivation reads, as sympy values: the fields of model.Chain, exact (numbers or symbols)."""

    name: str
    source: str
    kinds: tuple[int, ...]
    axes: tuple[tuple[Expr, Expr, Expr], ...]
    before: tuple[sympy.ImmutableMatrix, ...]  # A_k(q) = before_k · exp(Q_k q_k) · after_k
    after: tuple[sympy.ImmutableMatrix, ...]
    pseudo_inertia: tuple[sympy.ImmutableMatrix, ...]  # J_j in frame j
    mass: tuple[Expr, ...]
    com: tuple[tuple[Expr, Expr, Expr], ...]  # r̄_j in frame j
    gravity: tuple[Expr, Expr, Expr]
    parameters: Mapping[str, sympy.Symbol]  # the symbols standing for the file's parameters (empty if numeric)
    values: Mapping[str, float]  # the file's numbers for those symbols
    symbolic: bool
    slender: bool

    @property
    def dof(self) -> int:
        return len(self.kinds)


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
        """τ_i grouped as the lecture groups it: (q̈_c, D_ic), (q̇_c q̇_d, h_icd + h_idc) for c ≤ d, (1, C_i); no zeros."""
        n = self.dof
        out: list[tuple[Expr, Expr]] = [(self.qdd[c], self.D[i, c]) for c in range(n)]
        out += [(self.qd[c] * self.qd[d], self.H[i, c, d]) for c in range(n) for d in range(c, n)]
        out.append((sympy.Integer(1), self.C[i]))
        return [(factor, coefficient) for factor, coefficient in out if coefficient != 0]


# ---------------------------------------------------------------------------------------------- the API
def derive(model: str | Path | RobotModel, *, symbolic: bool = False, slender: bool = False) -> ClosedForm:
    """The closed form of a model: a DH/URDF file path (or URDF text) or a loaded RobotModel (module docstring)."""
    return derive_chain(symbolic_chain(model, symbolic=symbolic, slender=slender))


def symbolic_chain(model: str | Path | RobotModel, *, symbolic: bool = False, slender: bool = False) -> SymbolicChain:
    """The SymbolicChain of a model, after the same checks (and errors) as loading it for the numeric core."""
    if isinstance(model, RobotModel):
        if symbolic:
            raise ModelError(
                "symbolic parameters (--symbolic) need a DH file path: they are the file's named parameters, "
                "and a loaded RobotModel has numbers only",
                source=model.source,
            )
        if slender:
            raise ModelError(
                "slender links (--slender) need a DH file path with cylinder links; a loaded RobotModel has no shapes",
                source=model.source,
            )
        return numeric_chain(model)
    if not isinstance(model, (str, Path)):
        raise ModelError(f"derive() takes a DH/URDF file path or a RobotModel, got {type(model).__name__}")
    if isinstance(model, str) and model.lstrip().startswith("<"):  # URDF text, as load_model takes it
        if symbolic or slender:
            raise ModelError("symbolic parameters and slender links need a DH file; URDF text has numbers only")
        from robot_dynamics.sources import load_model

        return numeric_chain(load_model(model))
    path = Path(model)
    if not path.is_file():
        raise ModelError(f"no such file: {path}")
    is_dh = path.suffix.lower() in (".yaml", ".yml")
    if not is_dh and (symbolic or slender):
        what = "symbolic parameters (--symbolic) need" if symbolic else "slender links (--slender) need"
        why = "the file's named parameters" if symbolic else "cylinder links whose radius can be set to 0"
        raise ModelError(f"{what} a DH file (.yaml) with {why}; a URDF has numbers and inertias only", source=str(path))
    if not is_dh:
        from robot_dynamics.sources import load_model

        return numeric_chain(load_model(path))
    from robot_dynamics.sources import dh

    description = dh.read_dh(path)
    if slender:
        description = slender_description(description)
    model_ = dh.build_model(description)  # the core's checks, so that a bad file fails here exactly as it does there
    if symbolic:
        return dh_chain(description, slender=slender)
    return replace(numeric_chain(model_), name=description.name, slender=slender)


def slender_description(description: Any) -> Any:
    """The DH description with every cylinder's radius set to 0: the lecture's slender link, L ≫ r."""
    joints = []
    found = False
    for row in description.joints:
        link = row.link
        if link.shape == "cylinder":
            found = True
            link = replace(link, shape_args={**link.shape_args, "radius": 0})
        joints.append(replace(row, link=link))
    if not found:
        raise ModelError(
            "slender links (--slender) set the cylinder links' radii to 0, but the file has no cylinder link",
            source=description.source,
        )
    return replace(description, joints=tuple(joints))


# ---------------------------------------------------------------------------------------------- chains
def numeric_chain(model: RobotModel) -> SymbolicChain:
    """A loaded model's Chain with each float as the exact decimal it prints as (fixed-frame residue → 0)."""
    chain = model.chain
    n = chain.dof
    return SymbolicChain(
        name=Path(model.source).stem if model.source and not model.source.startswith("<") else model.source,
        source=model.source,
        kinds=tuple(int(k) for k in chain.kinds),
        axes=tuple(tuple(exact(x) for x in chain.axes[k]) for k in range(n)),  # type: ignore[misc]
        before=tuple(_frame_matrix(chain.before[k]) for k in range(n)),
        after=tuple(_frame_matrix(chain.after[k]) for k in range(n)),
        pseudo_inertia=tuple(sympy.ImmutableMatrix(4, 4, [exact(x) for x in chain.pseudo_inertia[k].ravel()]) for k in range(n)),
        mass=tuple(exact(m) for m in chain.mass),
        com=tuple(tuple(exact(x) for x in chain.com[k]) for k in range(n)),  # type: ignore[misc]
        gravity=tuple(exact(x) for x in chain.gravity),  # type: ignore[arg-type]
        parameters={},
        values={},
        symbolic=False,
        slender=False,
    )


def dh_chain(description: Any, *, slender: bool = False) -> SymbolicChain:
    """A DH description evaluated with its plain-number parameters as symbols (derived ones as their expressions)."""
    from robot_dynamics.sources import dh

    src = description.source
    n = len(description.joints)
    reserved = {f"{prefix}{k}" for prefix in ("q", "qd", "qdd") for k in range(1, n + 1)}
    parameters: dict[str, sympy.Symbol] = {}
    for name, value in description.parameters.items():
        if name in reserved:
            raise ModelError(f"parameters: {name!r} is also the name of a joint variable; rename it to derive symbolically", source=src)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            parameters[name] = sympy.Symbol(name)
    floats = dh.evaluate_parameters(description)
    names = {k: exact(v) for k, v in dh.evaluate_parameters(description, SYMPY_MATH, parameters).items()}

    def value(expr: Any, where: str) -> Expr:
        return exact(dh.evaluate(expr, names, where, SYMPY_MATH))

    before, after, pseudo, masses, coms = [], [], [], [], []
    for index, row in enumerate(description.joints):
        where = f"{src}: joints[{index}] ({row.name})"
        a, alpha, d, theta = (value(getattr(row, key), f"{where}.{key}") for key in ("a", "alpha", "d", "theta"))
        B, F = joint_frames(description.convention, row.kind, a, alpha, d, theta)
        mass = value(row.link.mass, f"{where}.link.mass")
        com = tuple(value(c, f"{where}.link.com") for c in row.link.com)
        inertia = sympy.Matrix(dh.link_inertia(row.link, mass, names, f"{where}.link", SYMPY_MATH)).applyfunc(exact)
        before.append(B)
        after.append(F)
        pseudo.append(pseudo_inertia(mass, com, inertia))
        masses.append(mass)
        coms.append(com)
    gravity = tuple(value(g, f"{src}: gravity") for g in description.gravity)
    one, zero = sympy.Integer(1), sympy.Integer(0)
    return SymbolicChain(
        name=description.name,
        source=src,
        kinds=tuple(row.kind for row in description.joints),
        axes=tuple((zero, zero, one) for _ in range(n)),
        before=tuple(before),
        after=tuple(after),
        pseudo_inertia=tuple(pseudo),
        mass=tuple(masses),
        com=tuple(coms),  # type: ignore[arg-type]
        gravity=gravity,  # type: ignore[arg-type]
        parameters=parameters,
        values={name: float(floats[name]) for name in parameters},
        symbolic=True,
        slender=slender,
    )


def exact(x: Any) -> Expr:
    """x as an exact sympy number or expression: floats become the decimal they print as (0.1 → 1/10)."""
    if isinstance(x, (float, np.floating)):
        return sympy.Rational(repr(float(x)))
    if isinstance(x, (int, np.integer)):
        return sympy.Integer(int(x))
    e = sympy.sympify(x)
    floats = e.atoms(sympy.Float)
    return e.xreplace({f: sympy.Rational(repr(float(f))) for f in floats}) if floats else e


def _frame_matrix(M: np.ndarray) -> sympy.ImmutableMatrix:
    """A fixed 4x4 joint frame, exact, with rounding residue of zeros (|x| < 1e-14) set to 0."""
    return sympy.ImmutableMatrix(4, 4, [sympy.Integer(0) if abs(x) < _FRAME_ZERO else exact(x) for x in M.ravel()])


def rot_x(angle: Expr) -> sympy.ImmutableMatrix:
    """Rotation about x by `angle`, 4x4 (sympy)."""
    c, s = sympy.cos(angle), sympy.sin(angle)
    return sympy.ImmutableMatrix([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])


def rot_z(angle: Expr) -> sympy.ImmutableMatrix:
    """Rotation about z by `angle`, 4x4 (sympy)."""
    c, s = sympy.cos(angle), sympy.sin(angle)
    return sympy.ImmutableMatrix([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])


def trans(x: Expr = 0, y: Expr = 0, z: Expr = 0) -> sympy.ImmutableMatrix:
    """Pure translation, 4x4 (sympy)."""
    return sympy.ImmutableMatrix([[1, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z], [0, 0, 0, 1]])


def joint_frames(
    convention: str, kind: int, a: Expr, alpha: Expr, d: Expr, theta: Expr
) -> tuple[sympy.ImmutableMatrix, sympy.ImmutableMatrix]:
    """(before, after) of one DH row, A(q) = before · exp(Q_z q) · after: dh.joint_frames with sympy matrices."""
    if convention == "standard":  # A = Rz(θ) Tz(d) Tx(a) Rx(α)
        if kind == REVOLUTE:
            return rot_z(theta), trans(z=d) * trans(x=a) * rot_x(alpha)
        return rot_z(theta) * trans(z=d), trans(x=a) * rot_x(alpha)
    fixed = rot_x(alpha) * trans(x=a)  # modified: A = Rx(α) Tx(a) Rz(θ) Tz(d)
    if kind == REVOLUTE:
        return fixed * rot_z(theta), trans(z=d)
    return fixed * rot_z(theta) * trans(z=d), sympy.ImmutableMatrix(sympy.eye(4))


def pseudo_inertia(mass: Expr, com: Sequence[Expr], inertia: sympy.Matrix) -> sympy.ImmutableMatrix:
    """J = [[tr(I_o)/2 · 1 − I_o, m c], [m cᵀ, m]] with I_o = I_c + m (|c|² 1 − c cᵀ): RigidBody.pseudo_inertia."""
    c = sympy.Matrix(com)
    I_o = inertia + mass * ((c.T * c)[0, 0] * sympy.eye(3) - c * c.T)
    J = sympy.zeros(4, 4)
    J[:3, :3] = I_o.trace() / 2 * sympy.eye(3) - I_o
    J[:3, 3] = mass * c
    J[3, :3] = (mass * c).T
    J[3, 3] = mass
    return sympy.ImmutableMatrix(J.applyfunc(sympy.expand))


# ---------------------------------------------------------------------------------------------- the algebra
class TrigAlgebra:
    """Polynomials in c_k, s_k (revolute joints), q_k (prismatic), parameters and opaque constants, over QQ.

    Kept reduced modulo s_k² + c_k² − 1: every s_k to a power ≤ 1. {s_k² + c_k² − 1} is a Gröbner basis (the
    leading terms s_k² are coprime), so the reduced form is unique and zero is recognised exactly.

    With `rounding` (numeric models), a coefficient whose numerator and denominator together pass 256 bits is
    rounded to the nearest double: the inputs are doubles, so those digits carry no information, and without this a
    chain with arbitrary rotations grows coefficients of hundreds of digits (exact products of 17-digit decimals).
    """

    def __init__(self, kinds: Sequence[int], constants: Iterable[Expr], *, rounding: bool = False) -> None:
        self.rounding = rounding
        self.q = tuple(sympy.Symbol(f"q{k + 1}") for k in range(len(kinds)))
        gens: list[sympy.Symbol] = []
        self._meaning: list[Expr] = []  # what each generator stands for, for the way back to Expr
        self._trig: dict[int, tuple[int, int]] = {}  # joint → (index of c_k, index of s_k)
        self._prismatic: dict[int, int] = {}
        for k, kind in enumerate(kinds):
            if kind == REVOLUTE:
                self._trig[k] = (len(gens), len(gens) + 1)
                gens += [sympy.Dummy(f"c{k + 1}"), sympy.Dummy(f"s{k + 1}")]
                self._meaning += [sympy.cos(self.q[k]), sympy.sin(self.q[k])]
            else:
                self._prismatic[k] = len(gens)
                gens.append(sympy.Dummy(f"q{k + 1}"))
                self._meaning.append(self.q[k])
        # Symbols and anything not polynomial (sqrt(2), cos(alpha) for a symbolic alpha) become generators too.
        self._opaque: dict[Expr, sympy.Symbol] = {}
        for atom in sorted(_opaque_atoms(constants), key=sympy.default_sort_key):
            self._opaque[atom] = sympy.Dummy(str(atom)) if not atom.is_Symbol else atom
            gens.append(self._opaque[atom])
            self._meaning.append(atom)
        self.ring = PolyRing(gens, QQ, lex)
        self._pairs = [(s, c) for c, s in self._trig.values()]
        s_index = [s for s, _ in self._pairs]
        # the exponents of all s_k of a monomial, as a tuple, in one C-level call
        self._high: Callable[[tuple[int, ...]], tuple[int, ...]] | None = (
            None if not s_index else itemgetter(*s_index) if len(s_index) > 1 else (lambda m, i=s_index[0]: (m[i],))
        )
        self.zero = self.ring.zero
        self.one = self.ring.one

    # -- conversions
    def const(self, expr: Expr) -> Poly:
        """A constant (no q) as a ring element."""
        e = sympy.sympify(expr)
        if self._opaque:
            e = e.xreplace({atom: gen for atom, gen in self._opaque.items() if not atom.is_Symbol})
        return self.ring.from_expr(e)

    def cos(self, k: int) -> Poly:
        return self.ring.gens[self._trig[k][0]]

    def sin(self, k: int) -> Poly:
        return self.ring.gens[self._trig[k][1]]

    def variable(self, k: int) -> Poly:
        """q_k of a prismatic joint."""
        return self.ring.gens[self._prismatic[k]]

    def to_expr(self, p: Poly, as_float: bool = False) -> Expr:
        """p as a sympy Expr in cos/sin of q_k (angle sums recombined), q_k and the parameters; floats if asked."""
        terms = []
        for factors, coeff in _combine_angle_sums(self._extended_terms(p)).items():
            number = sympy.Rational(int(coeff.numerator), int(coeff.denominator))
            if as_float:
                number = sympy.Float(number, 15)
            terms.append(sympy.Mul(number, *(self._atom(atom) ** e for atom, e in factors)))
        return sympy.Add(*terms)

    def _extended_terms(self, p: Poly) -> dict[tuple[Any, ...], Any]:
        """p's terms keyed by ((atom, exponent), …): atoms ("cos"/"sin", joints) for c_k/s_k, ("gen", g) for the rest."""
        trig = {index: (name, (k,)) for k, pair in self._trig.items() for index, name in zip(pair, ("cos", "sin"))}
        out = {}
        for monom, coeff in p.terms():
            factors = tuple(sorted((trig.get(g, ("gen", (g,))), e) for g, e in enumerate(monom) if e))
            out[factors] = coeff
        return out

    def _atom(self, atom: tuple[str, tuple[int, ...]]) -> Expr:
        kind, index = atom
        if kind == "gen":
            return self._meaning[index[0]]
        angle = sympy.Add(*(self.q[k] for k in index))
        return sympy.cos(angle) if kind == "cos" else sympy.sin(angle)

    # -- arithmetic
    def reduce(self, p: Poly) -> Poly:
        """p modulo s_k² + c_k² − 1: s_k^e → s_k^(e mod 2) (1 − c_k²)^(e div 2)."""
        return self._element(dict(p))

    def _element(self, terms: dict[tuple[int, ...], Any]) -> Poly:
        """The reduced (and, with rounding, rounded) ring element of a dict of terms."""
        high = self._high
        if high is not None and not all(max(high(m)) < 2 for m in terms):
            terms = self._expand_squares(terms)
        if self.rounding:
            out = {}
            for m, k in terms.items():
                if k:
                    out[m] = k if k.numerator.bit_length() + k.denominator.bit_length() <= _EXACT_BITS else QQ(*float(k).as_integer_ratio())
            return self.ring.dtype(out)
        return self.ring.dtype({m: k for m, k in terms.items() if k})

    def _expand_squares(self, terms: dict[tuple[int, ...], Any]) -> dict[tuple[int, ...], Any]:
        """The terms with every s_k² replaced by 1 − c_k² (see reduce)."""
        high, pairs = self._high, self._pairs
        out: dict[tuple[int, ...], Any] = {}
        get = out.get
        zero = QQ.zero
        for monom, coeff in terms.items():
            if max(high(monom)) < 2:  # type: ignore[misc]
                out[monom] = get(monom, zero) + coeff
                continue
            pending = [(monom, coeff)]
            for s, c in pairs:
                expanded = []
                for m, k in pending:
                    half, rest = divmod(m[s], 2)
                    if not half:
                        expanded.append((m, k))
                        continue
                    base = list(m)
                    base[s] = rest
                    for t in range(half + 1):  # (1 − c²)^half = Σ_t C(half, t) (−c²)^t
                        mm = list(base)
                        mm[c] += 2 * t
                        expanded.append((tuple(mm), k * (math.comb(half, t) * (-1) ** t)))
                pending = expanded
            for m, k in pending:
                out[m] = get(m, zero) + k
        return out

    def pruned(self, polys: Sequence[Poly], relative: float) -> list[Poly]:
        """The polys without the terms below `relative` times the largest coefficient among them all."""
        scale = max((abs(float(k)) for p in polys for k in p.values()), default=0.0)
        floor = relative * scale
        return [self.ring.dtype({m: k for m, k in p.items() if abs(float(k)) >= floor}) for p in polys]

    def dot(self, xs: Iterable[Poly], ys: Iterable[Poly]) -> Poly:
        """Σ x·y, reduced: all products summed into one dict (adding ring elements would copy the sum each time)."""
        acc: dict[tuple[int, ...], Any] = {}
        get = acc.get
        mul = self.ring.monomial_mul
        zero = QQ.zero
        for x, y in zip(xs, ys):
            if not x or not y:
                continue
            y_terms = list(y.items())
            for mx, kx in x.items():
                for my, ky in y_terms:
                    m = mul(mx, my)
                    acc[m] = get(m, zero) + kx * ky
        return self._element(acc)

    def matmul(self, A: PolyMatrix, B: PolyMatrix) -> PolyMatrix:
        """A · B, every entry reduced."""
        columns = list(zip(*B))
        return [[self.dot(row, col) for col in columns] for row in A]

    def matrix(self, M: sympy.Matrix) -> PolyMatrix:
        """A constant sympy matrix as nested lists of ring elements."""
        return [[self.const(M[i, j]) for j in range(M.cols)] for i in range(M.rows)]


def _opaque_atoms(exprs: Iterable[Expr]) -> set[Expr]:
    """The parts of the constants that are not polynomial over QQ: symbols, sqrt(2), pi, cos(alpha) …"""
    found: set[Expr] = set()

    def visit(e: Expr) -> None:
        if e.is_Rational:
            return
        if e.is_Add or e.is_Mul:
            for arg in e.args:
                visit(arg)
        elif e.is_Pow and e.exp.is_Integer and e.exp > 0:
            visit(e.base)
        else:
            found.add(e)

    for expr in exprs:
        visit(sympy.sympify(expr))
    return found


def _combine_angle_sums(terms: dict[tuple[Any, ...], Any]) -> dict[tuple[Any, ...], Any]:
    """Pairs of terms recombined, for reading: k·M·cos A cos B − k·M·sin A sin B → k·M·cos(A + B), and
    k·M·sin A cos B + k·M·cos A sin B → k·M·sin(A + B), for disjoint joint sets A, B, until none is left.

    Only exact pairs (equal and opposite or equal coefficients) are merged, so the value never changes.
    """
    terms = dict(terms)
    changed = True
    while changed:
        changed = False
        for key in sorted(terms, key=repr):
            if key not in terms:
                continue
            merged = _merge_one(key, terms)
            if merged:
                changed = True
    return terms


def _merge_one(key: tuple[Any, ...], terms: dict[tuple[Any, ...], Any]) -> bool:
    """Merge the term `key` with its partner, if it has one (see _combine_angle_sums); True if it did."""
    factors = dict(key)
    trig = sorted(atom for atom in factors if atom[0] in ("cos", "sin"))
    for first in trig:
        for second in trig:
            (kind, A), (other, B) = first, second
            if other != "cos" or set(A) & set(B) or (kind == "cos" and A >= B):
                continue  # cos A cos B (each pair once) or sin A cos B, over disjoint joint sets
            if kind == "cos":  # cos A cos B − sin A sin B = cos(A + B)
                partner_atoms, sign = [("sin", A), ("sin", B)], -1
            else:  # sin A cos B + cos A sin B = sin(A + B)
                partner_atoms, sign = [("cos", A), ("sin", B)], 1
            partner = _exchange(factors, [first, second], partner_atoms)
            if partner not in terms or terms[partner] != sign * terms[key]:
                continue
            result = _exchange(factors, [first, second], [(kind, tuple(sorted(A + B)))])
            coeff = terms.pop(key)
            del terms[partner]
            total = terms.get(result, 0) + coeff
            if total:
                terms[result] = total
            else:
                terms.pop(result, None)
            return True
    return False


def _exchange(factors: dict[Any, int], remove: list[Any], add: list[Any]) -> tuple[Any, ...]:
    """The term key with one power of each `remove` atom taken out and one of each `add` atom put in."""
    out = dict(factors)
    for atom in remove:
        out[atom] -= 1
        if not out[atom]:
            del out[atom]
    for atom in add:
        out[atom] = out.get(atom, 0) + 1
    return tuple(sorted(out.items()))


def _constants(chain: SymbolicChain) -> list[Expr]:
    """Every constant the derivation reads."""
    out: list[Expr] = list(chain.gravity) + list(chain.mass)
    for k in range(chain.dof):
        out += list(chain.axes[k]) + list(chain.com[k])
        out += list(chain.before[k]) + list(chain.after[k]) + list(chain.pseudo_inertia[k])
    return out


# ---------------------------------------------------------------------------------------------- the derivation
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


def _transform_twist(X: PolyMatrix, w: Sequence[Poly], v: Sequence[Poly], alg: TrigAlgebra) -> tuple[list[Poly], list[Poly]]:
    """X Δ X⁻¹ for X = [[R, p], [0, 1]]: ω' = R ω, v' = R v + p × ω'."""
    R = [row[:3] for row in X[:3]]
    p = [X[i][3] for i in range(3)]
    w2 = [alg.dot(R[i], w) for i in range(3)]
    Rv = [alg.dot(R[i], v) for i in range(3)]
    cross = [p[1] * w2[2] - p[2] * w2[1], p[2] * w2[0] - p[0] * w2[2], p[0] * w2[1] - p[1] * w2[0]]
    return w2, [alg.reduce(Rv[i] + cross[i]) for i in range(3)]


def _inverse(X: PolyMatrix, alg: TrigAlgebra) -> PolyMatrix:
    """[[R, p], [0, 1]]⁻¹ = [[Rᵀ, −Rᵀ p], [0, 1]] (for a constant rigid transform)."""
    Rt = [[X[j][i] for j in range(3)] for i in range(3)]
    p = [X[i][3] for i in range(3)]
    return [Rt[i] + [-alg.dot(Rt[i], p)] for i in range(3)] + [[alg.zero, alg.zero, alg.zero, alg.one]]


def _motion(kind: int, axis: Sequence[Poly], k: int, alg: TrigAlgebra) -> PolyMatrix:
    """exp(Q q_k): R = 1 + s K + (1 − c) K² about the unit axis (Rodrigues), or a shift q_k along it."""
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


class _Derivation:
    """The lecture's coefficients of one chain, as reduced polynomials (0-based indices throughout)."""

    def __init__(self, chain: SymbolicChain) -> None:
        self.chain = chain
        self.n = n = chain.dof
        self.alg = alg = TrigAlgebra(chain.kinds, _constants(chain), rounding=not chain.symbolic)
        self.before = [alg.matrix(chain.before[k]) for k in range(n)]
        self.after = [alg.matrix(chain.after[k]) for k in range(n)]
        self.J = [alg.matrix(chain.pseudo_inertia[k]) for k in range(n)]
        axes = [[alg.const(x) for x in chain.axes[k]] for k in range(n)]
        # A_k = before_k · exp(Q_k q_k) · after_k
        self.A = [alg.matmul(alg.matmul(self.before[k], _motion(chain.kinds[k], axes[k], k, alg)), self.after[k]) for k in range(n)]
        # Joint k's generator in its own link frame k: after_k⁻¹ Q_k after_k (constant), and in the frame between
        # before_k and the joint's motion, seen from frame k−1: before_k Q_k before_k⁻¹ (constant too).
        self.own = [_transform_twist(_inverse(self.after[k], alg), *_axis_twist(chain.kinds[k], axes[k], alg), alg) for k in range(n)]
        self.entry = [_transform_twist(self.before[k], *_axis_twist(chain.kinds[k], axes[k], alg), alg) for k in range(n)]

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
            gravity = [alg.dot([self.A[m][r][i] for r in range(3)], gravity) for i in range(3)]  # g in frame m: R_mᵀ g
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


def _without_residue(alg: TrigAlgebra, D: list[list[Poly]], h: list[list[list[Poly]]], C: list[Poly]) -> tuple[Any, Any, Any]:
    """D, h and C with rounding residue dropped (terms below _RESIDUE of the largest of their kind)."""
    n = len(C)
    flat = [D[i][c] for i in range(n) for c in range(n)] + [h[i][c][d] for i in range(n) for c in range(n) for d in range(n)]
    kept = iter(alg.pruned(flat, _RESIDUE))
    D = [[next(kept) for _ in range(n)] for _ in range(n)]
    h = [[[next(kept) for _ in range(n)] for _ in range(n)] for _ in range(n)]
    return D, h, alg.pruned(C, _RESIDUE)


def derive_chain(chain: SymbolicChain) -> ClosedForm:
    """The closed form of a SymbolicChain: coefficients derived, turned into Expr, torques grouped."""
    derivation = _Derivation(chain)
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


# ---------------------------------------------------------------------------------------------- output
def render(form: ClosedForm, fmt: str = "text", *, coefficients: bool = False) -> str:
    """The closed form as text, LaTeX, a Python module or a C file (`coefficients` adds D, h, C to text/LaTeX)."""
    if fmt not in FORMATS:
        raise ModelError(f"unknown format {fmt!r}: use one of {', '.join(FORMATS)}")
    if coefficients and fmt in ("python", "c"):
        raise ModelError("the coefficient listing is for text and latex output; python and c emit the torques function")
    if fmt == "text":
        return to_text(form, coefficients=coefficients)
    if fmt == "latex":
        return to_latex(form, coefficients=coefficients)
    if fmt == "python":
        return to_python(form)
    return to_c(form)


def _title(form: ClosedForm) -> str:
    """One line saying what was derived, safe inside a C comment and a Python docstring (a name may hold anything)."""
    mode = "symbolic parameters" if form.symbolic else "numeric parameters"
    text = f"{form.name} ({form.source}): {form.dof} joints, {mode}{', slender links (r = 0)' if form.slender else ''}"
    for unsafe, safe in (("*/", "* /"), ('"""', "'''"), ("\\", "/")):
        text = text.replace(unsafe, safe)
    return " ".join(text.split())


def _text(e: Expr) -> str:
    return sympy.sstr(e, full_prec=False)


def to_text(form: ClosedForm, *, coefficients: bool = False) -> str:
    """Per τ_i: the coefficient of each q̈_c, of each q̇_c q̇_d product, and the gravity part; then D, h, C if asked."""
    lines = [f"# {_title(form)}", "# tau_i = sum_c D_ic*qdd_c + sum_{c<=d} (h_icd + h_idc)*qd_c*qd_d + C_i  (h_icc once)", ""]
    for i in range(form.dof):
        lines.append(f"tau{i + 1}:")
        terms = form.terms(i)
        for factor, coefficient in terms:
            label = "gravity" if factor == 1 else _text(factor)
            lines.append(f"  {label:<10} {_text(coefficient)}")
        if not terms:
            lines.append("  0")
        lines.append("")
    if coefficients:
        lines += _coefficient_lines(form, _text, "{}_{} = {}")
    return "\n".join(lines).rstrip() + "\n"


def _coefficient_lines(form: ClosedForm, show: Callable[[Expr], str], pattern: str) -> list[str]:
    """D_ic (c ≥ i), h_icd (c ≤ d) and C_i, zeros included, one per line."""
    n = form.dof
    lines = []
    for i in range(n):
        for c in range(i, n):
            lines.append(pattern.format("D", f"{i + 1}{c + 1}" if n < 10 else f"{i + 1},{c + 1}", show(form.D[i, c])))
    for i in range(n):
        for c in range(n):
            for d in range(c, n):
                index = f"{i + 1}{c + 1}{d + 1}" if n < 10 else f"{i + 1},{c + 1},{d + 1}"
                lines.append(pattern.format("h", index, show(form.h[i, c, d])))
    for i in range(n):
        lines.append(pattern.format("C", f"{i + 1}", show(form.C[i])))
    note = "(D_ci = D_ic, h_idc = h_icd)"
    return [f"# coefficients {note}" if pattern.startswith("{}_{}") else f"% coefficients {note}", *lines]


def _latex_names(form: ClosedForm) -> dict[sympy.Symbol, str]:
    names: dict[sympy.Symbol, str] = {}
    for k in range(form.dof):
        names[form.q[k]] = f"q_{{{k + 1}}}"
        names[form.qd[k]] = f"\\dot{{q}}_{{{k + 1}}}"
        names[form.qdd[k]] = f"\\ddot{{q}}_{{{k + 1}}}"
    return names


def to_latex(form: ClosedForm, *, coefficients: bool = False) -> str:
    """An align environment: τ_i = (D_i1) q̈_1 + … + (coefficient) q̇_c q̇_d + … + C_i, one term a line."""
    names = _latex_names(form)

    def tex(e: Expr) -> str:
        return sympy.latex(e, symbol_names=names, full_prec=False)

    lines = [f"% {_title(form)}", "\\begin{align}"]
    for i in range(form.dof):
        terms = form.terms(i)
        head = f"\\tau_{{{i + 1}}} &= "
        if not terms:
            lines.append(head + "0 \\\\")
        for index, (factor, coefficient) in enumerate(terms):
            body = tex(coefficient) if factor == 1 else f"\\left({tex(coefficient)}\\right) {tex(factor)}"
            lines.append((head if index == 0 else "&\\quad + ") + body + (" \\\\" if index < len(terms) - 1 else " \\\\[1ex]"))
    lines.append("\\end{align}")
    if coefficients:
        lines += ["\\begin{align}"]
        lines += [line for line in _coefficient_lines(form, tex, "{}_{{{}}} &= {} \\\\")]
        lines.append("\\end{align}")
    return "\n".join(lines) + "\n"


# Names the generated code uses itself, or that the languages reserve: a parameter may not be called so.
_CODE_NAMES = frozenset(
    "q qd qdd tau inertia coriolis gravity params math i torques torques_default_params sin cos pow sqrt "
    "auto break case char const continue default do double else enum extern float for goto if inline int long "
    "register restrict return short signed sizeof static struct switch typedef union unsigned void volatile while".split()
)


def _code_blocks(form: ClosedForm) -> tuple[list[str], list[tuple[sympy.Symbol, Expr]], list[Expr]]:
    """The parameters the code needs, and sympy.cse over the 3n outputs (inertia, Coriolis, gravity terms)."""
    import keyword

    outputs = list(form.inertia) + list(form.coriolis) + list(form.gravity)
    free = set().union(*(e.free_symbols for e in outputs))
    used = [name for name in form.values if form.symbols[name] in free]  # a slender form has no r, say
    clashes = [name for name in used if name in _CODE_NAMES or keyword.iskeyword(name)]
    if clashes:
        raise ModelError(f"parameter name {clashes[0]!r} cannot be used in generated code; rename it in the file", source=form.source)
    temporaries = sympy.numbered_symbols("x", exclude=free | set(form.symbols.values()))
    replacements, reduced = sympy.cse(outputs, symbols=temporaries, order="none")
    return used, replacements, reduced


def _unpack(names: Sequence[sympy.Symbol], source: str) -> str:
    """`q1, q2 = q` (a trailing comma for a single joint)."""
    return f"{', '.join(s.name for s in names)}{',' if len(names) == 1 else ''} = {source}"


def to_python(form: ClosedForm) -> str:
    """A self-contained module with `torques(q, qd, qdd)` → (tau, inertia, coriolis, gravity), lists of floats.

    With symbolic parameters they are keyword arguments whose defaults are the file's values.
    """
    from sympy.printing.pycode import PythonCodePrinter

    printer = PythonCodePrinter({"fully_qualified_modules": True, "standard": "python3"})
    n = form.dof
    used, replacements, reduced = _code_blocks(form)
    params = "".join(f", {name}={float(form.values[name])!r}" for name in used)
    star = ", *" if used else ""
    lines = [
        '"""Closed-form Lagrange–Euler torques, generated by `robot-dynamics derive`; do not edit.',
        "",
        f"{_title(form)}.",
        "tau = inertia + coriolis + gravity, with inertia = D(q) qdd, coriolis = h(q, qd), gravity = C(q).",
        '"""',
        "",
        "import math",
        "",
        "",
        f"def torques(q, qd, qdd{star}{params}):",
        f'    """(tau, inertia, coriolis, gravity), each a list of {n} floats, for joint positions, velocities, accelerations."""',
        f"    {_unpack(form.q, 'q')}",
        f"    {_unpack(form.qd, 'qd')}",
        f"    {_unpack(form.qdd, 'qdd')}",
    ]
    for symbol, value in replacements:
        lines.append(f"    {symbol} = {printer.doprint(value)}")
    for index, label in enumerate(("inertia", "coriolis", "gravity")):
        items = ", ".join(printer.doprint(e) for e in reduced[index * n : (index + 1) * n])
        lines.append(f"    {label} = [{items}]")
    lines.append(f"    tau = [inertia[i] + coriolis[i] + gravity[i] for i in range({n})]")
    lines.append("    return tau, inertia, coriolis, gravity")
    return "\n".join(lines) + "\n"


def to_c(form: ClosedForm) -> str:
    """A self-contained C99 file: void torques(q, qd, qdd, [params,] tau, inertia, coriolis, gravity).

    With symbolic parameters, `params` holds them in the order the header comment lists, and the array
    torques_default_params holds the file's values.
    """
    from sympy.printing.c import C99CodePrinter

    printer = C99CodePrinter()
    n = form.dof
    used, replacements, reduced = _code_blocks(form)
    params = "const double *params, " if used else ""
    lines = [
        "/* Closed-form Lagrange–Euler torques, generated by `robot-dynamics derive`; do not edit.",
        f" * {_title(form)}.",
        " * tau = inertia + coriolis + gravity, with inertia = D(q) qdd, coriolis = h(q, qd), gravity = C(q).",
        f" * Every array has {n} elements, in the model's joint order."
        + (f" params: {', '.join(used)} (torques_default_params: the file's values)." if used else ""),
        " */",
        "#include <math.h>",
        "",
    ]
    if used:
        values = ", ".join(repr(float(form.values[name])) for name in used)
        lines += [f"const double torques_default_params[{len(used)}] = {{{values}}};", ""]
    lines += [
        f"void torques(const double *q, const double *qd, const double *qdd, {params}"
        "double *tau, double *inertia, double *coriolis, double *gravity)",
        "{",
    ]
    needed = set().union(*(e.free_symbols for e in reduced), *(v.free_symbols for _, v in replacements))
    for k in range(n):  # only what is used, so that -Wall stays quiet (D and C of an arm never contain q1)
        for symbol, array in ((form.q[k], "q"), (form.qd[k], "qd"), (form.qdd[k], "qdd")):
            if symbol in needed:
                lines.append(f"    const double {symbol} = {array}[{k}];")
    for index, name in enumerate(used):
        lines.append(f"    const double {name} = params[{index}];")
    for symbol, value in replacements:
        lines.append(f"    const double {symbol} = {printer.doprint(value)};")
    for index, label in enumerate(("inertia", "coriolis", "gravity")):
        for k in range(n):
            lines.append(f"    {label}[{k}] = {printer.doprint(reduced[index * n + k])};")
    lines.append(f"    for (int i = 0; i < {n}; ++i) tau[i] = inertia[i] + coriolis[i] + gravity[i];")
    lines.append("}")
    return "\n".join(lines) + "\n"


__all__ = [
    "ClosedForm",
    "SymbolicChain",
    "derive",
    "derive_chain",
    "dh_chain",
    "joint_frames",
    "numeric_chain",
    "render",
    "symbolic_chain",
    "to_c",
    "to_latex",
    "to_python",
    "to_text",
]
