"""URDF → RobotModel: the serial chain from a base link to a tip link, with what moves beside it.

A URDF joint moves its child by  origin · exp(Q q)  in the parent's frame, so every moving joint on the chain
becomes Joint(before = (fixed transforms since the previous moving link) · origin, after = 1). Everything rigidly
attached to a moving link is folded into that link's body:

- links behind fixed joints on the chain (and after the last moving joint, up to and beyond the tip);
- subtrees hanging off the chain that are not on the base → tip path (a gripper's fingers, a camera), with their
  moving joints locked at position 0 — their names go into `RobotModel.locked_joints`.

Mimic joints (q = multiplier · q_leader + offset) follow the joint they name, which may be off the chain: the
chain's independent joints and the joints its mimic joints follow are the model's inputs; a joint anywhere below
the base that follows one of them moves too, as a branch (RobotModel.branches) with the subtree it carries. A
joint that follows a locked joint is locked at its offset. docs/model.md#mimic-joints has the mathematics.

Links before the first moving joint sit on the fixed base and do not matter; nor does anything above `base_link`.
Choices where URDF leaves room (the project's, written here so nobody has to guess):

- floating and planar joints are errors on the chain and also in a subtree that would have to be locked: a free
  body is not rigidly attached to anything, so folding it in would be wrong rather than approximate;
- a mimic of a joint the file does not define is taken as an independent joint, with a warning (as Pinocchio's
  and urdfdom's ordinary models take it); a mimic of a mimic follows the last one's joint, the relations composed;
  a mimic of a fixed joint stays at its offset;
- a physically invalid inertia (beyond round-off) is a warning naming the link, or an error with strict_inertia;
- `<dynamics damping friction>` is kept on each joint and used only when asked (RobotModel.with_urdf_friction).
The XML itself is read by urdf_read.py.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robot_dynamics.errors import ModelError
from robot_dynamics.model import Branch, Joint, Mimic, RigidBody, RobotModel
from robot_dynamics.sources.checks import numbers_checked, short_name, sourced, usable
from robot_dynamics.sources.urdf_read import (
    _MIN_AXIS_NORM,
    _MOVING,
    _UNSUPPORTED,
    UrdfJoint,
    UrdfLink,
    UrdfTree,
    _descendants,
    _known,
    _parse_xml,
    read_tree,
)

__all__ = [
    "UrdfJoint",
    "UrdfLink",
    "UrdfTree",
    "build_model",
    "chain_path",
    "choose_ends",
    "load_urdf_file",
    "load_urdf_string",
    "read_tree",
]
from robot_dynamics.spatial import Matrix, joint_motion

Vector = np.ndarray

STRING_SOURCE = "<robot_description>"
DEFAULT_GRAVITY = (0.0, 0.0, -9.81)
_STRICT_HINT = "; loaded as given (strict_inertia refuses it)"


# ---------------------------------------------------------------------------------------------- public API
def load_urdf_string(
    text: str | bytes,
    *,
    base_link: str | None = None,
    tip_link: str | None = None,
    source: str = STRING_SOURCE,
    strict_inertia: bool = False,
) -> RobotModel:
    """Build the model of the chain base_link → tip_link of a URDF given as XML text (e.g. robot_description);
    the model must give a finite τ (checks.usable), and every problem is one ModelError naming the source.

    What is suspect is in `model.warnings` (load_model issues them); `strict_inertia` refuses a physically invalid
    inertia instead."""
    try:
        with numbers_checked(source):
            tree = read_tree(_parse_xml(text, source), source)
            return usable(build_model(tree, base_link, tip_link, strict_inertia=strict_inertia))
    except ModelError as exc:
        raise sourced(exc, source) from None
    except RecursionError:  # folding a subtree is recursive: a branch thousands of links deep
        raise ModelError("the links below one link are nested too deeply to fold", source=source) from None


def load_urdf_file(
    path: str | Path, *, base_link: str | None = None, tip_link: str | None = None, strict_inertia: bool = False
) -> RobotModel:
    """Build the model of the chain base_link → tip_link of a URDF file; errors name the file."""
    source = str(path)
    try:
        data = Path(path).read_bytes()  # bytes, so that the file's own encoding declaration is honoured
    except OSError as exc:
        raise ModelError(f"cannot read the file: {exc.strerror or exc}", source=source) from None
    return load_urdf_string(data, base_link=base_link, tip_link=tip_link, source=source, strict_inertia=strict_inertia)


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
    """Every joint on the chain must be fixed, revolute, continuous or prismatic; one must move."""
    for joint in path:
        if joint.type in _UNSUPPORTED:
            raise ModelError(
                f"joint '{joint.name}' on the chain {base} → {tip} is {joint.type}; only revolute, continuous, "
                "prismatic and fixed joints can be modelled",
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


# ---------------------------------------------------------------------------------------------- mimic joints
@dataclass(frozen=True)
class _Follows:
    """q = multiplier · q_leader + offset; leader None: the chain of mimics ends at a fixed joint (q = offset)."""

    leader: str | None
    multiplier: float
    offset: float


def _mimic_relations(tree: UrdfTree, notes: list[str]) -> dict[str, _Follows]:
    """Every moving joint with a <mimic>, resolved to the joint that is not itself a mimic (relations composed)."""
    joints = {joint.name: joint for joint in tree.joints}
    direct: dict[str, UrdfJoint] = {}
    for joint in tree.joints:
        if not joint.moving or joint.mimic is None:
            continue
        leader = joints.get(joint.mimic)
        if leader is None:
            notes.append(
                f"{tree.source}: joint '{joint.name}' mimics '{joint.mimic}', which the file does not "
                "define: it is taken as an independent joint"
            )
        elif leader.type in _UNSUPPORTED:
            raise ModelError(f"joint '{joint.name}' mimics the {leader.type} joint '{leader.name}'", source=tree.source)
        else:
            direct[joint.name] = leader
    relations = {}
    for name in direct:
        a, b, seen, current = 1.0, 0.0, [name], joints[name]
        while current.name in direct:  # q = a q_current + b, q_current = m q_next + o
            a, b = a * current.mimic_multiplier, a * current.mimic_offset + b
            current = direct[current.name]
            if current.name in seen:
                raise ModelError(
                    f"mimic joints follow each other in a circle: {' → '.join([*seen, current.name])}",
                    source=tree.source,
                )
            seen.append(current.name)
        relations[name] = _Follows(current.name if current.moving else None, a, b)
    return relations


# ---------------------------------------------------------------------------------------------- folding
@dataclass
class _Folding:
    """What folding the rigid parts into the moving links needs: which joints move, where the others are held,
    the locked joint names and the warnings so far."""

    tree: UrdfTree
    moving: set[str]
    relations: dict[str, _Follows]
    strict_inertia: bool
    notes: list[str]
    locked: list[str] = field(default_factory=list)

    def position(self, joint: UrdfJoint) -> float:
        """Where a joint that does not move is held: 0, or the offset of one that follows a held joint."""
        follows = self.relations.get(joint.name)
        return 0.0 if follows is None else follows.offset

    def transform(self, joint: UrdfJoint) -> Matrix:
        """The child's pose in the parent's frame for a joint that does not move: origin · exp(Q q_held)."""
        q = self.position(joint) if joint.moving else 0.0
        if q == 0.0:  # exp(Q·0) is the identity: the child sits at the joint's origin
            return joint.origin
        return joint.origin @ joint_motion(_MOVING[joint.type], _unit_axis(self.tree, joint), q)

    def own_body(self, link: str) -> RigidBody:
        """A link's own body, checked for physical validity (before folding can hide a bad one)."""
        body = self.tree.links[link].body
        try:
            problem = body.check(f"link '{link}' <inertial>")
        except ModelError as exc:
            raise ModelError(str(exc), source=self.tree.source) from None
        if problem is not None:
            if self.strict_inertia:
                raise ModelError(problem, source=self.tree.source)
            self.notes.append(f"{self.tree.source}: {problem}{_STRICT_HINT}")
        return body

    def body(self, link: str, skip: UrdfJoint | None) -> RigidBody:
        """The link's body plus every subtree below it except through `skip` (the chain's next joint) and through
        the joints that move (each of those has a body of its own)."""
        total = self.own_body(link)
        for joint in self.tree.child_joints[link]:
            if joint is not skip and joint.name not in self.moving:
                total = total + self.locked_subtree(joint, link).transformed(self.transform(joint))
        return total

    def locked_subtree(self, joint: UrdfJoint, attached_to: str) -> RigidBody:
        """The body below a joint that does not move, in the joint's child frame, moving joints held still."""
        if joint.type in _UNSUPPORTED:
            raise ModelError(
                f"joint '{joint.name}' ({joint.type}) hangs off the chain at link '{attached_to}'; a {joint.type} "
                "body is not rigidly attached, so it cannot be locked and folded in — choose a chain without it",
                source=self.tree.source,
            )
        if joint.moving:
            _unit_axis(self.tree, joint)  # a locked joint still has to be a well-formed joint
            self.locked.append(joint.name)
        return self.body(joint.child, skip=None)

    def joint(self, joint: UrdfJoint, before: Matrix) -> Joint:
        """The model's joint for a URDF joint that moves."""
        follows = self.relations.get(joint.name)
        mimic = None if follows is None else Mimic(str(follows.leader), follows.multiplier, follows.offset)
        return Joint.of(  # .of scales the (already unit) axis once more, as Joint always did: the same numbers
            name=joint.name,
            kind=_MOVING[joint.type],
            axis=_unit_axis(self.tree, joint),
            before=before,
            after=np.eye(4),
            effort_limit=joint.effort,
            mimic=mimic,
            damping=joint.damping,
            friction=joint.friction,
        )


def _moving_joints(tree: UrdfTree, path: list[UrdfJoint], base: str, relations: dict[str, _Follows]) -> set[str]:
    """The joints that move: the chain's independent ones, the joints its mimic joints follow, and every joint
    below the base that follows one of those."""
    below = set(_descendants(tree, base))
    drivers: list[str] = []
    for joint in path:
        if joint.moving and joint.name not in relations:
            drivers.append(joint.name)
    for joint in path:
        follows = relations.get(joint.name)
        if joint.moving and follows is not None and follows.leader is not None and follows.leader not in drivers:
            leader = next(j for j in tree.joints if j.name == follows.leader)
            if leader.parent not in below:
                raise ModelError(
                    f"joint '{joint.name}' on the chain follows '{leader.name}', which is not below base link '{base}'",
                    source=tree.source,
                )
            drivers.append(follows.leader)

    def driver(joint: UrdfJoint) -> str | None:
        follows = relations.get(joint.name)
        return joint.name if follows is None else follows.leader

    return {j.name for j in tree.joints if j.moving and j.parent in below and driver(j) in drivers}


def build_model(
    tree: UrdfTree, base_link: str | None = None, tip_link: str | None = None, *, strict_inertia: bool = False
) -> RobotModel:
    """The RobotModel of the chain base_link → tip_link: moving joints, folded link bodies, tip frame, branches."""
    base, tip = choose_ends(tree, base_link, tip_link)
    path = chain_path(tree, base, tip)
    _check_chain_joints(tree, path, base, tip)
    notes: list[str] = []
    relations = _mimic_relations(tree, notes)
    moving = _moving_joints(tree, path, base, relations)
    if not any(joint.name in moving for joint in path):
        raise ModelError(
            f"no moving joints between base link '{base}' and tip link '{tip}' (those on the chain "
            "follow fixed joints)",
            source=tree.source,
        )
    folding = _Folding(tree, moving, relations, strict_inertia, notes)
    joints: list[Joint] = []
    bodies: list[RigidBody] = []
    offset = np.eye(4)  # the current link's frame in the last moving link's frame (the base frame before any)
    for index, joint in enumerate(path):
        following = path[index + 1] if index + 1 < len(path) else None
        if joint.name in moving:
            joints.append(folding.joint(joint, offset @ joint.origin))
            bodies.append(folding.body(joint.child, skip=following))
            offset = np.eye(4)
        else:
            if joint.moving:
                folding.locked.append(joint.name)
            offset = offset @ folding.transform(joint)
            if joints:  # before the first moving joint everything is the fixed base
                bodies[-1] = bodies[-1] + folding.body(joint.child, skip=following).transformed(offset)
    branches = _branches(folding, base, {joint.name for joint in path})
    return RobotModel(
        joints,
        bodies,
        gravity=DEFAULT_GRAVITY,
        tip=offset,
        base_link=base,
        tip_link=tip,
        source=tree.source,
        locked_joints=tuple(folding.locked),
        branches=branches,
        strict_inertia=strict_inertia,
        warnings=tuple(notes),
    )


def _branches(folding: _Folding, base: str, on_chain: set[str]) -> tuple[Branch, ...]:
    """The moving joints off the chain, parents first, each with the moving joint whose frame it hangs in and its
    origin in that frame (through the fixed and locked joints between)."""
    tree = folding.tree
    frames: dict[str, tuple[str | None, Matrix]] = {base: (None, np.eye(4))}
    branches = []
    for link in _descendants(tree, base):
        owner, pose = frames[link]
        for joint in tree.child_joints[link]:
            if joint.name in folding.moving:
                frames[joint.child] = (joint.name, np.eye(4))
                if joint.name not in on_chain:
                    body = folding.body(joint.child, skip=None)
                    branches.append(Branch(folding.joint(joint, pose @ joint.origin), body, owner))
            else:
                frames[joint.child] = (owner, pose @ folding.transform(joint))
    return tuple(branches)
