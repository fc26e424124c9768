"""The closed form as text, LaTeX, a self-contained Python module or a C99 file (`robot-dynamics derive --format`)."""

from __future__ import annotations

import keyword
from collections.abc import Callable, Sequence

import sympy

from robot_dynamics.errors import ModelError
from robot_dynamics.symbolic import FORMATS
from robot_dynamics.symbolic.derivation import ClosedForm

Expr = sympy.Expr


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
    rule = "# tau_i = sum_c D_ic*qdd_c + sum_{c<=d} (h_icd + h_idc)*qd_c*qd_d + C_i  (h_icc once)"
    lines = [f"# {_title(form)}", rule, ""]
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
            end = " \\\\" if index < len(terms) - 1 else " \\\\[1ex]"
            lines.append((head if index == 0 else "&\\quad + ") + body + end)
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
    "register restrict return short signed sizeof static struct switch typedef union unsigned void volatile "
    "while".split()
)


def _code_blocks(form: ClosedForm) -> tuple[list[str], list[tuple[sympy.Symbol, Expr]], list[Expr]]:
    """The parameters the code needs, and sympy.cse over the 3n outputs (inertia, Coriolis, gravity terms)."""
    outputs = list(form.inertia) + list(form.coriolis) + list(form.gravity)
    free = set().union(*(e.free_symbols for e in outputs))
    used = [name for name in form.values if form.symbols[name] in free]  # a slender form has no r, say
    clashes = [name for name in used if name in _CODE_NAMES or keyword.iskeyword(name)]
    if clashes:
        raise ModelError(
            f"parameter name {clashes[0]!r} cannot be used in generated code; rename it in the file", source=form.source
        )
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
        f'    """(tau, inertia, coriolis, gravity), each a list of {n} floats, '
        'for joint positions, velocities, accelerations."""',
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
