"""The parts a RobotModel is made of: joints, rigid bodies, friction, a wrench.

A model is an n-joint serial chain (and branches off it). Joint k moves link k relative to link k−1 by

    A_k(q_k) = before_k · exp(Q_k q_k) · after_k,

with fixed 4x4 transforms `before_k`, `after_k` and Q_k the joint's generator about (revolute) or along (prismatic)
its unit `axis`, expressed in the frame between them. Standard DH, modified DH and URDF joints are all this form.
T_j = A_1 ⋯ A_j is link j's pose in the base frame; link j's rigid body is given in frame j.

Value types: frozen dataclasses whose fields are already numbers and float64 arrays (`RigidBody.of` and `Joint.of`
build them from lists); and the checks that turn a user's numbers into them, with one-line ModelErrors.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robot_dynamics.errors import ModelError
from robot_dynamics.spatial import REVOLUTE, Matrix

Vector = NDArray[np.float64]
WrenchFrame = Literal["tip", "base"]

# Physical validity is checked with tolerances relative to the body's own scale, so that rounding in a file (a
# cylinder's inertia written to six digits, an exporter's 1e-35 for a zero) is not called unphysical. The scale is
# the larger of the largest principal moment and the body's mass a millimetre from an axis: a point mass's inertia
# is all round-off, and relative to the tensor alone its noise would be 100 %.
_VALIDITY_RTOL = 1e-9
_TRIANGLE_RTOL = 1e-6
_SCALE_LENGTH = 1e-3  # m
# A joint's axis must be a unit vector to this tolerance (Joint.of divides by the norm, leaving ~1e-16).
_UNIT_TOLERANCE = 1e-9


@dataclass(frozen=True)
class RigidBody:
    """Mass m, centre of mass c and inertia tensor I_c about c, all in the axes of the frame the body is given in.

    The fields are a float and float64 arrays (3,) and (3, 3); `RigidBody.of` builds one from numbers and lists.
    """

    mass: float = 0.0
    com: Vector = field(default_factory=lambda: np.zeros(3))
    inertia: Matrix = field(default_factory=lambda: np.zeros((3, 3)))

    def __post_init__(self) -> None:
        if not isinstance(self.mass, numbers.Real):
            raise ModelError(f"RigidBody.mass must be a number, got {self.mass!r}")
        _require_array(self.com, (3,), "RigidBody.com", "RigidBody.of")
        _require_array(self.inertia, (3, 3), "RigidBody.inertia", "RigidBody.of")

    @classmethod
    def of(cls, mass: float = 0.0, com: ArrayLike = (0.0, 0.0, 0.0), inertia: ArrayLike | None = None) -> RigidBody:
        """A body from numbers: com three numbers, inertia a 3x3 tensor (default zero, a point mass)."""
        I = np.zeros((3, 3)) if inertia is None else np.array(inertia, dtype=float).reshape(3, 3)
        return cls(float(mass), np.array(com, dtype=float).reshape(3), I)

    def inertia_about_origin(self) -> Matrix:
        """I_o = I_c + m (|c|² 1 − c cᵀ), the parallel-axis theorem."""
        c = self.com
        return self.inertia + self.mass * (float(c @ c) * np.eye(3) - np.outer(c, c))

    def pseudo_inertia(self) -> Matrix:
        """J = [[tr(I_o)/2 · 1 − I_o, m c], [m cᵀ, m]], the lecture's 4x4 pseudo-inertia (∫ r̄ r̄ᵀ dm)."""
        I_o = self.inertia_about_origin()
        J = np.zeros((4, 4))
        J[:3, :3] = 0.5 * np.trace(I_o) * np.eye(3) - I_o
        J[:3, 3] = J[3, :3] = self.mass * self.com
        J[3, 3] = self.mass
        return J

    def transformed(self, T: Matrix) -> RigidBody:
        """The same body described in frame A, given T = pose of its frame B in A: c' = R c + p, I' = R I Rᵀ."""
        R, p = T[:3, :3], T[:3, 3]
        return RigidBody(self.mass, R @ self.com + p, R @ self.inertia @ R.T)

    def __add__(self, other: RigidBody) -> RigidBody:
        """Two bodies in one frame, rigidly joined: masses add, c is the weighted mean, inertias add about it."""
        m = self.mass + other.mass
        if m == 0.0:
            return RigidBody(0.0, np.zeros(3), self.inertia + other.inertia)
        c = (self.mass * self.com + other.mass * other.com) / m
        I_o = self.inertia_about_origin() + other.inertia_about_origin()
        return RigidBody(m, c, I_o - m * (float(c @ c) * np.eye(3) - np.outer(c, c)))

    def validate(self, where: str) -> None:
        """Raise ModelError unless the body is well-formed (`check`) and physically valid (no violation)."""
        problem = self.check(where)
        if problem is not None:
            raise ModelError(problem)

    def check(self, where: str) -> str | None:
        """Raise ModelError unless m ≥ 0, everything is finite and I_c is symmetric; return what is physically
        wrong with the body beyond round-off (one line naming `where` and the numbers), or None.

        Physically valid is the pseudo-inertia J ⪰ 0 (Wensing, Kim & Slotine 2017): equivalently the principal
        moments of I_c are ≥ 0 and satisfy the triangle inequality Ixx + Iyy ≥ Izz. Both are tested with
        tolerances relative to the body's scale (see _SCALE_LENGTH), so that round-off is not a violation.
        """
        if not (np.isfinite(self.mass) and np.all(np.isfinite(self.com)) and np.all(np.isfinite(self.inertia))):
            raise ModelError(f"{where}: mass, centre of mass and inertia must be finite numbers")
        if self.mass < 0.0:
            raise ModelError(f"{where}: negative mass {self.mass:g} kg")
        I = self.inertia
        if np.max(np.abs(I - I.T)) > _VALIDITY_RTOL * max(float(np.max(np.abs(I))), 1e-300):
            raise ModelError(f"{where}: inertia tensor is not symmetric")
        moments = np.linalg.eigvalsh(I)
        a, b, c = moments
        scale = max(float(np.max(np.abs(moments))), self.mass * _SCALE_LENGTH**2, 1e-300)
        shown = f"principal moments {a:g}, {b:g}, {c:g} kg·m²"
        if a < -_VALIDITY_RTOL * scale:
            return f"{where}: inertia not physically valid: a principal moment is negative ({a:g}; {shown})"
        if a + b < c - _TRIANGLE_RTOL * scale:
            return (
                f"{where}: inertia not physically valid: {shown} break the triangle inequality "
                f"({a:g} + {b:g} < {c:g}: the two smaller must add to at least the largest)"
            )
        return None


def body_warnings(joints: Sequence[Joint], bodies: Sequence[RigidBody], source: str, strict: bool) -> list[str]:
    """Each link's body checked (`RigidBody.check`, a ModelError naming `source`); what is physically wrong with
    them, one line each — or with `strict` a ModelError for the first."""
    found = []
    for joint, body in zip(joints, bodies):
        try:
            problem = body.check(f"body of the link moved by joint '{joint.name}'")
        except ModelError as exc:
            raise ModelError(str(exc), source=source) from None
        if problem is not None:
            if strict:
                raise ModelError(problem, source=source)
            found.append(f"{source}: {problem}; loaded as given (strict_inertia refuses it)")
    return found


@dataclass(frozen=True)
class Mimic:
    """A joint that follows another: q = multiplier · q_joint + offset (and q̇, q̈ scaled by the multiplier)."""

    joint: str  # the independent joint it follows
    multiplier: float = 1.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        for name in ("multiplier", "offset"):
            value = getattr(self, name)
            if not (isinstance(value, numbers.Real) and np.isfinite(value)):
                raise ModelError(f"mimic of joint '{self.joint}': {name} must be a finite number, got {value!r}")


@dataclass(frozen=True)
class Joint:
    """One moving joint: A(q) = before · exp(Q q) · after, Q about/along the unit `axis` in the frame between.

    `axis` is a unit float64 (3,) array and before/after are (4, 4); `Joint.of` normalises an axis of any length.
    `mimic`: the joint follows another one instead of being an input of its own. `damping` and `friction` are a
    URDF's <dynamics> values, kept as read (a model's friction uses them only when asked: with_urdf_friction).
    """

    name: str
    kind: int  # REVOLUTE or PRISMATIC
    axis: Vector
    before: Matrix
    after: Matrix
    effort_limit: float | None = None
    mimic: Mimic | None = None
    damping: float = 0.0  # URDF <dynamics damping>, N·m·s/rad or N·s/m
    friction: float = 0.0  # URDF <dynamics friction>, N·m or N

    def __post_init__(self) -> None:
        where = f"joint '{self.name}'"
        if self.mimic is not None and not isinstance(self.mimic, Mimic):
            raise ModelError(f"{where}: mimic must be a Mimic, got {self.mimic!r}")
        if self.mimic is not None and self.mimic.joint == self.name:
            raise ModelError(f"{where}: a joint cannot mimic itself")
        for name in ("damping", "friction"):
            if not (isinstance(getattr(self, name), numbers.Real) and np.isfinite(getattr(self, name))):
                raise ModelError(f"{where}: {name} must be a finite number, got {getattr(self, name)!r}")
        _require_array(self.axis, (3,), f"{where}: axis", "Joint.of")
        _require_array(self.before, (4, 4), f"{where}: before", "Joint.of")
        _require_array(self.after, (4, 4), f"{where}: after", "Joint.of")
        if not abs(float(np.linalg.norm(self.axis)) - 1.0) <= _UNIT_TOLERANCE:  # the generators assume a unit axis
            raise ModelError(f"{where}: axis {self.axis.tolist()} is not a unit vector (Joint.of normalises it)")

    @classmethod
    def of(
        cls,
        name: str,
        kind: int,
        axis: ArrayLike,
        before: ArrayLike,
        after: ArrayLike,
        effort_limit: float | None = None,
        mimic: Mimic | None = None,
        damping: float = 0.0,
        friction: float = 0.0,
    ) -> Joint:
        """A joint from numbers and lists, its axis scaled to unit length (ModelError for an axis of length 0)."""
        a = np.array(axis, dtype=float).reshape(3)
        norm = float(np.linalg.norm(a))
        if not norm > 1e-12:
            raise ModelError(f"joint '{name}': axis {a.tolist()} has no direction")
        before, after = np.array(before, dtype=float), np.array(after, dtype=float)
        return cls(name, kind, a / norm, before, after, effort_limit, mimic, float(damping), float(friction))

    @property
    def kind_name(self) -> str:
        return "revolute" if self.kind == REVOLUTE else "prismatic"


@dataclass(frozen=True)
class Branch:
    """A moving joint off the chain, with the body it moves: a gripper finger whose joint mimics a chain joint.

    `parent` names the moving joint (of the chain or of an earlier branch) whose link it hangs on; None: the base.
    `joint.before` is then given in that joint's link frame (the base frame for None).
    """

    joint: Joint
    body: RigidBody
    parent: str | None = None


@dataclass(frozen=True)
class Friction:
    """τ_f = viscous · q̇ + coulomb · tanh(q̇ / smoothing): Coulomb friction smoothed within ±smoothing of q̇ = 0."""

    viscous: Vector | float
    coulomb: Vector | float
    smoothing: float = 1e-3  # rad/s or m/s; tanh reaches 76 % of the Coulomb level at q̇ = smoothing

    @property
    def active(self) -> bool:
        """Whether any coefficient is non-zero (the compiled kernel decides per joint on its own)."""
        return bool(np.any(self.viscous) or np.any(self.coulomb))

    def table(self, n: int) -> Matrix:
        """(n, 3) rows (viscous, coulomb, smoothing) as the compiled kernel reads them; scalars apply to all joints."""
        viscous, coulomb = np.broadcast_to(self.viscous, n), np.broadcast_to(self.coulomb, n)
        return np.column_stack([viscous, coulomb, np.full(n, float(self.smoothing))])

    def torque(self, qd: Vector) -> Vector:
        """τ_f for one state (n,) or a batch (N, n)."""
        return self.viscous * qd + self.coulomb * np.tanh(qd / self.smoothing)


@dataclass(frozen=True)
class Wrench:
    """A constant wrench w = (force, torque) that the robot exerts on its environment at the tip frame's origin.

    Expressed in the tip frame (it turns with the tool) or the base frame. The joint torque needed to hold it is
    +Jᵀ w, J the tip's geometric Jacobian (linear rows first) in the same frame as w. Equivalently the environment
    pushes back with −w, and the equation of motion is D q̈ + h + C = τ + Jᵀ(−w).
    """

    force: Vector
    torque: Vector
    frame: WrenchFrame = "tip"

    @property
    def active(self) -> bool:
        return bool(np.any(self.force) or np.any(self.torque))

    def vector(self) -> Vector:
        """(7,) = (force, torque, 1.0 if in the tip frame else 0.0), as the compiled kernel reads it."""
        in_tip = 1.0 if self.frame == "tip" else 0.0
        return np.concatenate([np.ravel(self.force), np.ravel(self.torque), [in_tip]]).astype(np.float64)

    def on_base(self, tip_rotation: Matrix) -> Vector:
        """w = (force, torque) in the base frame, given the tip's rotation R (one (3, 3) or a batch (N, 3, 3))."""
        w = np.concatenate([self.force, self.torque])
        if self.frame == "base":
            return w
        return np.concatenate([tip_rotation @ self.force, tip_rotation @ self.torque], axis=-1)


# ---------------------------------------------------------------------------------------------- checked numbers
def checked_scalar(value: object, name: str) -> float:
    """A finite number."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ModelError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(x):
        raise ModelError(f"{name} must be finite, got {x}")
    return x


def checked_vector(value: ArrayLike, size: int, name: str) -> Vector:
    """`size` finite numbers, as a new float64 array."""
    try:
        v = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"{name} must be a list of {size} numbers, got {value!r}") from None
    if v.shape != (size,):
        raise ModelError(f"{name} must be a list of {size} numbers, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ModelError(f"{name} must be finite, got {v.tolist()}")
    return v


def _require_array(value: object, shape: tuple[int, ...], name: str, builder: str) -> None:
    """ModelError unless value is a float64 array of this shape (a field of a value type: no conversion here)."""
    if not (isinstance(value, np.ndarray) and value.dtype == np.float64 and value.shape == shape):
        raise ModelError(f"{name} must be a float64 array of shape {shape} ({builder} converts numbers and lists)")


def checked_friction(viscous: ArrayLike, coulomb: ArrayLike, smoothing: object, n: int) -> Friction:
    """Friction for n joints, checked: coefficients ≥ 0 (a scalar for every joint, or one per joint), smoothing > 0."""
    v = checked_per_joint(viscous, n, "friction.viscous")
    c = checked_per_joint(coulomb, n, "friction.coulomb")
    if np.any(v < 0) or np.any(c < 0):
        raise ModelError("friction coefficients must be ≥ 0")
    s = checked_scalar(smoothing, "friction.smoothing")
    if not s > 0.0:
        raise ModelError(f"friction.smoothing must be > 0, got {s:g}")
    return Friction(v, c, s)


def checked_payload(mass: object, com: ArrayLike, inertia: ArrayLike | None) -> RigidBody:
    """A payload, checked: mass and centre of mass finite numbers, inertia a tensor or URDF's six values (None:
    zero, a point mass), the body physically valid."""
    I = np.zeros((3, 3)) if inertia is None else inertia_tensor(inertia, "payload.inertia")
    body = RigidBody(checked_scalar(mass, "payload.mass"), checked_vector(com, 3, "payload.com"), I)
    body.validate("payload")
    return body


def checked_wrench(force: ArrayLike, torque: ArrayLike, frame: object) -> Wrench:
    """A Wrench, checked: force and torque three finite numbers each, frame 'tip' or 'base'."""
    if frame not in ("tip", "base"):
        raise ModelError(f"wrench.frame must be 'tip' or 'base', got {frame!r}")
    force, torque = checked_vector(force, 3, "wrench.force"), checked_vector(torque, 3, "wrench.torque")
    return Wrench(force, torque, frame)  # type: ignore[arg-type]


def checked_per_joint(value: ArrayLike, n: int, name: str) -> Vector:
    """A scalar for every joint, or one value per joint."""
    if np.ndim(value) == 0:
        return np.full(n, checked_scalar(value, name))
    return checked_vector(value, n, name)


def inertia_tensor(value: ArrayLike, name: str) -> Matrix:
    """A 3x3 tensor, or URDF's six (ixx, ixy, ixz, iyy, iyz, izz) — the tensor's own elements, signs as written."""
    wanted = f"{name} must be six numbers (ixx, ixy, ixz, iyy, iyz, izz) or a 3x3 matrix"
    try:
        v = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"{wanted}, got {value!r}") from None
    if v.shape == (6,):
        ixx, ixy, ixz, iyy, iyz, izz = v
        v = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    if v.shape != (3, 3):
        raise ModelError(f"{wanted}, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ModelError(f"{name} must be finite")
    return v


__all__ = [
    "Branch",
    "Friction",
    "Joint",
    "Mimic",
    "RigidBody",
    "Wrench",
    "WrenchFrame",
    "body_warnings",
    "checked_friction",
    "checked_payload",
    "checked_per_joint",
    "checked_scalar",
    "checked_vector",
    "checked_wrench",
    "inertia_tensor",
]
