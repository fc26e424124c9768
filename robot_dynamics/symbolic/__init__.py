"""Closed forms of the Lagrange–Euler torques: the lecture's D_ic, h_icd and C_i as sympy expressions, and code.

    >>> from robot_dynamics.symbolic import derive
    >>> form = derive("config/two_link_arm.yaml", symbolic=True)
    >>> form.D[0, 1]          # D_12, 0-based indices
    L1*L2*m2*cos(q2)/2 + L2**2*m2/3 + m2*r**2/4

- chains.py: what is derived from, a model's chain as exact sympy values (a DH file with its parameters as symbols,
  or the numbers of a loaded model);
- algebra.py: the trig algebra, polynomials in cos q_k, sin q_k reduced modulo sin² + cos² − 1;
- derivation.py: D, h and C of the chain, and the ClosedForm (τ grouped as the lecture groups it);
- renderers.py: text, LaTeX, Python and C;
- cli.py: `robot-dynamics derive`.

The closed form covers D(q) q̈ + h(q, q̇) + C(q), the Lagrange–Euler terms; friction and an external wrench, which a
RobotModel may also carry, are not part of it.

This module imports no sympy itself (the names below are loaded on first use), so that the command line, which
imports cli.py, builds its parser without sympy, an optional dependency.
"""

from __future__ import annotations

from robot_dynamics.lazy import lazy_names

FORMATS = ("text", "latex", "python", "c")

_HOMES = {
    "ClosedForm": "derivation",
    "Derivation": "derivation",
    "derive": "derivation",
    "derive_chain": "derivation",
    "SymbolicChain": "chains",
    "dh_chain": "chains",
    "numeric_chain": "chains",
    "symbolic_chain": "chains",
    "TrigAlgebra": "algebra",
    "render": "renderers",
    "to_c": "renderers",
    "to_latex": "renderers",
    "to_python": "renderers",
    "to_text": "renderers",
}


__getattr__, __dir__ = lazy_names(__name__, _HOMES)


__all__ = ["FORMATS", *sorted(_HOMES)]
