"""What the derivation reads: a model's chain (model.Chain's fields) as exact sympy values, from a DH file or a model.

With `symbolic=True` (DH files only) every parameter the file gives as a plain number stays a symbol named as in the
file (m1, L1, r, g …); parameters given as expressions are their expressions, and numbers written in the file are
read exactly (0.5 → 1/2). Otherwise the loaded model's numeric `Chain` is read (URDF, DH, or a RobotModel, payload
included): each float is taken as the exact decimal it prints as (0.4318 → 2159/5000), and the fixed joint frames'
entries below 1e-14 as the 0 they stand for (cos(π/2) is 6e-17 in floating point), which keeps exact cancellation
working. `slender=True` is the lecture's L ≫ r: DH cylinders get radius 0 (a rod), which drops exactly the r² terms.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import sympy

from robot_dynamics.errors import ModelError
from robot_dynamics.model import RobotModel
from robot_dynamics.sources import dh, load_model

Expr = sympy.Expr

SYMPY_MATH: Mapping[str, Any] = {"pi": sympy.pi, "sqrt": sympy.sqrt, "sin": sympy.sin, "cos": sympy.cos}

# Fixed-frame entries this small are rounding residue of exact zeros (cos(π/2) = 6.1e-17): rotation entries are
# O(1) and translations are in metres, so 1e-14 is far below anything physical.
_FRAME_ZERO = 1e-14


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
        return numeric_chain(load_model(path))
    description = dh.read_dh(path)
    if slender:
        description = slender_description(description)
    model_ = dh.build_model(description)  # the core's checks, so that a bad file fails here exactly as it does there
    if symbolic:
        return dh_chain(description, slender=slender)
    return replace(numeric_chain(model_), name=description.name, slender=slender)


def slender_description(description: dh.DHDescription) -> dh.DHDescription:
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
        pseudo_inertia=tuple(
            sympy.ImmutableMatrix(4, 4, [exact(x) for x in chain.pseudo_inertia[k].ravel()]) for k in range(n)
        ),
        mass=tuple(exact(m) for m in chain.mass),
        com=tuple(tuple(exact(x) for x in chain.com[k]) for k in range(n)),  # type: ignore[misc]
        gravity=tuple(exact(x) for x in chain.gravity),  # type: ignore[arg-type]
        parameters={},
        values={},
        symbolic=False,
        slender=False,
    )


def dh_chain(description: dh.DHDescription, *, slender: bool = False) -> SymbolicChain:
    """A DH description evaluated with its plain-number parameters as symbols (derived ones as their expressions)."""
    src = description.source
    n = len(description.joints)
    reserved = {f"{prefix}{k}" for prefix in ("q", "qd", "qdd") for k in range(1, n + 1)}
    parameters: dict[str, sympy.Symbol] = {}
    for name, value in description.parameters.items():
        if name in reserved:
            raise ModelError(
                f"parameters: {name!r} is also the name of a joint variable; rename it to derive symbolically",
                source=src,
            )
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
        B, F = dh.joint_frames(description.convention, row.kind, a, alpha, d, theta, xp=sympy)
        mass = value(row.link.mass, f"{where}.link.mass")
        com = tuple(value(c, f"{where}.link.com") for c in row.link.com)
        inertia = sympy.Matrix(dh.link_inertia(row.link, mass, names, f"{where}.link", SYMPY_MATH)).applyfunc(exact)
        before.append(sympy.ImmutableMatrix(B))
        after.append(sympy.ImmutableMatrix(F))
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


def pseudo_inertia(mass: Expr, com: Sequence[Expr], inertia: sympy.Matrix) -> sympy.ImmutableMatrix:
    """J = [[tr(I_o)/2 · 1 − I_o, m c], [m cᵀ, m]] with I_o = I_c + m (|c|² 1 − c cᵀ).

    RigidBody.pseudo_inertia over sympy values: RigidBody stores float arrays, so it cannot hold symbols (the
    tests check both agree: the symbolic form at the file's values is the numeric one).
    """
    c = sympy.Matrix(com)
    I_o = inertia + mass * ((c.T * c)[0, 0] * sympy.eye(3) - c * c.T)
    J = sympy.zeros(4, 4)
    J[:3, :3] = I_o.trace() / 2 * sympy.eye(3) - I_o
    J[:3, 3] = mass * c
    J[3, :3] = (mass * c).T
    J[3, 3] = mass
    return sympy.ImmutableMatrix(J.applyfunc(sympy.expand))
