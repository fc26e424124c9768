"""The arithmetic of DH files: numbers and expressions of named parameters, evaluated safely and in bounded time.

`evaluate` reads a number or a string such as `-L1/2` or `sqrt(m1*g)` (+ − * / **, parentheses, pi, sqrt, sin,
cos) over the parameters, generic in the number type: floats for the numeric core, sympy for the symbolic tools.
Whatever the text, the answer is a value or a one-line ModelError naming the field — never a traceback and never a
hang: results must be finite real numbers (no NaN, Inf, overflow, math domain error or complex value), and a power
whose result could not be a float (`10**10**10`) is refused before it is computed, so Python's exact integers
(the symbolic tools keep integer literals exact) never grow without bound; nor may a symbolic base be raised to an
exponent beyond ±MAX_SYMBOLIC_EXPONENT.
"""

from __future__ import annotations

import ast
import math
import numbers
import operator
from collections.abc import Callable, Mapping
from typing import Any

from robot_dynamics.errors import ModelError
from robot_dynamics.sources.checks import short_name, shown

Expr = Any  # a number, or a string expression of the parameters, as written in the file

FLOAT_MATH: Mapping[str, Any] = {"pi": math.pi, "sqrt": math.sqrt, "sin": math.sin, "cos": math.cos}
MAX_EXPRESSION = 2000  # characters: far beyond any hand-written expression, and the parser's work stays small
_FLOAT_DIGITS = 308  # a power beyond 10**308 cannot be a float
MAX_SYMBOLIC_EXPONENT = 64  # a robot's closed forms need squares; sympy would expand (a + b)**n into n + 1 terms
_ALLOWED = "allowed: numbers, parameters, + - * / **, pi, sqrt, sin, cos"

_BINARY: dict[type, Callable[[Any, Any], Any]] = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Pow: operator.pow,
}
_UNARY: dict[type, Callable[[Any], Any]] = {ast.USub: operator.neg, ast.UAdd: operator.pos}


def evaluate(expr: Expr, names: Mapping[str, Any], where: str, functions: Mapping[str, Any] = FLOAT_MATH) -> Any:
    """The value of a number or an arithmetic expression string, with `names` (and pi, sqrt, sin, cos) in scope."""
    if isinstance(expr, bool) or expr is None:
        raise ModelError(f"{where}: expected a number or an expression, got {shown(expr)}")
    if isinstance(expr, (int, float)):
        return _checked(_number(expr, functions, where), where, expr)
    if not isinstance(expr, str):
        raise ModelError(f"{where}: expected a number or an expression, got {type(expr).__name__} {shown(expr)}")
    if len(expr) > MAX_EXPRESSION:
        raise ModelError(f"{where}: expression of {len(expr)} characters (at most {MAX_EXPRESSION})")
    try:
        tree = ast.parse(expr.strip(), mode="eval")
    except (SyntaxError, ValueError):
        raise ModelError(f"{where}: cannot read {shown(expr)} as a number or an arithmetic expression") from None
    except (RecursionError, MemoryError):
        raise ModelError(f"{where}: {shown(expr)} is nested too deeply to read") from None
    try:
        return _eval_node(tree.body, names, functions, where, expr)
    except (RecursionError, MemoryError):
        raise ModelError(f"{where}: {shown(expr)} is nested too deeply to evaluate") from None


def _number(value: int | float, functions: Mapping[str, Any], where: str) -> Any:
    """A literal: a float for the numeric core, as written (exact) for the symbolic tools."""
    if functions is not FLOAT_MATH:
        return value
    try:
        return float(value)
    except OverflowError:
        raise ModelError(f"{where}: {shown(value)} is too large for a floating-point number") from None


def _checked(value: Any, where: str, text: Any) -> Any:
    """Plain numbers must be finite and real; symbolic values (sympy) are left to the symbolic tools."""
    if isinstance(value, complex):
        raise ModelError(f"{where}: {shown(text)} has a complex value ({value:.6g}); only real numbers are allowed")
    if isinstance(value, float) and not math.isfinite(value):
        problem = "overflows" if math.isinf(value) else "is not a number (NaN)"
        raise ModelError(f"{where}: {shown(text)} {problem}: every value must be a finite number")
    return value


def _power(base: Any, exponent: Any, where: str, text: str) -> Any:
    """base ** exponent, refused up front when the result would be beyond a float (exact integers would grow), or
    when a symbolic base gets an exponent that the symbolic tools would expand without end ((L1 + 1)**10**10)."""
    if isinstance(exponent, numbers.Real) and not isinstance(base, numbers.Real):
        if abs(float(exponent)) > MAX_SYMBOLIC_EXPONENT:
            raise ModelError(
                f"{where}: {shown(text)} has an exponent beyond ±{MAX_SYMBOLIC_EXPONENT} for the symbolic tools"
            )
    if isinstance(base, numbers.Real) and isinstance(exponent, numbers.Real):
        try:
            b, e = abs(float(base)), float(exponent)
        except OverflowError:
            b, e = math.inf, 1.0
        if b != 0.0 and b != 1.0 and e * math.log10(b) > _FLOAT_DIGITS:
            raise ModelError(f"{where}: {shown(text)} overflows (a power beyond 1e{_FLOAT_DIGITS})")
    return base**exponent


def _eval_node(node: ast.AST, names: Mapping[str, Any], functions: Mapping[str, Any], where: str, text: str) -> Any:
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
        return _checked(_number(node.value, functions, where), where, text)
    if isinstance(node, ast.Name):
        if node.id in names:
            return names[node.id]
        if node.id in functions and not callable(functions[node.id]):
            return functions[node.id]
        known = ", ".join(sorted(names)) or "none defined"
        raise ModelError(f"{where}: unknown name {shown(node.id)} in {shown(text)} (parameters: {short_name(known)})")
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        left = _eval_node(node.left, names, functions, where, text)
        right = _eval_node(node.right, names, functions, where, text)
        if isinstance(node.op, ast.Pow):
            return _checked(_apply(_power, (left, right, where, text), where, text), where, text)
        return _checked(_apply(_BINARY[type(node.op)], (left, right), where, text), where, text)
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        return _UNARY[type(node.op)](_eval_node(node.operand, names, functions, where, text))
    if (
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name)
        and callable(functions.get(node.func.id))
        and len(node.args) == 1
        and not node.keywords
    ):
        argument = _eval_node(node.args[0], names, functions, where, text)
        return _checked(_apply(functions[node.func.id], (argument,), where, text), where, text)
    raise ModelError(f"{where}: {shown(text)} is not plain arithmetic ({_ALLOWED})")


def _apply(function: Callable[..., Any], args: tuple[Any, ...], where: str, text: str) -> Any:
    """One operation; Python's arithmetic errors become the field's one-line error."""
    try:
        return function(*args)
    except ModelError:
        raise
    except ZeroDivisionError:
        raise ModelError(f"{where}: division by zero in {shown(text)}") from None
    except OverflowError:
        raise ModelError(f"{where}: {shown(text)} overflows: every value must be a finite number") from None
    except (ValueError, TypeError) as exc:  # math.sqrt(-1): "math domain error"
        raise ModelError(f"{where}: {shown(text)} cannot be evaluated ({exc})") from None


__all__ = ["FLOAT_MATH", "MAX_EXPRESSION", "evaluate"]
