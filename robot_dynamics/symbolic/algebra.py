"""The trig algebra of the closed forms: polynomials in c_k = cos q_k, s_k = sin q_k, q_k and the parameters.

The derivation multiplies matrices whose entries are such polynomials, with exact rational coefficients (sympy's
sparse `PolyRing`, far faster than `Expr`), reduced after every product modulo s_k² + c_k² − 1 (no s_k above the
first power). That normal form is unique, so terms that cancel do cancel, and a coefficient that is zero comes out
as 0 (the lecture's h_212 = h_221 = h_222 = 0). On the way back to `Expr`, products of cosines and sines of disjoint
joints are recombined into cos/sin of angle sums (c1 c2 − s1 s2 → cos(q1 + q2)), as the lecture writes c12.

bench/derive.py compares both steps with sympy's own (`PolyElement.rem`, `sympy.reduced`, `fu.TR10i`, `trigsimp`): the
same results, in more time.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from operator import itemgetter
from typing import Any

import sympy
from sympy.polys.domains import QQ
from sympy.polys.orderings import lex
from sympy.polys.rings import PolyElement, PolyRing

from robot_dynamics.spatial import REVOLUTE

Expr = sympy.Expr
Poly = PolyElement
PolyMatrix = list[list[PolyElement]]

# Coefficients of numeric models above this many bits (numerator + denominator) are rounded to doubles.
_EXACT_BITS = 256


class TrigAlgebra:
    """Polynomials in c_k, s_k (revolute joints), q_k (prismatic), parameters and opaque constants, over QQ.

    Kept reduced modulo s_k² + c_k² − 1: every s_k to a power ≤ 1. Under the ring's lex order, with each s_k
    ahead of its c_k, {s_k² + c_k² − 1} is a Gröbner basis (the leading terms s_k² are coprime), so the reduced
    form is unique and zero is recognised exactly. It is the remainder sympy's `rem` gives, found by rewriting each
    term once instead of a division that looks for the leading term again after every step (bench/derive.py).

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
                self._trig[k] = (len(gens) + 1, len(gens))
                gens += [sympy.Dummy(f"s{k + 1}"), sympy.Dummy(f"c{k + 1}")]
                self._meaning += [sympy.sin(self.q[k]), sympy.cos(self.q[k])]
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
        self.pairs = [(s, c) for c, s in self._trig.values()]  # generator indices (s_k, c_k) of each revolute joint
        s_index = [s for s, _ in self.pairs]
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

    def to_expr(self, p: Poly, as_float: bool = False, *, combine: bool = True) -> Expr:
        """p as a sympy Expr in cos/sin of q_k (angle sums recombined unless not `combine`), q_k and the parameters;
        floats if asked."""
        terms = self._extended_terms(p)
        if combine:
            terms = _combine_angle_sums(terms)
        out = []
        for factors, coeff in terms.items():
            number = sympy.Rational(int(coeff.numerator), int(coeff.denominator))
            if as_float:
                number = sympy.Float(number, 15)
            out.append(sympy.Mul(number, *(self._atom(atom) ** e for atom, e in factors)))
        return sympy.Add(*out)

    def from_expr(self, expr: Expr) -> Poly:
        """The way back from to_expr (exact coefficients): cos/sin of q_k and of their sums or multiples, q_k and
        the constants, as a reduced ring element; any other form of the same value gives the same element."""
        q = set(self.q)

        def compound(e: Expr) -> bool:  # cos/sin of a sum or multiple of joint angles
            return isinstance(e, (sympy.cos, sympy.sin)) and e.args[0] not in q and e.args[0].free_symbols <= q

        e = sympy.sympify(expr)
        while e.find(compound):  # expand_trig stops at cos(2 (q2 + q3)) → 2 cos²(q2 + q3) − 1: go on
            e = e.replace(compound, sympy.expand_trig)
        e = e.xreplace(dict(zip(self._meaning, self.ring.symbols)))
        return self.reduce(self.ring.from_expr(sympy.expand(e)))

    def _extended_terms(self, p: Poly) -> dict[tuple[Any, ...], Any]:
        """p's terms keyed by ((atom, exponent), …): atoms ("cos"/"sin", joints) for c_k/s_k, ("gen", g) else."""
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
            terms = self.expand_squares(terms)
        if self.rounding:
            out = {}
            for m, k in terms.items():
                if k:
                    small = k.numerator.bit_length() + k.denominator.bit_length() <= _EXACT_BITS
                    out[m] = k if small else QQ(*float(k).as_integer_ratio())
            return self.ring.dtype(out)
        return self.ring.dtype({m: k for m, k in terms.items() if k})

    def expand_squares(self, terms: dict[tuple[int, ...], Any]) -> dict[tuple[int, ...], Any]:
        """The terms with every s_k² replaced by 1 − c_k² (see reduce); called only if some s_k² is there.

        bench/derive.py replaces this step with sympy's polynomial reduction to compare the two."""
        high, pairs = self._high, self.pairs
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
