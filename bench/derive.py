"""Time of `robot_dynamics.symbolic.derive` and its code generation; its trig algebra against sympy's own.

    python bench/derive.py            # two-link, Puma 560 (numeric and symbolic), a generic 4-joint chain
    python bench/derive.py --large    # also the Franka Panda URDF (7 joints; minutes) and a generic 5R chain
    python bench/derive.py --budget 10    # seconds for each of TR10i and trigsimp per chain (default 30)

First table, each row: best of --repeat runs, each from an empty sympy cache (the machine is shared and noisy; the
best run is the least disturbed) of derive(), render(python) and render(c) (both with sympy.cse), the number of
terms in D, h and C, and whether the generated Python agrees with the numeric core (explicit method) on random
states to 1e-10. Derivation time is a documented figure, not a test: the tests never assert on time.

Second table: the two steps of the hand-written trig algebra (robot_dynamics/symbolic/algebra.py) against sympy's
functions for the same job, on the same chains, as a time ratio to the hand-written step (best of --repeat runs):

- reducing modulo s_k² + c_k² − 1: the whole derivation of D, h, C with the algebra's reduction after every product
  replaced by sympy's `PolyElement.rem` (the division algorithm behind `sympy.reduced`, in the same ring and order,
  called only when a product has an s_k², as the hand-written step is); that step alone, on the same products
  (recorded from a hand-written run); and no reduction during the products but `sympy.reduced` on each coefficient
  at the end (skipped for the 5R chain of --large, to keep that run within minutes). Result: equal when every
  coefficient is the same polynomial (the normal form is unique); a numeric chain reduced at the end rounds its
  256-bit coefficients at other points, so there the largest difference relative to the largest coefficient is
  shown instead.
- recombining angle sums for reading (c1 c2 − s1 s2 → cos(q1 + q2)): the algebra's to_expr against to_expr without
  recombination followed by `sympy.simplify.fu.TR10i` or `sympy.trigsimp`, coefficients smallest first until
  --budget seconds are used (a call still running then is cut off; the ratio is over the coefficients done, and a
  lower bound, `>`, if not even the first was). Result: equal when the expressions have the same value (mapped back
  into the ring), and how many have the very same form.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from machine import PANDA_URDF, describe, robots_dir  # bench/machine.py: python puts the script's folder on sys.path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "test"))

import sympy  # noqa: E402
from sympy.core.cache import clear_cache  # noqa: E402
from sympy.polys.rings import PolyElement  # noqa: E402
from sympy.simplify.fu import TR10i  # noqa: E402

from robot_dynamics import load_model  # noqa: E402
from robot_dynamics.symbolic import ClosedForm, derive, render  # noqa: E402
from robot_dynamics.symbolic.algebra import TrigAlgebra  # noqa: E402
from robot_dynamics.symbolic.chains import SymbolicChain, symbolic_chain  # noqa: E402
from robot_dynamics.symbolic.derivation import Derivation  # noqa: E402


def best(repeat: int, work: Callable[[], Any]) -> tuple[float, Any]:
    """(the shortest wall time of `repeat` runs, the last result)."""
    times, result = [], None
    for _ in range(repeat):
        clear_cache()  # sympy caches expressions process-wide: without this, runs after the first are not honest
        start = time.perf_counter()
        result = work()
        times.append(time.perf_counter() - start)
    return min(times), result


def term_count(form: ClosedForm) -> int:
    """Terms in the distinct D_ic (c ≥ i), h_icd (c ≤ d) and C_i."""
    n = form.dof
    exprs = [form.D[i, c] for i in range(n) for c in range(i, n)]
    exprs += [form.h[i, c, d] for i in range(n) for c in range(n) for d in range(c, n)]
    exprs += list(form.C)
    return sum(len(sympy.Add.make_args(e)) for e in exprs if e != 0)


def agrees(model: Any, form: ClosedForm, states: int = 10) -> float:
    """The largest |τ_generated − τ_core| / max(1, |τ_core|) over random states."""
    namespace: dict[str, Any] = {}
    exec(render(form, "python"), namespace)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(states):
        q, qd, qdd = rng.uniform(-2, 2, (3, model.dof))
        core = model.inverse_dynamics(q, qd, qdd, method="explicit")
        tau = np.array(namespace["torques"](q, qd, qdd)[0])
        worst = max(worst, float(np.max(np.abs(tau - core.total)) / max(1.0, float(np.max(np.abs(core.total))))))
    return worst


def panda_path() -> Path | None:
    """The Panda URDF of example-robot-data, if that package is installed (bench/machine.py finds it)."""
    found = robots_dir()
    return None if found is None else found / PANDA_URDF


TWO_LINK, PUMA = ROOT / "config" / "two_link_arm.yaml", ROOT / "config" / "puma560.yaml"


def generic_4r() -> Any:
    from chains import random_model

    return random_model(np.random.default_rng(5), 4, prismatic_share=0.0)


def cases(large: bool) -> list[tuple[str, Callable[[], Any], Any]]:
    """(label, what to derive, the model to check against)."""
    generic = generic_4r()
    out = [
        ("two-link, symbolic", lambda: derive(TWO_LINK, symbolic=True), load_model(TWO_LINK)),
        ("two-link, numeric", lambda: derive(TWO_LINK), load_model(TWO_LINK)),
        ("Puma 560 (6R), numeric", lambda: derive(PUMA), load_model(PUMA)),
        ("Puma 560 (6R), symbolic", lambda: derive(PUMA, symbolic=True), load_model(PUMA)),
        ("generic 4R (random frames, axes, full inertias)", lambda: derive(generic), generic),
    ]
    path = panda_path()
    if large and path is not None:
        panda = load_model(path, tip_link="panda_link8")
        out.append(("Franka Panda URDF (7R) to panda_link8", lambda: derive(panda), panda))
    elif large:
        print("(example-robot-data not installed: no Panda row)")
    return out


# ---------------------------------------------------------------------------------------------- sympy's algebra
class RemAlgebra(TrigAlgebra):
    """The trig algebra with its reduction step done by sympy: PolyElement.rem by {s_k² + c_k² − 1}.

    The ring's lex order has each s_k ahead of its c_k, so s_k² leads and the remainder is the algebra's normal form.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        g = self.ring.gens
        self.basis = [g[s] ** 2 + g[c] ** 2 - 1 for s, c in self.pairs]

    def expand_squares(self, terms: dict[tuple[int, ...], Any]) -> dict[tuple[int, ...], Any]:
        return dict(self.ring.dtype({m: k for m, k in terms.items() if k}).rem(self.basis))


class RecordingAlgebra(TrigAlgebra):
    """The trig algebra, keeping every product it reduces, to time the reduction step alone."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.products: list[dict[tuple[int, ...], Any]] = []

    def expand_squares(self, terms: dict[tuple[int, ...], Any]) -> dict[tuple[int, ...], Any]:
        self.products.append(dict(terms))
        return super().expand_squares(terms)


class UnreducedAlgebra(TrigAlgebra):
    """The trig algebra without reduction: products keep every s_k², for sympy.reduced at the end."""

    def expand_squares(self, terms: dict[tuple[int, ...], Any]) -> dict[tuple[int, ...], Any]:
        return terms


def distinct(D: list[list[Any]], h: list[list[list[Any]]], C: list[Any]) -> list[Any]:
    """D_ic (c ≥ i), h_icd (c ≤ d) and C_i, in that order."""
    n = len(C)
    return (
        [D[i][c] for i in range(n) for c in range(i, n)]
        + [h[i][c][d] for i in range(n) for c in range(n) for d in range(c, n)]
        + list(C)
    )


def reduced_at_the_end(chain: SymbolicChain) -> list[PolyElement]:
    """The coefficients derived without reduction, each then reduced with sympy.reduced (as Expr, sympy's API)."""
    derivation = Derivation(chain, UnreducedAlgebra)
    alg = derivation.alg
    raw = distinct(*derivation.coefficients())
    gens = alg.ring.symbols  # in the ring's order: each s_k ahead of its c_k, so that s_k² leads
    basis = [gens[s] ** 2 + gens[c] ** 2 - 1 for s, c in alg.pairs]
    if not basis:
        return raw
    return [alg.ring.from_expr(sympy.reduced(p.as_expr(), basis, *gens, order="lex")[1]) for p in raw]


def difference(ours: list[PolyElement], theirs: list[PolyElement]) -> str:
    """'equal' if every polynomial is the same, else the largest coefficient difference relative to the largest."""
    if all(dict(a) == dict(b) for a, b in zip(ours, theirs)):
        return "equal"
    scale = max(abs(float(k)) for p in ours for k in p.values())
    worst = max(float(abs(a.get(m, 0) - b.get(m, 0))) for a, b in zip(ours, theirs) for m in {*a, *b})
    return f"differs by {worst / scale:.0e} of the largest coefficient"


class OverBudget(BaseException):
    """Raised by the timer inside sympy; a BaseException, so that no `except Exception` in sympy swallows it."""


def within_budget(budget: float, items: list[Any], work: Callable[[Any], Any]) -> tuple[list[Any], float]:
    """work(item) for items in order until `budget` seconds are used: (the results, the time they took).

    A call still running when the budget ends is cut off and not counted; if it is the first, the time is the budget.
    """

    def stop(*_: Any) -> None:
        raise OverBudget

    previous = signal.signal(signal.SIGALRM, stop)
    results: list[Any] = []
    start = time.perf_counter()
    done = 0.0
    try:
        for item in items:
            left = budget - (time.perf_counter() - start)
            if left <= 0:
                break
            signal.setitimer(signal.ITIMER_REAL, left)
            try:
                results.append(work(item))
                done = time.perf_counter() - start
            except OverBudget:
                break
            finally:
                signal.setitimer(signal.ITIMER_REAL, 0)
    finally:
        signal.signal(signal.SIGALRM, previous)
    return results, done if results else budget


Row = tuple[str, float, str, str]  # method, time, ratio to the hand-written step, result


def reduction_rows(
    chain: SymbolicChain, repeat: int, at_the_end: bool = True
) -> tuple[list[Row], TrigAlgebra, list[PolyElement]]:
    """The rows for reducing modulo s_k² + c_k² − 1, the algebra of the hand-written derivation and its result."""

    def by_hand() -> tuple[TrigAlgebra, list[PolyElement]]:
        derivation = Derivation(chain)
        return derivation.alg, distinct(*derivation.coefficients())

    t_hand, (alg, hand) = best(repeat, by_hand)
    t_rem, rem = best(repeat, lambda: distinct(*Derivation(chain, RemAlgebra).coefficients()))
    recording = Derivation(chain, RecordingAlgebra)
    recording.coefficients()
    recorded = recording.alg
    products = recorded.products  # type: ignore[attr-defined]
    g = recorded.ring.gens
    basis = [g[s] ** 2 + g[c] ** 2 - 1 for s, c in recorded.pairs]
    elements = [recorded.ring.dtype({m: k for m, k in t.items() if k}) for t in products]  # built untimed
    t_ours, _ = best(repeat, lambda: [TrigAlgebra.expand_squares(recorded, t) for t in products])
    t_theirs, _ = best(repeat, lambda: [p.rem(basis) for p in elements])
    step = f"{t_theirs / t_ours:.1f}" if t_ours > 0 else "-"
    rows = [
        ("reduce mod s²+c²−1: hand-written, each product", t_hand, "1", ""),
        ("PolyElement.rem, each product", t_rem, f"{t_rem / t_hand:.1f}", difference(hand, rem)),
        ("  the step alone: hand-written", t_ours, "1", f"the same {len(products)} products with an s_k²"),
        ("  the step alone: PolyElement.rem", t_theirs, step, ""),
    ]
    if at_the_end:
        t_end, end = best(repeat, lambda: reduced_at_the_end(chain))
        rows.append(("no reduction, sympy.reduced at the end", t_end, f"{t_end / t_hand:.1f}", difference(hand, end)))
    return rows, alg, hand


def recombination_rows(alg: TrigAlgebra, coefficients: list[PolyElement], repeat: int, budget: float) -> list[Row]:
    """The rows for recombining angle sums: to_expr against TR10i and trigsimp on the same coefficients."""
    polys = sorted((p for p in coefficients if p), key=len)  # smallest first, so that a budget covers the most
    n = len(polys)
    t_ours, ours = best(repeat, lambda: [alg.to_expr(p) for p in polys])
    rows = [("angle sums: hand-written (to_expr)", t_ours, "1", f"{n} coefficients")]
    for name, simplify in (("fu.TR10i", TR10i), ("trigsimp", sympy.trigsimp)):
        clear_cache()
        theirs, t_theirs = within_budget(budget, polys, lambda p: simplify(alg.to_expr(p, combine=False)))  # noqa: B023 - called in this iteration
        k = len(theirs)
        # ours on the same ones; the lambda is called in this iteration
        t_same, _ = best(repeat, lambda: [alg.to_expr(p) for p in polys[: max(k, 1)]])  # noqa: B023
        if k == 0:
            rows.append((name, t_theirs, f">{t_theirs / t_same:.0f}", f"not one coefficient in {budget:g} s"))
            continue
        equal = all(dict(alg.from_expr(e)) == dict(p) for e, p in zip(theirs, polys))
        same = sum(a == b for a, b in zip(theirs, ours))
        done = f" (the {k} smallest of {n} in {budget:g} s)" if k < n else ""
        result = f"{'equal' if equal else 'NOT EQUAL'}, same form {same}/{k}{done}"
        rows.append((name, t_theirs, f"{t_theirs / t_same:.0f}", result))
    return rows


def compare_with_sympy(repeat: int, budget: float, large: bool) -> None:
    print()
    print("the trig algebra against sympy's own (time ÷ the hand-written step's; result against the hand-written):")
    print(f"{'model':<24} {'method':<48} {'time':>8} {'ratio':>6}  result")
    chains = [
        ("two-link, symbolic", symbolic_chain(TWO_LINK, symbolic=True)),
        ("Puma 560, numeric", symbolic_chain(PUMA)),
        ("Puma 560, symbolic", symbolic_chain(PUMA, symbolic=True)),
        ("generic 4R", symbolic_chain(generic_4r())),
    ]
    if large:
        from chains import random_model

        chains.append(("generic 5R", symbolic_chain(random_model(np.random.default_rng(5), 5, prismatic_share=0.0))))
    for label, chain in chains:
        big = label == "generic 5R"
        reduction, alg, coefficients = reduction_rows(chain, 1 if big else repeat, at_the_end=not big)
        for method, t, ratio, result in reduction + recombination_rows(alg, coefficients, repeat, budget):
            print(f"{label:<24} {method:<48} {t:7.3f}s {ratio:>6}  {result}", flush=True)
            label = ""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per row; the best is reported (default 3)")
    parser.add_argument("--large", action="store_true", help="add the Panda URDF row (takes minutes)")
    parser.add_argument("--budget", type=float, default=30.0, help="seconds for TR10i and for trigsimp per chain")
    args = parser.parse_args()
    print(f"machine: {describe()}, sympy {sympy.__version__}")
    print(f"{'model':<48} {'derive':>9} {'python':>9} {'c':>9} {'terms':>7} {'agreement':>10}")
    for label, work, model in cases(args.large):
        repeat = 1 if "Panda" in label else args.repeat
        t_derive, form = best(repeat, work)
        t_python, _ = best(repeat, lambda: render(form, "python"))  # noqa: B023 - called in this iteration
        t_c, _ = best(repeat, lambda: render(form, "c"))  # noqa: B023 - called in this iteration
        times = f"{t_derive:8.2f}s {t_python:8.2f}s {t_c:8.2f}s"
        print(f"{label:<48} {times} {term_count(form):7d} {agrees(model, form):10.1e}", flush=True)
    compare_with_sympy(args.repeat, args.budget, args.large)
    return 0


if __name__ == "__main__":
    sys.exit(main())
