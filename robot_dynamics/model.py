"""RobotModel and its plain data: joints, rigid bodies, payload, friction, external wrench.

A model is an n-joint serial chain. Joint k moves link k relative to link k−1 by

    A_k(q_k) = before_k · exp(Q_k q_k) · after_k,

with fixed 4x4 transforms `before_k`, `after_k` and Q_k the joint's generator about (revolute) or along (prismatic)
its unit `axis`, expressed in the frame between them. Standard DH, modified DH and URDF joints are all this form.
T_j = A_1 ⋯ A_j is link j's pose in the base frame; link j's rigid body is given in frame j.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robot_dynamics.chain import Chain
from robot_dynamics.dynamics import explicit, fast
from robot_dynamics.errors import ModelError, StateError
from robot_dynamics.spatial import PRISMATIC, REVOLUTE, Matrix, inverse_transform

Vector = NDArray[np.float64]
Method = Literal["fast", "explicit"]
WrenchFrame = Literal["tip", "base"]

# Physical validity is checked with a tolerance relative to the body's own scale, so that rounding in a file
# (a cylinder's inertia written to six digits) is not called unphysical.
_VALIDITY_RTOL = 1e-9


@dataclass(frozen=True)
class RigidBody:
    """Mass m, centre of mass c and inertia tensor I_c about c, all in the axes of the frame the body is given in."""

    mass: float = 0.0
    com: Vector = field(default_factory=lambda: np.zeros(3))
    inertia: Matrix = field(default_factory=lambda: np.zeros((3, 3)))

    def __post_init__(self) -> None:
        object.__setattr__(self, "com", np.array(self.com, dtype=float).reshape(3))
        object.__setattr__(self, "inertia", np.array(self.inertia, dtype=float).reshape(3, 3))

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
        """Raise ModelError unless m ≥ 0, everything is finite, I_c is symmetric and the pseudo-inertia J ⪰ 0.

        J ⪰ 0 is the full condition for a physically realisable body (Wensing, Kim & Slotine 2017): it implies
        I_c ⪰ 0 and the triangle inequalities Ixx + Iyy ≥ Izz of the principal moments.
        """
        if not (np.isfinite(self.mass) and np.all(np.isfinite(self.com)) and np.all(np.isfinite(self.inertia))):
            raise ModelError(f"{where}: mass, centre of mass and inertia must be finite numbers")
        if self.mass < 0.0:
            raise ModelError(f"{where}: negative mass {self.mass:g} kg")
        I = self.inertia
        scale = max(float(np.max(np.abs(I))), 1e-300)
        if np.max(np.abs(I - I.T)) > _VALIDITY_RTOL * scale:
            raise ModelError(f"{where}: inertia tensor is not symmetric")
        moments = np.linalg.eigvalsh(I)
        if moments[0] < -_VALIDITY_RTOL * scale:
            raise ModelError(f"{where}: inertia not physically valid: a principal moment is negative ({moments[0]:g})")
        a, b, c = moments
        if a + b < c - 1e-6 * scale:
            raise ModelError(
                f"{where}: inertia not physically valid: principal moments {a:g}, {b:g}, {c:g} break the triangle "
                "inequality (the two smaller must add to at least the largest)"
            )


@dataclass(frozen=True)
class Joint:
    """One moving joint: A(q) = before · exp(Q q) · after, Q about/along the unit `axis` in the frame between."""

    name: str
    kind: int  # REVOLUTE or PRISMATIC
    axis: Vector
    before: Matrix
    after: Matrix
    effort_limit: float | None = None

    def __post_init__(self) -> None:
        axis = np.array(self.axis, dtype=float).reshape(3)
        norm = float(np.linalg.norm(axis))
        if not norm > 1e-12:
            raise ModelError(f"joint '{self.name}': axis {axis.tolist()} has no direction")
        object.__setattr__(self, "axis", axis / norm)  # the generators assume a unit axis

    @property
    def kind_name(self) -> str:
        return "revolute" if self.kind == REVOLUTE else "prismatic"


@dataclass(frozen=True)
class Friction:
    """τ_f = viscous · q̇ + coulomb · tanh(q̇ / smoothing): Coulomb friction smoothed within ±smoothing of q̇ = 0."""

    viscous: Vector
    coulomb: Vector
    smoothing: float = 1e-3  # rad/s or m/s; tanh reaches 76 % of the Coulomb level at q̇ = smoothing

    active: bool = field(init=False)  # decided once: the 1 kHz path must not re-scan the coefficients

    def __post_init__(self) -> None:
        object.__setattr__(self, "active", bool(np.any(self.viscous) or np.any(self.coulomb)))

    def table(self, n: int) -> Matrix:
        """(n, 3) rows (viscous, coulomb, smoothing), as the compiled kernel reads them (scalars apply to every joint)."""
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
    active: bool = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "active", bool(np.any(self.force) or np.any(self.torque)))

    def vector(self) -> Vector:
        """(7,) = (force, torque, 1.0 if in the tip frame else 0.0), as the compiled kernel reads it."""
        return np.concatenate([np.ravel(self.force), np.ravel(self.torque), [1.0 if self.frame == "tip" else 0.0]]).astype(np.float64)

    def on_base(self, tip_rotation: Matrix) -> Vector:
        """w = (force, torque) in the base frame, given the tip's rotation R (one (3, 3) or a batch (N, 3, 3))."""
        w = np.concatenate([self.force, self.torque])
        if self.frame == "base":
            return w
        return np.concatenate([tip_rotation @ self.force, tip_rotation @ self.torque], axis=-1)


@dataclass(slots=True)  # not frozen: a frozen dataclass's __init__ costs ~1 µs, a tenth of a 1 kHz sample's work
class Terms:
    """The model's terms for one state (arrays of shape (n,)) or a batch (N, n); `total` is their sum.

    τ = D(q) q̈ + h(q, q̇) + C(q) + τ_f + Jᵀ w; leave `total` out and it is added up here.
    """

    inertia: Vector  # D(q) q̈
    coriolis: Vector  # h(q, q̇)
    gravity: Vector  # C(q)
    friction: Vector  # τ_f(q̇)
    external: Vector  # +Jᵀ w
    total: Vector = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        if self.total is None:
            self.total = self.inertia + self.coriolis + self.gravity + self.friction + self.external


class RobotModel:
    """A serial chain with its rigid bodies, and the Lagrange–Euler terms of its inverse dynamics.

    Gravity, payload, friction and the external wrench can be changed at any time; the chain's geometry and
    bodies are fixed at load time.
    """

    def __init__(
        self,
        joints: list[Joint],
        bodies: list[RigidBody],
        *,
        gravity: ArrayLike = (0.0, 0.0, -9.81),
        tip: Matrix | None = None,
        base_link: str = "base",
        tip_link: str = "tip",
        source: str = "<model>",
        locked_joints: tuple[str, ...] = (),
    ) -> None:
        if not joints:
            raise ModelError("the chain has no moving joints", source=source)
        if len(bodies) != len(joints):
            raise ModelError(f"{len(joints)} joints but {len(bodies)} link bodies", source=source)
        names = [j.name for j in joints]
        if len(set(names)) != len(names):
            raise ModelError(f"duplicate joint names in {names}", source=source)
        for joint, body in zip(joints, bodies):
            body.validate(f"{source}: body of the link moved by joint '{joint.name}'")
        self.source = source
        self.base_link = base_link
        self.tip_link = tip_link
        self.locked_joints = tuple(locked_joints)
        self._joints = tuple(joints)
        self._bodies = tuple(bodies)
        self._tip = np.eye(4) if tip is None else np.array(tip, dtype=float)
        n = len(joints)
        self._gravity = np.zeros(3)
        self._payload: RigidBody | None = None
        self._friction = Friction(np.zeros(n), np.zeros(n))
        self._wrench = Wrench(np.zeros(3), np.zeros(3))
        self._loads_cache: tuple[Chain, Friction, Wrench, Vector] | None = None
        self.set_gravity(gravity)
        self._chain = self._build_chain()

    # ------------------------------------------------------------------ plain facts
    @property
    def joints(self) -> tuple[Joint, ...]:
        return self._joints

    @property
    def bodies(self) -> tuple[RigidBody, ...]:
        """Each link's own body in its frame, without the payload."""
        return self._bodies

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self._joints]

    @property
    def dof(self) -> int:
        return len(self._joints)

    @property
    def effort_limits(self) -> Vector:
        """Per-joint |τ| limits (URDF `<limit effort>`); inf where none is given."""
        return np.array([np.inf if j.effort_limit is None else j.effort_limit for j in self._joints])

    @property
    def gravity(self) -> Vector:
        return self._gravity.copy()

    @property
    def payload(self) -> RigidBody | None:
        return self._payload

    @property
    def friction(self) -> Friction:
        return self._friction

    @property
    def wrench(self) -> Wrench:
        return self._wrench

    @property
    def chain(self) -> Chain:
        return self._chain

    def describe(self) -> str:
        """The model in one line."""
        kinds = "".join("R" if j.kind == REVOLUTE else "P" for j in self._joints)
        extra = []
        if self._payload is not None and self._payload.mass > 0:
            extra.append(f"payload {self._payload.mass:g} kg")
        if self._friction.active:
            extra.append("friction")
        if self._wrench.active:
            extra.append(f"wrench ({self._wrench.frame} frame)")
        if self.locked_joints:
            extra.append(f"locked {','.join(self.locked_joints)}")
        g = ", ".join(f"{v:g}" for v in self._gravity)
        tail = f"; {'; '.join(extra)}" if extra else ""
        return f"{self.source}: {self.dof}-DoF {kinds} chain {self.base_link} → {self.tip_link}, g = ({g}){tail}"

    # ------------------------------------------------------------------ configuration without reloading
    def set_gravity(self, gravity: ArrayLike) -> None:
        """Set the gravity vector (m/s², base frame)."""
        g = _vector(gravity, 3, "gravity")
        self._gravity = g
        if hasattr(self, "_chain"):
            self._chain = replace(self._chain, gravity=g.copy())

    def set_payload(self, mass: float, com: ArrayLike = (0.0, 0.0, 0.0), inertia: ArrayLike | None = None) -> None:
        """Attach a payload to the tip link: mass, centre of mass and inertia about it, in the tip frame.

        It adds to the last link's own body; it never replaces it. `inertia` is a 3x3 tensor or the six values
        (ixx, ixy, ixz, iyy, iyz, izz) in URDF's sign convention; default zero (a point mass).
        """
        I = np.zeros((3, 3)) if inertia is None else inertia_tensor(inertia, "payload.inertia")
        body = RigidBody(_scalar(mass, "payload.mass"), _vector(com, 3, "payload.com"), I)
        body.validate("payload")
        self._payload = body
        self._chain = self._build_chain()

    def clear_payload(self) -> None:
        """Remove the payload."""
        self._payload = None
        self._chain = self._build_chain()

    def set_friction(self, viscous: ArrayLike = 0.0, coulomb: ArrayLike = 0.0, smoothing: float = 1e-3) -> None:
        """Per-joint viscous (N·m·s/rad) and Coulomb (N·m) friction; scalars apply to every joint."""
        n = self.dof
        v = _per_joint(viscous, n, "friction.viscous")
        c = _per_joint(coulomb, n, "friction.coulomb")
        if np.any(v < 0) or np.any(c < 0):
            raise ModelError("friction coefficients must be ≥ 0")
        s = _scalar(smoothing, "friction.smoothing")
        if not s > 0.0:
            raise ModelError(f"friction.smoothing must be > 0, got {s:g}")
        self._friction = Friction(v, c, s)

    def set_wrench(self, force: ArrayLike = (0, 0, 0), torque: ArrayLike = (0, 0, 0), frame: WrenchFrame = "tip") -> None:
        """Set the constant wrench the robot exerts at the tip (see `Wrench` for the sign convention)."""
        if frame not in ("tip", "base"):
            raise ModelError(f"wrench.frame must be 'tip' or 'base', got {frame!r}")
        self._wrench = Wrench(_vector(force, 3, "wrench.force"), _vector(torque, 3, "wrench.torque"), frame)

    # ------------------------------------------------------------------ the terms
    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, *, method: Method = "fast") -> Terms:
        """Every term of τ = D(q) q̈ + h(q, q̇) + C(q) + τ_f + Jᵀw, for one state (n,) or a batch (N, n)."""
        if method == "fast":
            q, qd, qdd = self._states(q, qd, qdd, finite=False)
            try:  # the compiled kernel checks finiteness itself, so the good path pays for it once
                terms = fast.feedforward_terms(self._chain, q, qd, qdd, self._loads())
            except StateError:
                self._states(q, qd, qdd)  # names the offending array
                raise
            return Terms(*terms)
        if method != "explicit":
            raise ModelError(f"unknown method {method!r}: use 'fast' or 'explicit'")
        # The reference: the lecture's sums, numpy's friction and Jᵀw from the Jacobian, added up in Terms.
        q, qd, qdd = self._states(q, qd, qdd)
        inertia, coriolis, gravity = explicit.lagrange_terms(self._chain, q, qd, qdd)
        friction = self._friction.torque(qd) if self._friction.active else np.zeros(q.shape)
        external = self._jacobian_external_term(q) if self._wrench.active else np.zeros(q.shape)
        return Terms(inertia, coriolis, gravity, friction, external)

    def mass_matrix(self, q: ArrayLike, *, method: Method = "fast") -> Matrix:
        """D(q), (n, n) — or (N, n, n) for a batch of configurations."""
        (q,) = self._states(q)
        if method == "explicit":
            return explicit.mass_matrix(self._chain, q)
        return fast.mass_matrix(self._chain, q)

    def coefficients(self, q: ArrayLike) -> tuple[Matrix, Matrix, Vector]:
        """The lecture's coefficients at one configuration: D_ic (n, n), h_icd (n, n, n) and C_i (n,)."""
        (q,) = self._states(q)
        if q.ndim != 1:
            raise StateError(f"coefficients takes one configuration of shape ({self.dof},), got {q.shape}")
        return explicit.coefficients(self._chain, q)

    def tip_pose(self, q: ArrayLike) -> Matrix:
        """The tip frame's pose in the base frame, (4, 4) — or (N, 4, 4) for a batch."""
        (q,) = self._states(q)
        return fast.tip_pose(self._chain, q)

    def tip_jacobian(self, q: ArrayLike) -> Matrix:
        """The tip's geometric Jacobian in the base frame, (6, n) or (N, 6, n): rows (velocity of the tip origin; ω)."""
        (q,) = self._states(q)
        return fast.tip_jacobian(self._chain, q)

    def external_term(self, q: ArrayLike) -> Vector:
        """+Jᵀ w for the configured wrench, one configuration (n,) or a batch (N, n): inverse_dynamics' own numbers."""
        (q,) = self._states(q)
        zero = np.zeros_like(q)
        return fast.feedforward_terms(self._chain, q, zero, zero, self._loads())[4]

    def _jacobian_external_term(self, q: Vector) -> Vector:
        """+Jᵀ w for checked configurations; w turned into the base frame first when it is given in the tip frame."""
        J = fast.tip_jacobian(self._chain, q)
        R = fast.tip_pose(self._chain, q)[..., :3, :3] if self._wrench.frame == "tip" else None
        w = self._wrench.on_base(R)
        return np.einsum("...ij,...i->...j", J, w)

    # ------------------------------------------------------------------ internals
    def _loads(self) -> Vector:
        """fast.feedforward_loads for the current chain, friction and wrench: built once for each combination of them (every
        setter replaces one of the three objects, so identity tells whether the cached vector still describes them)."""
        c = self._loads_cache
        if c is None or c[0] is not self._chain or c[1] is not self._friction or c[2] is not self._wrench:
            loads = fast.feedforward_loads(self._chain, self._friction.table(self.dof), self._wrench.vector())
            c = self._loads_cache = (self._chain, self._friction, self._wrench, loads)
        return c[3]

    def _build_chain(self) -> Chain:
        bodies = list(self._bodies)
        if self._payload is not None:
            bodies[-1] = bodies[-1] + self._payload.transformed(self._tip)
        return Chain(
            kinds=np.array([j.kind for j in self._joints], dtype=np.int64),
            axes=np.array([j.axis for j in self._joints], dtype=float),
            before=np.array([j.before for j in self._joints], dtype=float),
            after=np.array([j.after for j in self._joints], dtype=float),
            pseudo_inertia=np.array([b.pseudo_inertia() for b in bodies]),
            mass=np.array([b.mass for b in bodies]),
            com=np.array([b.com for b in bodies]),
            gravity=self._gravity.copy(),
            tip=self._tip.copy(),
        )

    def _states(self, *arrays: ArrayLike, finite: bool = True) -> list[NDArray[np.float64]]:
        """Check that q, q̇, q̈ share a shape (n,) or (N, n) (and, if `finite`, hold no NaN/Inf); C-contiguous floats."""
        if not finite and _ready(arrays, self.dof):
            return list(arrays)  # type: ignore[arg-type]
        out = []
        for name, a in zip(("q", "qd", "qdd"), arrays):
            try:
                x = np.ascontiguousarray(a, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise StateError(f"{name} is not an array of numbers: {exc}") from None
            if x.ndim not in (1, 2) or x.shape[-1] != self.dof:
                raise StateError(f"{name} must have shape ({self.dof},) or (N, {self.dof}), got {x.shape}")
            if out and x.shape != out[0].shape:
                raise StateError(f"{name} has shape {x.shape} but q has {out[0].shape}")
            if finite and not np.isfinite(x).all():
                raise StateError(f"{name} contains NaN or Inf")
            out.append(x)
        return out


def _ready(arrays: tuple[ArrayLike, ...], dof: int) -> bool:
    """True when every array is already a C-contiguous float64 ndarray of one shape (n,) or (N, n): nothing to do."""
    first = arrays[0]
    if type(first) is not np.ndarray or first.ndim not in (1, 2) or first.shape[-1] != dof:
        return False
    return all(
        type(a) is np.ndarray and a.dtype == np.float64 and a.flags.c_contiguous and a.shape == first.shape
        for a in arrays
    )


def _scalar(value: object, name: str) -> float:
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ModelError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(x):
        raise ModelError(f"{name} must be finite, got {x}")
    return x


def _vector(value: ArrayLike, size: int, name: str) -> Vector:
    try:
        v = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"{name} must be a list of {size} numbers, got {value!r}") from None
    if v.shape != (size,):
        raise ModelError(f"{name} must be a list of {size} numbers, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ModelError(f"{name} must be finite, got {v.tolist()}")
    return v


def _per_joint(value: ArrayLike, n: int, name: str) -> Vector:
    """A scalar for every joint, or one value per joint."""
    if np.ndim(value) == 0:
        return np.full(n, _scalar(value, name))
    return _vector(value, n, name)


def inertia_tensor(value: ArrayLike, name: str) -> Matrix:
    """A 3x3 tensor, or URDF's six (ixx, ixy, ixz, iyy, iyz, izz) — the tensor's own elements, signs as written."""
    try:
        v = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"{name} must be six numbers (ixx, ixy, ixz, iyy, iyz, izz) or a 3x3 matrix, got {value!r}") from None
    if v.shape == (6,):
        ixx, ixy, ixz, iyy, iyz, izz = v
        v = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    if v.shape != (3, 3):
        raise ModelError(f"{name} must be six numbers (ixx, ixy, ixz, iyy, iyz, izz) or a 3x3 matrix, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ModelError(f"{name} must be finite")
    return v


__all__ = [
    "Chain",
    "Friction",
    "Joint",
    "PRISMATIC",
    "REVOLUTE",
    "RigidBody",
    "RobotModel",
    "Terms",
    "Wrench",
    "inverse_transform",
]
