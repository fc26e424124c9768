"""RobotModel: a serial chain of joints and rigid bodies (parts.py), with its mimic joints and branches (linkage.py),
and the Lagrange–Euler terms of its inverse dynamics, computed by the compiled kernel (compiled.py).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robot_dynamics import reference, summary
from robot_dynamics.chain import Chain
from robot_dynamics.compiled import Compiled
from robot_dynamics.drives import Drives, checked_drives
from robot_dynamics.dynamics import fast
from robot_dynamics.errors import ModelError, StateError
from robot_dynamics.linkage import Linkage
from robot_dynamics.parts import (
    Branch,
    Friction,
    Joint,
    Mimic,
    RigidBody,
    Wrench,
    WrenchFrame,
    body_warnings,
    checked_friction,
    checked_payload,
    checked_vector,
    checked_wrench,
    inertia_tensor,
)
from robot_dynamics.spatial import PRISMATIC, REVOLUTE, Matrix, inverse_transform
from robot_dynamics.states import checked, ready1
from robot_dynamics.terms import Terms

Vector = NDArray[np.float64]
Method = Literal["fast", "explicit"]


class RobotModel:
    """A serial chain with its rigid bodies, and the Lagrange–Euler terms of its inverse dynamics.

    A model is a value: `with_gravity`, `with_payload`, `with_friction`, `with_wrench` and `with_drives` return a new
    model and leave this one as it is. The constructor builds the compiled kernels' tables (and their scratch) once.

    `joints` and `bodies` are the chain from the base to the tip (the tip frame is in the last joint's frame);
    `branches` are moving joints off it. A joint with a `mimic` follows another; the model's inputs and outputs are
    its independent joints (`joint_names`), and every term is projected onto them (linkage.py). `warnings` None:
    the bodies are checked here (a physically invalid one is a warning, or a ModelError with `strict_inertia`);
    a tuple: a loader checked them and these are its warnings.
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
        payload: RigidBody | None = None,
        friction: Friction | None = None,
        wrench: Wrench | None = None,
        branches: tuple[Branch, ...] = (),
        drives: Drives | None = None,
        strict_inertia: bool = False,
        warnings: tuple[str, ...] | None = None,
        friction_from_urdf: bool = False,
    ) -> None:
        if not joints:
            raise ModelError("the chain has no moving joints", source=source)
        if len(bodies) != len(joints):
            raise ModelError(f"{len(joints)} joints but {len(bodies)} link bodies", source=source)
        self._linkage = Linkage.of(joints, branches, source)
        all_bodies = [*bodies, *(b.body for b in branches)]
        found = body_warnings(self._linkage.joints, all_bodies, source, strict_inertia and warnings is None)
        n = self._linkage.dof
        if payload is not None:
            payload.validate("payload")
        self._source = source
        self._base_link = base_link
        self._tip_link = tip_link
        self._locked_joints = tuple(locked_joints)
        self._joints = tuple(self._linkage.joints[k] for k in self._linkage.independent)
        self._chain_joints = tuple(joints)
        self._bodies = tuple(bodies)
        self._branches = tuple(branches)
        self._tip = np.eye(4) if tip is None else np.array(tip, dtype=float)
        self._gravity = checked_vector(gravity, 3, "gravity")
        self._payload = payload if payload is not None and payload.mass > 0.0 else None  # mass 0: no payload
        f = Friction(0.0, 0.0) if friction is None else friction
        self._friction = checked_friction(f.viscous, f.coulomb, f.smoothing, n)
        w = Wrench(np.zeros(3), np.zeros(3)) if wrench is None else wrench
        self._wrench = checked_wrench(w.force, w.torque, w.frame)
        d = Drives.none(n) if drives is None else drives
        self._drives = checked_drives(n, *(getattr(d, key) for key in Drives.FIELDS), joint_names=self.joint_names)
        self._warnings = tuple(found) if warnings is None else tuple(warnings)
        self._friction_from_urdf = bool(friction_from_urdf)
        if self._payload is not None:
            all_bodies[len(joints) - 1] = all_bodies[len(joints) - 1] + self._payload.transformed(self._tip)
        self._paths = tuple(self._linkage.chains(all_bodies, self._gravity, self._tip))
        compiled = Compiled.of(self._linkage, self._paths, self._friction, self._wrench, self._drives)
        # one attribute each, not the value: the per-sample call reads self._terms, nothing more
        self._kernel, self._terms, self._mass, self._jacobian, self._pose = compiled

    # ------------------------------------------------------------------ plain facts
    @property
    def source(self) -> str:
        """Where the model came from (a file, or a placeholder in angle brackets)."""
        return self._source

    @property
    def base_link(self) -> str:
        return self._base_link

    @property
    def tip_link(self) -> str:
        return self._tip_link

    @property
    def locked_joints(self) -> tuple[str, ...]:
        """Moving joints off the chain, held at position 0 (a mimic of one: at its offset) when it was loaded."""
        return self._locked_joints

    @property
    def joints(self) -> tuple[Joint, ...]:
        """The independent joints: the model's inputs and outputs, in its order."""
        return self._joints

    @property
    def chain_joints(self) -> tuple[Joint, ...]:
        """The chain's joints from the base to the tip, mimic joints included (`joints` for a plain chain)."""
        return self._chain_joints

    @property
    def bodies(self) -> tuple[RigidBody, ...]:
        """Each chain link's own body in its frame, without the payload (one per `chain_joints`)."""
        return self._bodies

    @property
    def branches(self) -> tuple[Branch, ...]:
        """Moving joints off the chain (and the bodies they move)."""
        return self._branches

    @property
    def mimic_joints(self) -> tuple[str, ...]:
        """The joints that follow another (of the chain and of the branches)."""
        return tuple(j.name for j in self._linkage.joints if j.mimic is not None)

    @property
    def linkage(self) -> Linkage:
        """Every moving joint, which independent joint drives it, and the paths the dynamics takes."""
        return self._linkage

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
    def drives(self) -> Drives:
        return self._drives

    @property
    def warnings(self) -> tuple[str, ...]:
        """What was found suspect at load (each one line); the loaders issue them as ModelWarning."""
        return self._warnings

    @property
    def urdf_friction(self) -> tuple[Vector, Vector]:
        """(viscous, coulomb) per independent joint from the URDF's <dynamics damping friction> (Linkage.reflected)."""
        joints = self._linkage.joints
        viscous = self._linkage.reflected([j.damping for j in joints])
        return viscous, self._linkage.reflected([j.friction for j in joints], squared=False)

    @property
    def friction_from_urdf(self) -> bool:
        """Whether `friction` is the URDF's <dynamics> (with_urdf_friction), not given otherwise."""
        return self._friction_from_urdf

    @property
    def is_chain(self) -> bool:
        """A plain serial chain: no mimic joints, no branches."""
        return self._linkage.plain

    @property
    def chain(self) -> Chain:
        """The arrays the dynamics reads (read-only), payload and gravity included; a plain chain's only."""
        if not self._linkage.plain:
            raise ModelError(
                f"{self.source}: the model has mimic joints or moving branches, so it is not one serial "
                "chain (its dynamics is a tree of paths: RobotModel.paths)"
            )
        return self._paths[0]

    @property
    def paths(self) -> tuple[Chain, ...]:
        """The chains the dynamics is taken along, base to leaf (path 0 to the tip); one for a plain chain."""
        return self._paths

    @property
    def kernel(self) -> fast.Kernel | fast.TreeKernel:
        """The compiled kernels' tables and scratch, for calling `dynamics.fast` directly (a TreeKernel: tree_*)."""
        return self._kernel

    def describe(self) -> str:
        """The model in one line (summary.describe)."""
        return summary.describe(self)

    # ------------------------------------------------------------------ the same robot, configured otherwise
    def with_gravity(self, gravity: ArrayLike) -> RobotModel:
        """This model with the gravity vector g (m/s², base frame)."""
        return self._with(gravity=checked_vector(gravity, 3, "gravity"))

    def with_payload(self, mass: float, com: ArrayLike = (0, 0, 0), inertia: ArrayLike | None = None) -> RobotModel:
        """This model with a payload on the tip link: mass, centre of mass and inertia about it, in the tip frame.

        It adds to the last link's own body; it never replaces it. `inertia` is a 3x3 tensor or the six values
        (ixx, ixy, ixz, iyy, iyz, izz) in URDF's sign convention; default zero (a point mass). Mass 0: no payload.
        """
        return self._with(payload=checked_payload(mass, com, inertia))

    def with_friction(self, viscous: ArrayLike = 0.0, coulomb: ArrayLike = 0.0, smoothing: float = 1e-3) -> RobotModel:
        """This model with per-joint viscous (N·m·s/rad) and Coulomb (N·m) friction; scalars apply to every joint."""
        return self._with(friction=checked_friction(viscous, coulomb, smoothing, self.dof), friction_from_urdf=False)

    def with_urdf_friction(self, smoothing: float = 1e-3) -> RobotModel:
        """This model with the URDF's <dynamics damping friction> as its friction (`urdf_friction`): opt-in, since
        the values are often meant for a simulator."""
        viscous, coulomb = self.urdf_friction
        try:
            friction = checked_friction(viscous, coulomb, smoothing, self.dof)
        except ModelError as exc:
            raise ModelError(f"URDF <dynamics>: {exc}") from None
        return self._with(friction=friction, friction_from_urdf=True)

    def with_drives(
        self,
        drives: Drives | None = None,
        *,
        gear_ratio: ArrayLike = 1.0,
        armature: ArrayLike = 0.0,
        rotor_inertia: ArrayLike = 0.0,
        viscous: ArrayLike = 0.0,
        coulomb_positive: ArrayLike = 0.0,
        coulomb_negative: ArrayLike | None = None,
    ) -> RobotModel:
        """This model with a drive per joint (see `Drives`): a Drives value, or its fields (a scalar applies to every
        joint). Motor-side values are reflected by the gear ratio; the drive torque is the term `drive`."""
        if drives is None:
            fields = (gear_ratio, armature, rotor_inertia, viscous, coulomb_positive, coulomb_negative)
            drives = checked_drives(self.dof, *fields, joint_names=self.joint_names)
        return self._with(drives=drives)

    def with_wrench(
        self, force: ArrayLike = (0, 0, 0), torque: ArrayLike = (0, 0, 0), frame: WrenchFrame = "tip"
    ) -> RobotModel:
        """This model with the constant wrench the robot exerts at the tip (see `Wrench` for the sign convention)."""
        return self._with(wrench=checked_wrench(force, torque, frame))

    def _with(self, **changes: object) -> RobotModel:
        """A new model of the same chain, with some of its settings changed; its bodies are not checked again (this
        model's warnings are its warnings, so strict_inertia has nothing more to refuse)."""
        settings: dict[str, object] = {
            "gravity": self._gravity,
            "tip": self._tip,
            "base_link": self.base_link,
            "tip_link": self.tip_link,
            "source": self.source,
            "locked_joints": self.locked_joints,
            "payload": self._payload,
            "friction": self._friction,
            "wrench": self._wrench,
            "branches": self._branches,
            "drives": self._drives,
            "warnings": self._warnings,
            "friction_from_urdf": self._friction_from_urdf,
        }
        settings.update(changes)
        return RobotModel(list(self._chain_joints), list(self._bodies), **settings)  # type: ignore[arg-type]

    # ------------------------------------------------------------------ the terms
    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, *, method: Method = "fast") -> Terms:
        """Every term of τ = D(q) q̈ + h(q, q̇) + C(q) + τ_f + Jᵀw + τ_drive, for one state (n,) or a batch (N, n)."""
        if method == "fast":
            # `_fast_terms` inlined here: the good path pays for no second call. The compiled kernel checks types,
            # shapes and finiteness itself, so that path pays for them once.
            try:
                return Terms.of_block(self._terms(q, qd, qdd))  # type: ignore[arg-type]
            except TypeError:  # not C-contiguous float64 arrays: converted, then the same call
                converted = self._states(q, qd, qdd, finite=False)
            except StateError:
                self._states(q, qd, qdd)  # names the offending array
                raise
            return self._fast_terms(*converted)
        if method != "explicit":
            raise ModelError(f"unknown method {method!r}: use 'fast' or 'explicit'")
        return reference.terms(self, q, qd, qdd)

    def _fast_terms(self, q: Vector, qd: Vector, qdd: Vector) -> Terms:
        try:
            return Terms.of_block(self._terms(q, qd, qdd))
        except StateError:
            self._states(q, qd, qdd)  # names the offending array
            raise

    def mass_matrix(self, q: ArrayLike, *, method: Method = "fast", armature: bool = False) -> Matrix:
        """D(q), (n, n) — or (N, n, n) for a batch of configurations; `armature`: D + diag(armature + G² J_m), the
        drives' inertia added on the diagonal (the mass matrix a motor sees)."""
        D = reference.mass_matrix(self, q) if method == "explicit" else self._fast(self._mass, q)
        if armature and self._drives.active:
            n = np.arange(self.dof)
            D[..., n, n] += self._drives.reflected_armature
        return D

    def coefficients(self, q: ArrayLike) -> tuple[Matrix, Matrix, Vector]:
        """The lecture's coefficients at one configuration: D_ic (n, n), h_icd (n, n, n) and C_i (n,)."""
        return reference.coefficients(self, q)

    def tip_pose(self, q: ArrayLike) -> Matrix:
        """The tip frame's pose in the base frame, (4, 4) — or (N, 4, 4) for a batch."""
        return self._fast(self._pose, q)

    def tip_jacobian(self, q: ArrayLike) -> Matrix:
        """The tip's geometric Jacobian in the base frame, (6, n) or (N, 6, n): rows (velocity of the tip origin; ω)."""
        return self._fast(self._jacobian, q)

    def external_term(self, q: ArrayLike) -> Vector:
        """+Jᵀ w for the configured wrench, one configuration (n,) or a batch (N, n): inverse_dynamics' own numbers."""
        (q,) = self._states(q)
        zero = np.zeros_like(q)
        return Terms.of_block(self._terms(q, zero, zero)).external  # type: ignore[arg-type]

    # ------------------------------------------------------------------ internals
    def _fast(self, function: Callable[..., Matrix], q: ArrayLike) -> Matrix:
        """function(kernel, q) for a configuration or a batch, q converted and checked only if it needs to be."""
        if not ready1(q):
            (q,) = self._states(q, finite=False)
        try:
            return function(self._kernel, q)
        except StateError:
            self._states(q)  # names the problem
            raise

    def _states(self, *arrays: ArrayLike, finite: bool = True) -> list[NDArray[np.float64]]:
        """q, q̇, q̈ as C-contiguous float64, checked (states.checked)."""
        return checked(self.dof, *arrays, finite=finite)


__all__ = [
    "Branch",
    "Chain",
    "Drives",
    "Friction",
    "Joint",
    "Mimic",
    "PRISMATIC",
    "REVOLUTE",
    "RigidBody",
    "RobotModel",
    "Wrench",
    "inertia_tensor",
    "inverse_transform",
]
