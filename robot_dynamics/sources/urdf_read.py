"""URDF text → UrdfTree: every <link> and <joint> as written, checked to form one kinematic tree (standard library).

The syntax (XML, required attributes, numbers, joint types) is checked across the whole file; physical checks
(inertia validity, zero axes, joint kinds that cannot be modelled) are urdf.py's, where a part enters the model.
`<limit>` is optional (urdfdom requires it for revolute/prismatic joints; only `effort` is read), and effort="0"
means "not given" — exporters write zeros for unspecified limits. `<mimic>` and `<dynamics>` are read with URDF's
defaults (multiplier 1, offset 0; damping 0, friction 0).
"""

from __future__ import annotations

import difflib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

from robot_dynamics.errors import ModelError
from robot_dynamics.parts import RigidBody, inertia_tensor
from robot_dynamics.sources.checks import short_name
from robot_dynamics.spatial import PRISMATIC, REVOLUTE, Matrix, rpy_matrix, transform

Vector = np.ndarray

_MOVING = {"revolute": REVOLUTE, "continuous": REVOLUTE, "prismatic": PRISMATIC}
_UNSUPPORTED = ("floating", "planar")
_JOINT_TYPES = (*_MOVING, "fixed", *_UNSUPPORTED)
_INERTIA_ATTRIBUTES = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
_MIN_AXIS_NORM = 1e-12


# ---------------------------------------------------------------------------------------------- plain data
@dataclass(frozen=True)
class UrdfJoint:
    """One <joint> as written: its origin transform, raw axis (not yet normalised), effort limit, mimic (the joint
    it follows, q = mimic_multiplier · q_mimic + mimic_offset) and <dynamics>."""

    name: str
    type: str
    parent: str
    child: str
    origin: Matrix
    axis: Vector
    effort: float | None = None
    mimic: str | None = None
    mimic_multiplier: float = 1.0
    mimic_offset: float = 0.0
    damping: float = 0.0
    friction: float = 0.0

    @property
    def moving(self) -> bool:
        return self.type in _MOVING


@dataclass(frozen=True)
class UrdfLink:
    """One <link>: its own body in the link frame (massless without <inertial>)."""

    name: str
    body: RigidBody


@dataclass
class UrdfTree:
    """The links and joints of one URDF, with the parent/children relations of its kinematic tree."""

    source: str
    links: dict[str, UrdfLink]
    joints: list[UrdfJoint]
    parent_joint: dict[str, UrdfJoint] = field(default_factory=dict)  # child link → the joint above it
    child_joints: dict[str, list[UrdfJoint]] = field(default_factory=dict)  # link → joints below it, in file order
    root: str = ""


# ---------------------------------------------------------------------------------------------- reading XML
def _parse_xml(text: str | bytes, source: str) -> ET.Element:
    """The <robot> element of a URDF document."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError(f"not a URDF: the XML does not parse ({exc})", source=source) from None
    except (ValueError, TypeError) as exc:
        raise ModelError(f"not a URDF: cannot read the text as XML ({exc})", source=source) from None
    tag = short_name(_local_name(root.tag))
    if tag != "robot":
        raise ModelError(f"not a URDF: the top-level element is <{tag}>, expected <robot>", source=source)
    return root


def _local_name(tag: str) -> str:
    """The tag without an XML namespace ('{ns}robot' → 'robot')."""
    return tag.rsplit("}", 1)[-1]


def _children(element: ET.Element, tag: str) -> list[ET.Element]:
    """Direct children with this tag; <joint> inside <transmission> or <gazebo> is not a kinematic joint."""
    return [child for child in element if isinstance(child.tag, str) and _local_name(child.tag) == tag]


def _child(element: ET.Element, tag: str) -> ET.Element | None:
    """The first direct child with this tag, or None."""
    found = _children(element, tag)
    return found[0] if found else None


def _required(element: ET.Element, attribute: str, where: str, source: str) -> str:
    """An attribute that must be present and non-empty."""
    value = element.get(attribute)
    if value is None or not value.strip():
        tag = _local_name(element.tag)
        raise ModelError(f"{where}: <{tag}> has no '{attribute}' attribute (it is required)", source=source)
    return value.strip()


def _numbers(element: ET.Element, attribute: str, count: int, where: str, source: str, default: Vector) -> Vector:
    """`count` finite numbers from a whitespace-separated attribute; `default` when the attribute is absent."""
    raw = element.get(attribute)
    if raw is None:
        return np.array(default, dtype=float)
    tag = _local_name(element.tag)
    words = raw.split()
    raw = short_name(raw)
    if len(words) != count:
        raise ModelError(
            f'{where}: <{tag} {attribute}="{raw}"> must be {count} number{"s" if count > 1 else ""}, '
            f"got {len(words)} value{'s' if len(words) != 1 else ''}",
            source=source,
        )
    values = []
    for word in words:
        try:
            x = float(word)
        except ValueError:
            message = f"{where}: <{tag} {attribute}=\"{raw}\">: '{short_name(word)}' is not a number"
            raise ModelError(message, source=source) from None
        if not np.isfinite(x):
            raise ModelError(f"{where}: <{tag} {attribute}=\"{raw}\">: '{word}' is not a finite number", source=source)
        values.append(x)
    return np.array(values)


def _number(element: ET.Element, attribute: str, where: str, source: str) -> float:
    """One required finite number."""
    _required(element, attribute, where, source)
    return float(_numbers(element, attribute, 1, where, source, np.zeros(1))[0])


def _origin(element: ET.Element, where: str, source: str) -> Matrix:
    """The transform of an element's <origin xyz rpy> child (identity without one)."""
    origin = _child(element, "origin")
    if origin is None:
        return np.eye(4)
    xyz = _numbers(origin, "xyz", 3, where, source, np.zeros(3))
    rpy = _numbers(origin, "rpy", 3, where, source, np.zeros(3))
    return transform(rpy_matrix(rpy), xyz)


def _read_link(element: ET.Element, source: str) -> UrdfLink:
    """A <link> and its <inertial>, the tensor rotated into the link frame and the COM placed (not yet validated)."""
    name = _required(element, "name", "a <link>", source)
    where = f"link '{short_name(name)}'"
    inertial = _child(element, "inertial")
    if inertial is None:
        return UrdfLink(name, RigidBody())
    mass_element = _child(inertial, "mass")
    if mass_element is None:
        raise ModelError(f"{where}: <inertial> has no <mass> element (it is required)", source=source)
    mass = _number(mass_element, "value", where, source)
    inertia_element = _child(inertial, "inertia")
    if inertia_element is None:
        raise ModelError(f"{where}: <inertial> has no <inertia> element (it is required)", source=source)
    six = [_number(inertia_element, attribute, where, source) for attribute in _INERTIA_ATTRIBUTES]
    # URDF's six values are the tensor's own elements about the COM in the inertial frame (ixy = −∫xy dm):
    # RigidBody.inertia is that tensor, so no sign change; the pseudo-inertia conversion is RigidBody's job.
    body = RigidBody(mass, np.zeros(3), inertia_tensor(six, f"{where} <inertia>"))
    return UrdfLink(name, body.transformed(_origin(inertial, where, source)))


def _read_joint(element: ET.Element, source: str) -> UrdfJoint:
    """A <joint> with its type, parent, child, origin, axis, effort limit and mimic."""
    name = _required(element, "name", "a <joint>", source)
    where = f"joint '{short_name(name)}'"
    kind = _required(element, "type", where, source)
    if kind not in _JOINT_TYPES:
        known = ", ".join(_JOINT_TYPES)
        raise ModelError(f"{where}: unknown joint type '{short_name(kind)}' (URDF knows {known})", source=source)
    links = []
    for tag in ("parent", "child"):
        linked = _child(element, tag)
        if linked is None:
            raise ModelError(f"{where}: has no <{tag}> element (it is required)", source=source)
        links.append(_required(linked, "link", where, source))
    axis_element = _child(element, "axis")
    x_axis = np.array([1.0, 0.0, 0.0])  # URDF's default axis
    axis = x_axis if axis_element is None else _numbers(axis_element, "xyz", 3, where, source, x_axis)
    mimic = _child(element, "mimic")
    dynamics = _child(element, "dynamics")
    return UrdfJoint(
        name=name,
        type=kind,
        parent=links[0],
        child=links[1],
        origin=_origin(element, where, source),
        axis=axis,
        effort=_effort(element, where, source),
        mimic=None if mimic is None else _required(mimic, "joint", where, source),
        mimic_multiplier=_optional(mimic, "multiplier", 1.0, where, source),
        mimic_offset=_optional(mimic, "offset", 0.0, where, source),
        damping=_optional(dynamics, "damping", 0.0, where, source),
        friction=_optional(dynamics, "friction", 0.0, where, source),
    )


def _optional(element: ET.Element | None, attribute: str, default: float, where: str, source: str) -> float:
    """One finite number from an optional element's optional attribute."""
    if element is None:
        return default
    return float(_numbers(element, attribute, 1, where, source, np.array([default]))[0])


def _effort(element: ET.Element, where: str, source: str) -> float | None:
    """<limit effort> as a |τ| limit; None if absent or zero (exporters write 0 for 'not specified')."""
    limit = _child(element, "limit")
    if limit is None or limit.get("effort") is None:
        return None
    effort = _number(limit, "effort", where, source)
    if effort < 0.0:
        raise ModelError(f'{where}: <limit effort="{limit.get("effort")}"> must be ≥ 0', source=source)
    return effort if effort > 0.0 else None


# ---------------------------------------------------------------------------------------------- the tree
def read_tree(robot: ET.Element, source: str) -> UrdfTree:
    """All links and joints of a <robot>, checked to form one tree."""
    links: dict[str, UrdfLink] = {}
    for element in _children(robot, "link"):
        link = _read_link(element, source)
        if link.name in links:
            raise ModelError(f"link '{link.name}' is defined twice", source=source)
        links[link.name] = link
    if not links:
        raise ModelError("not a URDF robot: <robot> has no <link> elements", source=source)
    joints = [_read_joint(element, source) for element in _children(robot, "joint")]
    tree = UrdfTree(source, links, joints, child_joints={name: [] for name in links})
    seen: set[str] = set()
    for joint in joints:
        if joint.name in seen:
            raise ModelError(f"joint '{joint.name}' is defined twice", source=source)
        seen.add(joint.name)
        for role, link in (("parent", joint.parent), ("child", joint.child)):
            if link not in links:
                message = (
                    f"joint '{short_name(joint.name)}': {role} link '{short_name(link)}' is not defined; "
                    f"{_known(links, link)}"
                )
                raise ModelError(message, source=source)
        if joint.child in tree.parent_joint:
            other = tree.parent_joint[joint.child]
            raise ModelError(
                f"link '{joint.child}' has two parents: joint '{other.name}' (from '{other.parent}') and "
                f"joint '{joint.name}' (from '{joint.parent}'); a URDF must be a tree",
                source=source,
            )
        tree.parent_joint[joint.child] = joint
        tree.child_joints[joint.parent].append(joint)
    tree.root = _root(tree)
    return tree


def _root(tree: UrdfTree) -> str:
    """The single root link; every link must hang below it (no cycles, no second tree)."""
    roots = [name for name in tree.links if name not in tree.parent_joint]
    if len(roots) > 1:
        raise ModelError(f"several root links ({', '.join(roots)}): a URDF must be one tree", source=tree.source)
    reached = set(_descendants(tree, roots[0])) if roots else set()
    stranded = [name for name in tree.links if name not in reached]
    if stranded:
        raise ModelError(f"the joints form a cycle through link(s) {', '.join(stranded[:6])}", source=tree.source)
    return roots[0]


def _descendants(tree: UrdfTree, link: str) -> list[str]:
    """`link` and every link below it, depth first."""
    out, stack = [], [link]
    while stack:
        name = stack.pop()
        out.append(name)
        stack.extend(joint.child for joint in reversed(tree.child_joints[name]))
    return out


def _known(links: dict[str, UrdfLink], name: str) -> str:
    """A hint for an unknown link name: close matches, else a few of the known names."""
    close = difflib.get_close_matches(name, list(links), n=3, cutoff=0.5)
    guess = ("did you mean " + " or ".join(f"'{short_name(c)}'" for c in close) + "? ") if close else ""
    names = list(links)
    shown = ", ".join(f"'{short_name(n)}'" for n in names[:8])
    more = f" and {len(names) - 8} more" if len(names) > 8 else ""
    return f"{guess}known links: {shown}{more}"
