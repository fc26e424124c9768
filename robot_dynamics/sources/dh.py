"""DH files: a robot as a Denavit–Hartenberg table in YAML, with each link's mass and inertia.

The format (documented with an example in config/two_link_arm.yaml and the README):

    name: two_link_arm
    convention: standard            # standard: A_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)
                                    # modified: A_i = Rx(α_{i−1}) Tx(a_{i−1}) Rz(θ_i) Tz(d_i)
                                    #   (Craig; row i holds α_{i−1}, a_{i−1})
    parameters: {L1: 0.5, m1: 3.0, g: 9.81}   # optional named values; any number below may be an expression of them
    gravity: [0, -g, 0]             # required, m/s² in the base frame
    joints:
      - name: joint1
        type: revolute              # revolute (q adds to theta) | prismatic (q adds to d)
        a: L1                       # metres
        alpha: 0                    # radians; `pi/2` etc. are fine
        d: 0                        # metres (the offset, for a prismatic joint)
        theta: 0                    # radians (the offset, for a revolute joint)
        effort_limit: 50            # optional, N·m or N
        drive: {gear_ratio: 62.6, rotor_inertia: 2.0e-4, viscous: 1.48e-3, coulomb: [0.395, 0.435]}
                                    # optional: the joint's motor and gearbox (sources/drives.py has the fields)
        link:                       # the link this joint moves, in its DH frame
          mass: m1
          com: [-L1/2, 0, 0]
          inertia: [ixx, ixy, ixz, iyy, iyz, izz]    # about the COM, frame axes, URDF's signs; or a primitive:
          # cylinder: {length: L1, radius: r, axis: x}   rod: {length: L1, axis: x}
          # box: {size: [x, y, z]}    sphere: {radius: r}    point: {}      (default: a point mass)

Expressions are evaluated by a small arithmetic evaluator (sources/expressions.py: + − * / **, parentheses, pi,
sqrt, sin, cos) over the parameters, generic in the number type: the symbolic tools evaluate the same file with
sympy symbols. Every value must come out a finite real number, and the model must give a finite τ (checks.usable).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robot_dynamics.errors import ModelError
from robot_dynamics.model import Joint, RigidBody, RobotModel, inertia_tensor
from robot_dynamics.sources.checks import numbers_checked, short_name, shown, sourced, usable
from robot_dynamics.sources.drives import parse_drive, with_joint_drives
from robot_dynamics.sources.expressions import FLOAT_MATH, Expr, evaluate
from robot_dynamics.sources.yaml_file import load_yaml
from robot_dynamics.spatial import PRISMATIC, REVOLUTE, rot_x, rot_z, trans

PRIMITIVES = ("cylinder", "rod", "box", "sphere", "point")
_TOP_KEYS = {"name", "convention", "parameters", "gravity", "joints"}
_JOINT_KEYS = {"name", "type", "a", "alpha", "d", "theta", "effort_limit", "link", "drive"}
_LINK_KEYS = {"name", "mass", "com", "inertia", *PRIMITIVES}


# ---------------------------------------------------------------------------------------------- plain data
@dataclass(frozen=True)
class DHLink:
    """A link's body as written: mass, centre of mass, and an explicit inertia or a primitive shape."""

    name: str
    mass: Expr
    com: tuple[Expr, Expr, Expr]
    shape: str  # "inertia" or one of PRIMITIVES
    shape_args: Mapping[str, Any]


@dataclass(frozen=True)
class DHJoint:
    """One row of the DH table, as written."""

    name: str
    kind: int
    a: Expr
    alpha: Expr
    d: Expr
    theta: Expr
    effort_limit: Expr | None
    link: DHLink
    drive: Mapping[str, Any] | None = None  # the joint's drive as written (sources/drives.py)


@dataclass(frozen=True)
class DHDescription:
    """A DH file, parsed but not evaluated: the symbolic tools evaluate it with symbols, load_dh with floats."""

    source: str
    name: str
    convention: str  # "standard" | "modified"
    parameters: Mapping[str, Expr]
    gravity: tuple[Expr, Expr, Expr]
    joints: tuple[DHJoint, ...]


# ---------------------------------------------------------------------------------------------- expressions
def evaluate_parameters(
    description: DHDescription, functions: Mapping[str, Any] = FLOAT_MATH, symbols: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The parameters' values, each in terms of those before it; `symbols` replaces chosen ones (by name)."""
    values: dict[str, Any] = {}
    for name, expr in description.parameters.items():
        if symbols is not None and name in symbols:
            values[name] = symbols[name]
        else:
            try:
                values[name] = evaluate(expr, values, f"parameters.{name}", functions)
            except ModelError as exc:
                raise sourced(exc, description.source) from None
    return values


# ---------------------------------------------------------------------------------------------- primitives
def primitive_inertia(shape: str, mass: Any, args: Mapping[str, Any]) -> list[list[Any]]:
    """I_c of a uniform primitive about its centre, axes of the link frame (works for floats and sympy alike)."""
    zero = mass * 0
    I = [[zero, zero, zero], [zero, zero, zero], [zero, zero, zero]]
    if shape in ("cylinder", "rod"):
        axis = "xyz".index(args["axis"])
        L = args["length"]
        r = args["radius"] if shape == "cylinder" else zero
        for i in range(3):
            I[i][i] = mass * r**2 / 2 if i == axis else mass * (3 * r**2 + L**2) / 12
    elif shape == "box":
        x, y, z = args["size"]
        I[0][0], I[1][1], I[2][2] = mass * (y**2 + z**2) / 12, mass * (x**2 + z**2) / 12, mass * (x**2 + y**2) / 12
    elif shape == "sphere":
        for i in range(3):
            I[i][i] = 2 * mass * args["radius"] ** 2 / 5
    return I


def link_inertia(
    link: DHLink, mass: Any, names: Mapping[str, Any], where: str, functions: Mapping[str, Any] = FLOAT_MATH
) -> list[list[Any]]:
    """The link's I_c (3x3 nested lists), from its explicit six values or its primitive."""
    if link.shape == "inertia":
        six = [evaluate(v, names, f"{where}.inertia", functions) for v in link.shape_args["values"]]
        ixx, ixy, ixz, iyy, iyz, izz = six
        return [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]
    args: dict[str, Any] = {}
    for key, value in link.shape_args.items():
        if key == "axis":
            args[key] = value
        elif key == "size":
            args[key] = [evaluate(v, names, f"{where}.{link.shape}.size", functions) for v in value]
        else:
            args[key] = evaluate(value, names, f"{where}.{link.shape}.{key}", functions)
    try:
        inertia = primitive_inertia(link.shape, mass, args)
    except OverflowError:
        inertia = [[float("inf")]]
    if any(isinstance(x, float) and not math.isfinite(x) for row in inertia for x in row):
        raise ModelError(f"{where}.{link.shape}: the inertia of this {link.shape} and mass overflows")
    return inertia


# ---------------------------------------------------------------------------------------------- reading
def read_dh(path: str | Path) -> DHDescription:
    """Parse a DH file into a DHDescription, checking its structure (not yet its values)."""
    return parse_dh(load_yaml(path), str(path))


def parse_dh(data: Any, source: str) -> DHDescription:
    """Check a DH file's loaded YAML and turn it into a DHDescription."""
    top = _mapping(data, "the file", source, _TOP_KEYS)
    convention = top.get("convention", "standard")
    if convention not in ("standard", "modified"):
        raise ModelError(f"convention must be 'standard' or 'modified', got {shown(convention)}", source=source)
    parameters = _mapping(top.get("parameters", {}) or {}, "parameters", source, None)
    for key in parameters:
        if isinstance(key, bool):
            message = f'parameters: YAML reads on/off/yes/no as {key}: quote the name ("off": ...)'
            raise ModelError(message, source=source)
        if not isinstance(key, str) or not key.isidentifier():
            raise ModelError(f"parameters: {shown(key)} is not a valid name (letters, digits, _)", source=source)
    gravity = _triple(_required(top, "gravity", "the file", source), "gravity", source)
    joints_data = _required(top, "joints", "the file", source)
    if not isinstance(joints_data, list) or not joints_data:
        raise ModelError("joints must be a non-empty list", source=source)
    joints = tuple(_parse_joint(j, i, source) for i, j in enumerate(joints_data))
    seen: set[str] = set()
    for index, joint in enumerate(joints):
        if joint.name in seen:
            raise ModelError(f"joints[{index}]: duplicate joint names: '{short_name(joint.name)}' again", source=source)
        seen.add(joint.name)
    name = _text(top.get("name", Path(source).stem), "name", source)
    return DHDescription(source, name, convention, dict(parameters), gravity, joints)


def _parse_joint(data: Any, index: int, source: str) -> DHJoint:
    where = f"joints[{index}]"
    j = _mapping(data, where, source, _JOINT_KEYS)
    name = _text(j.get("name", f"joint{index + 1}"), f"{where}.name", source)
    where = f"joints[{index}] ({short_name(name)})"
    kind_text = _required(j, "type", where, source)
    if kind_text not in ("revolute", "prismatic"):
        raise ModelError(f"{where}.type must be 'revolute' or 'prismatic', got {shown(kind_text)}", source=source)
    link = _parse_link(_required(j, "link", where, source), f"{where}.link", name, source)
    return DHJoint(
        name=name,
        kind=REVOLUTE if kind_text == "revolute" else PRISMATIC,
        a=j.get("a", 0.0),
        alpha=j.get("alpha", 0.0),
        d=j.get("d", 0.0),
        theta=j.get("theta", 0.0),
        effort_limit=j.get("effort_limit"),
        link=link,
        drive=j.get("drive"),
    )


def _parse_link(data: Any, where: str, joint_name: str, source: str) -> DHLink:
    link = _mapping(data, where, source, _LINK_KEYS)
    shapes = [key for key in ("inertia", *PRIMITIVES) if key in link]
    if len(shapes) > 1:
        raise ModelError(f"{where}: give one of inertia or a primitive, not {' and '.join(shapes)}", source=source)
    shape = shapes[0] if shapes else "point"
    raw = link.get(shape, {}) or {}
    if shape == "inertia":
        if not isinstance(raw, list) or len(raw) != 6:
            raise ModelError(f"{where}.inertia must be six values [ixx, ixy, ixz, iyy, iyz, izz]", source=source)
        args: dict[str, Any] = {"values": raw}
    else:
        args = dict(_mapping(raw, f"{where}.{shape}", source, _SHAPE_KEYS[shape]))
        for key in _SHAPE_KEYS[shape] - {"axis"}:
            _required(args, key, f"{where}.{shape}", source)
        if shape in ("cylinder", "rod"):
            axis = args.get("axis", "x")
            if axis not in ("x", "y", "z"):
                raise ModelError(f"{where}.{shape}.axis must be x, y or z, got {shown(axis)}", source=source)
            args["axis"] = axis
        if shape == "box" and (not isinstance(args["size"], list) or len(args["size"]) != 3):
            raise ModelError(f"{where}.box.size must be three values [x, y, z]", source=source)
    com = _triple(link.get("com", [0, 0, 0]), f"{where}.com", source)
    name = _text(link.get("name", f"link_{joint_name}"), f"{where}.name", source)
    return DHLink(name, _required(link, "mass", where, source), com, shape, args)


_SHAPE_KEYS: dict[str, set[str]] = {
    "cylinder": {"length", "radius", "axis"},
    "rod": {"length", "axis"},
    "box": {"size"},
    "sphere": {"radius"},
    "point": set(),
}


def _mapping(data: Any, where: str, source: str, allowed: set[str] | None) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise ModelError(f"{where} must be a mapping (key: value), got {type(data).__name__}", source=source)
    if allowed is not None:
        unknown = sorted(set(map(str, data)) - allowed)
        if unknown:
            raise ModelError(
                f"{where}: unknown field {shown(unknown[0])} (allowed: {', '.join(sorted(allowed))})", source=source
            )
    return data


def _required(data: Mapping[str, Any], key: str, where: str, source: str) -> Any:
    if key not in data or data[key] is None:
        raise ModelError(f"{where}: missing field {key!r}", source=source)
    return data[key]


def _triple(value: Any, where: str, source: str) -> tuple[Expr, Expr, Expr]:
    if not isinstance(value, list) or len(value) != 3:
        raise ModelError(f"{where} must be a list of three values, got {shown(value)}", source=source)
    return (value[0], value[1], value[2])


def _text(value: Any, where: str, source: str) -> str:
    """A name: text (a number is taken as its text); anything else is refused rather than turned into a string."""
    if isinstance(value, str):
        return value
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return str(value)
    raise ModelError(f"{where} must be a name (text), got {type(value).__name__} {shown(value)}", source=source)


# ---------------------------------------------------------------------------------------------- building
def joint_frames(
    convention: str, kind: int, a: float, alpha: float, d: float, theta: float, *, xp: Any = np
) -> tuple[np.ndarray, np.ndarray]:
    """(before, after) with A(q) = before · exp(Q_z q) · after for one DH row; q adds to θ (revolute) or d (prismatic).

    xp=sympy gives the same frames as sympy matrices, for the closed forms (spatial.py's transforms).
    """
    if convention == "standard":  # A = Rz(θ) Tz(d) Tx(a) Rx(α)
        if kind == REVOLUTE:
            return rot_z(theta, xp=xp), trans(z=d, xp=xp) @ trans(x=a, xp=xp) @ rot_x(alpha, xp=xp)
        return rot_z(theta, xp=xp) @ trans(z=d, xp=xp), trans(x=a, xp=xp) @ rot_x(alpha, xp=xp)
    fixed = rot_x(alpha, xp=xp) @ trans(x=a, xp=xp)  # modified: A = Rx(α) Tx(a) Rz(θ) Tz(d)
    if kind == REVOLUTE:
        return fixed @ rot_z(theta, xp=xp), trans(z=d, xp=xp)
    return fixed @ rot_z(theta, xp=xp) @ trans(z=d, xp=xp), xp.eye(4)


def build_model(description: DHDescription, *, strict_inertia: bool = False) -> RobotModel:
    """Evaluate a DHDescription with floats into a RobotModel that gives a finite τ, with its drives if the file
    gives any (ModelError naming the file)."""
    try:
        with numbers_checked(description.source):
            return usable(_build(description, strict_inertia))
    except ModelError as exc:
        raise sourced(exc, description.source) from None


def _build(description: DHDescription, strict_inertia: bool) -> RobotModel:
    src = description.source
    names = evaluate_parameters(description)
    joints, bodies = [], []
    drives: dict[str, dict[str, float]] = {}
    for index, row in enumerate(description.joints):
        where = f"joints[{index}] ({short_name(row.name)})"
        a, alpha, d, theta = (evaluate(getattr(row, k), names, f"{where}.{k}") for k in ("a", "alpha", "d", "theta"))
        before, after = joint_frames(description.convention, row.kind, a, alpha, d, theta)
        limit = None if row.effort_limit is None else evaluate(row.effort_limit, names, f"{where}.effort_limit")
        if limit is not None and not limit > 0:
            raise ModelError(f"{where}.effort_limit must be > 0, got {limit:g}")
        joints.append(Joint(row.name, row.kind, np.array([0.0, 0.0, 1.0]), before, after, limit))
        mass = evaluate(row.link.mass, names, f"{where}.link.mass")
        com = [evaluate(c, names, f"{where}.link.com") for c in row.link.com]
        inertia = inertia_tensor(link_inertia(row.link, mass, names, f"{where}.link"), f"{where}.link.inertia")
        bodies.append(RigidBody.of(mass, com, inertia))
        if row.drive is not None:
            drives[row.name] = parse_drive(row.drive, f"{where}.drive", lambda v, at: float(evaluate(v, names, at)))
    gravity = [evaluate(g, names, "gravity") for g in description.gravity]
    model = RobotModel(
        joints,
        bodies,
        gravity=gravity,
        base_link="base",
        tip_link=description.joints[-1].link.name,
        source=src,
        strict_inertia=strict_inertia,
    )
    return with_joint_drives(model, drives, src) if drives else model


def load_dh(path: str | Path, *, strict_inertia: bool = False) -> RobotModel:
    """Read and evaluate a DH file (its warnings: `model.warnings`, issued by load_model)."""
    return build_model(read_dh(path), strict_inertia=strict_inertia)
