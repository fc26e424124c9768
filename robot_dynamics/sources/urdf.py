"""URDF → RobotModel: the serial chain from a base link to a tip link, read with the standard library only.

A URDF joint moves its child by  origin · exp(Q q)  in the parent's frame, so every moving joint on the chain
becomes Joint(before = (fixed transforms since the previous moving link) · origin, after = 1). Everything rigidly
attached to a moving link is folded into that link's body:

- links behind fixed joints on the chain (and after the last moving joint, up to and beyond the tip);
- subtrees hanging off the chain that are not on the base → tip path (a gripper's fingers, a camera), with their
  moving joints locked at position 0 — their names go into `RobotModel.locked_joints`.

Links before the first moving joint sit on the fixed base and do not matter; nor does anything above `base_link`.
Choices where URDF leaves room (the project's, written here so nobody has to guess):

- syntax (XML, required attributes, numbers, joint types) is checked across the whole file; physical checks
  (inertia validity, zero axes, joint kinds that cannot be modelled) only where a part enters the model;
- floating and planar joints are errors on the chain and also in a subtree that would have to be locked: a free
  body is not rigidly attached to anything, so folding it in would be wrong rather than approximate;
- an off-chain joint that mimics a chain joint is an error too: it moves with the chain, so it cannot be locked;
- `<limit>` is optional (urdfdom requires it for revolute/prismatic joints; we only read `effort`), and
  effort="0" means "not given" — exporters write zeros for unspecified limits.
"""

from __future__ import annotations

import difflib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robot_dynamics.errors import ModelError
from robot_dynamics.model import Joint, RigidBody, RobotModel, inertia_tensor
from robot_dynamics.sources.checks import numbers_checked, short_name, sourced, usable
from robot_dynamics.spatial import PRISMATIC, REVOLUTE, Matrix, rpy_matrix, transform

Vector = np.ndarray

STRING_SOURCE = "<robot_description>"
DEFAULT_GRAVITY = (0.0, 0.0, -9.81)

_MOVING = {"revolute": REVOLUTE, "continuous": REVOLUTE, "prismatic": PRISMATIC}
_UNSUPPORTED = ("floating", "planar")
_JOINT_TYPES = (*_MOVING, "fixed", *_UNSUPPORTED)
_INERTIA_ATTRIBUTES = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
_MIN_AXIS_NORM = 1e-12


# ---------------------------------------------------------------------------------------------- plain data
@dataclass(frozen=True)
class UrdfJoint:
    """One <joint> as written: its origin transform, raw axis (not yet normalised), effort limit and mimic."""

    name: str
    type: str
    parent: str
    child: str
    origin: Matrix
    axis: Vector
    effort: float | None = None
    mimic: str | None = None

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


# ---------------------------------------------------------------------------------------------- public API
def load_urdf_string(
    text: str | bytes,
    *,
    base_link: str | None = None,
    tip_link: str | None = None,
    source: str = STRING_SOURCE,
) -> RobotModel:
    """Build the model of the chain base_link → tip_link of a URDF given as XML text (e.g. robot_description);
    the model must give a finite τ (checks.usable), and every problem is one ModelError naming the source."""
    try:
        with numbers_checked(source):
            tree = read_tree(_parse_xml(text, source), source)
            return usable(build_model(tree, base_link, tip_link))
    except ModelError as exc:
        raise sourced(exc, source) from None
    except RecursionError:  # folding a subtree is recursive: a branch thousands of links deep
        raise ModelError("the links below one link are nested too deeply to fold", source=source) from None


def load_urdf_file(path: str | Path, *, base_link: str | None = None, tip_link: str | None = None) -> RobotModel:
    """Build the model of the chain base_link → tip_link of a URDF file; errors name the file."""
    source = str(path)
    try:
        data = Path(path).read_bytes()  # bytes, so that the file's own encoding declaration is honoured
    except OSError as exc:
        raise ModelError(f"cannot read the file: {exc.strerror or exc}", source=source) from None
    return load_urdf_string(data, base_link=base_link, tip_link=tip_link, source=source)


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
            f"{where}: <{tag} {attribute}=\"{raw}\"> must be {count} number{'s' if count > 1 else ''}, "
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
    return UrdfJoint(
        name=name,
        type=kind,
        parent=links[0],
        child=links[1],
        origin=_origin(element, where, source),
        axis=axis,
        effort=_effort(element, where, source),
        mimic=None if mimic is None else _required(mimic, "joint", where, source),
    )


def _effort(element: ET.Element, where: str, source: str) -> float | None:
    """<limit effort> as a |τ| limit; None if absent or zero (exporters write 0 for 'not specified')."""
    limit = _child(element, "limit")
    if limit is None or limit.get("effort") is None:
        return None
    effort = _number(limit, "effort", where, source)
    if effort < 0.0:
        raise ModelError(f"{where}: <limit effort=\"{limit.get('effort')}\"> must be ≥ 0", source=source)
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


# ---------------------------------------------------------------------------------------------- the chain
def choose_ends(tree: UrdfTree, base_link: str | None, tip_link: str | None) -> tuple[str, str]:
    """base_link (default the root) and tip_link (default the single leaf below the base)."""
    base = tree.root if base_link is None else base_link
    for role, name in (("base_link", base), ("tip_link", tip_link)):
        if name is not None and name not in tree.links:
            raise ModelError(f"unknown {role} '{short_name(name)}': {_known(tree.links, name)}", source=tree.source)
    if tip_link is not None:
        return base, tip_link
    leaves = [name for name in _descendants(tree, base) if not tree.child_joints[name]]
    if len(leaves) > 1:
        shown = ", ".join(leaves[:12]) + (f" and {len(leaves) - 12} more" if len(leaves) > 12 else "")
        raise ModelError(
            f"the tree below '{base}' has {len(leaves)} leaf links ({shown}); give tip_link to choose the chain",
            source=tree.source,
        )
    return base, leaves[0]


def chain_path(tree: UrdfTree, base: str, tip: str) -> list[UrdfJoint]:
    """The joints from base to tip, in order; ModelError if tip does not hang below base."""
    path: list[UrdfJoint] = []
    link = tip
    while link != base:
        joint = tree.parent_joint.get(link)
        if joint is None:
            raise ModelError(
                f"broken chain: tip link '{tip}' is not a descendant of base link '{base}' "
                f"(going up from '{tip}' reaches the root '{tree.root}' without passing '{base}')",
                source=tree.source,
            )
        path.append(joint)
        link = joint.parent
    path.reverse()
    return path


def _check_chain_joints(tree: UrdfTree, path: list[UrdfJoint], base: str, tip: str) -> None:
    """Every joint on the chain must be fixed, revolute, continuous or prismatic, with no mimic; one must move."""
    for joint in path:
        if joint.type in _UNSUPPORTED:
            raise ModelError(
                f"joint '{joint.name}' on the chain {base} → {tip} is {joint.type}; only revolute, continuous, "
                "prismatic and fixed joints can be modelled",
                source=tree.source,
            )
        if joint.moving and joint.mimic is not None:
            raise ModelError(
                f"joint '{joint.name}' on the chain {base} → {tip} mimics joint '{joint.mimic}'; mimic joints "
                "on the chain are not supported (each chain joint must be independent)",
                source=tree.source,
            )
    if not any(joint.moving for joint in path):
        raise ModelError(f"no moving joints between base link '{base}' and tip link '{tip}'", source=tree.source)


def _unit_axis(tree: UrdfTree, joint: UrdfJoint) -> Vector:
    """The joint's axis, normalised."""
    norm = float(np.linalg.norm(joint.axis))
    if norm < _MIN_AXIS_NORM:
        raise ModelError(f"joint '{joint.name}': <axis xyz> has zero length", source=tree.source)
    return joint.axis / norm


def _own_body(tree: UrdfTree, link: str) -> RigidBody:
    """A link's own body, checked for physical validity (before folding can hide a bad one)."""
    body = tree.links[link].body
    try:
        body.validate(f"link '{link}' <inertial>")
    except ModelError as exc:
        raise ModelError(str(exc), source=tree.source) from None
    return body


@dataclass
class _Folding:
    """What folding the rigid parts into the moving links needs: the chain's joints and the locked joint names."""

    tree: UrdfTree
    chain_joints: set[str]
    locked: list[str] = field(default_factory=list)

    def body(self, link: str, skip: UrdfJoint | None) -> RigidBody:
        """The link's body plus every subtree below it except through `skip` (the chain's next joint)."""
        total = _own_body(self.tree, link)
        for joint in self.tree.child_joints[link]:
            if joint is not skip:
                total = total + self.locked_subtree(joint, link).transformed(joint.origin)
        return total

    def locked_subtree(self, joint: UrdfJoint, attached_to: str) -> RigidBody:
        """The body below an off-chain joint, in the joint's child frame, every moving joint held at q = 0."""
        if joint.type in _UNSUPPORTED:
            raise ModelError(
                f"joint '{joint.name}' ({joint.type}) hangs off the chain at link '{attached_to}'; a {joint.type} "
                "body is not rigidly attached, so it cannot be locked and folded in — choose a chain without it",
                source=self.tree.source,
            )
        if joint.moving:
            if joint.mimic in self.chain_joints:
                raise ModelError(
                    f"joint '{joint.name}' hangs off the chain at link '{attached_to}' and mimics chain joint "
                    f"'{joint.mimic}', so it cannot be locked at 0",
                    source=self.tree.source,
                )
            _unit_axis(self.tree, joint)  # a locked joint still has to be a well-formed joint
            self.locked.append(joint.name)
        # At q = 0 a joint's motion exp(Q·0) is the identity: the child sits at the joint's origin.
        return self.body(joint.child, skip=None)


def build_model(tree: UrdfTree, base_link: str | None = None, tip_link: str | None = None) -> RobotModel:
    """The RobotModel of the chain base_link → tip_link: moving joints, folded link bodies, tip frame."""
    base, tip = choose_ends(tree, base_link, tip_link)
    path = chain_path(tree, base, tip)
    _check_chain_joints(tree, path, base, tip)
    folding = _Folding(tree, {joint.name for joint in path if joint.moving})
    joints: list[Joint] = []
    bodies: list[RigidBody] = []
    offset = np.eye(4)  # the current link's frame in the last moving link's frame (the base frame before any)
    for index, joint in enumerate(path):
        following = path[index + 1] if index + 1 < len(path) else None
        if joint.moving:
            joints.append(
                Joint.of(  # .of scales the (already unit) axis once more, as Joint always did: the same numbers
                    name=joint.name,
                    kind=_MOVING[joint.type],
                    axis=_unit_axis(tree, joint),
                    before=offset @ joint.origin,
                    after=np.eye(4),
                    effort_limit=joint.effort,
                )
            )
            bodies.append(folding.body(joint.child, skip=following))
            offset = np.eye(4)
        else:
            offset = offset @ joint.origin
            if joints:  # before the first moving joint everything is the fixed base
                bodies[-1] = bodies[-1] + folding.body(joint.child, skip=following).transformed(offset)
    return RobotModel(
        joints,
        bodies,
        gravity=DEFAULT_GRAVITY,
        tip=offset,
        base_link=base,
        tip_link=tip,
        source=tree.source,
        locked_joints=tuple(folding.locked),
    )


__all__ = ["build_model", "chain_path", "choose_ends", "load_urdf_file", "load_urdf_string", "read_tree"]
