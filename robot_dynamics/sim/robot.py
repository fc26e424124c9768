"""The simulated robot: a MuJoCo model of the same chain as a RobotModel, stepped with joint torques.

Built from the URDF itself (MuJoCo's own parser: an independent reading of the file) or from the RobotModel's MJCF
export (any model the project loads, DH files included). Contacts, joint limits and passive forces (springs,
damping, friction loss) are off by default, so the simulated robot is exactly the rigid-body model the node knows;
a mismatch is added on purpose: an unknown payload at the tip, or every link's mass and inertia scaled.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from robot_dynamics.errors import ModelError
from robot_dynamics.model import RobotModel
from robot_dynamics.sim import mjcf
from robot_dynamics.text import one_line

Vector = NDArray[np.float64]
INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}
_OFF = (
    mujoco.mjtDisableBit.mjDSBL_CONTACT
    | mujoco.mjtDisableBit.mjDSBL_LIMIT
    | mujoco.mjtDisableBit.mjDSBL_SPRING
    | mujoco.mjtDisableBit.mjDSBL_DAMPER
    | mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
)


@dataclass(frozen=True)
class Payload:
    """A body rigidly attached at the tip frame: mass (kg), centre of mass (m) and inertia about it, tip axes."""

    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 0.05  # m: a uniform ball (MuJoCo needs an inertia with positive moments, so no point masses)

    @property
    def inertia(self) -> list[float]:
        """ixx iyy izz ixy ixz iyz about the centre of mass (MuJoCo's fullinertia order)."""
        moment = 0.4 * self.mass * self.radius**2
        return [moment, moment, moment, 0.0, 0.0, 0.0]

    def describe(self) -> str:
        where = ", ".join(f"{c:g}" for c in self.com)
        return f"payload {self.mass:g} kg (a {self.radius * 100:g} cm ball) at ({where}) m in the tip frame"


@dataclass(frozen=True)
class Mismatch:
    """What the simulated robot has that the node's model does not."""

    payload: Payload | None = None
    mass_scale: float = 1.0

    @property
    def active(self) -> bool:
        return self.payload is not None or self.mass_scale != 1.0

    def describe(self) -> str:
        parts = [self.payload.describe()] if self.payload is not None else []
        if self.mass_scale != 1.0:
            parts.append(f"every link's mass and inertia × {self.mass_scale:g}")
        return ", ".join(parts) or "none"


class SimRobot:
    """A compiled MuJoCo model and its data, addressed in the RobotModel's joint order."""

    def __init__(
        self,
        spec: mujoco.MjSpec,
        model: RobotModel,
        tip_body: str,
        *,
        source: str,
        kind: str,
        timestep: float = 1e-3,
        integrator: str = "euler",
        mismatch: Mismatch = Mismatch(),
    ) -> None:
        if integrator not in INTEGRATORS:
            raise ModelError(f"unknown integrator {integrator!r}: use one of {', '.join(INTEGRATORS)}")
        if mismatch.payload is not None:
            _attach_payload(spec, tip_body, mismatch.payload, source)
        spec.option.timestep = timestep
        spec.option.integrator = INTEGRATORS[integrator]
        spec.option.disableflags |= _OFF
        try:
            self.mj = spec.compile()
        except ValueError as exc:
            raise ModelError(f"MuJoCo does not compile it: {one_line(exc)}", source=source) from None
        if mismatch.mass_scale != 1.0:  # the compiled inertias are what mj_step reads: scaling them is the mismatch
            self.mj.body_mass[:] *= mismatch.mass_scale
            self.mj.body_inertia[:] *= mismatch.mass_scale
        self.data = mujoco.MjData(self.mj)
        self.joint_names = model.joint_names
        self.effort_limits = model.effort_limits
        self.source, self.kind, self.mismatch, self.timestep = source, kind, mismatch, timestep
        try:
            joints = [self.mj.joint(name) for name in self.joint_names]
        except KeyError as exc:
            raise ModelError(f"MuJoCo's model has no joint {exc}", source=source) from None
        self._qpos = np.array([int(j.qposadr[0]) for j in joints])
        self._dof = np.array([int(j.dofadr[0]) for j in joints])
        if self.mj.nv != len(joints):
            extra = sorted(set(self.mj.joint(i).name for i in range(self.mj.njnt)) - set(self.joint_names))
            raise ModelError(f"MuJoCo's model moves joints the chain does not: {', '.join(extra)}", source=source)
        base = model.base_link if kind == "urdf" else None
        R = np.eye(3) if base is None else self._fixed_rotation(base, source)
        self.mj.opt.gravity[:] = R @ model.gravity  # the model's gravity is in its base frame, MuJoCo's in the world

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_model(cls, model: RobotModel, **options: object) -> SimRobot:
        """The MJCF export of `model` (any source, DH files included)."""
        spec = mujoco.MjSpec.from_string(mjcf.export_mjcf(model))
        return cls(spec, model, mjcf.TIP_BODY, source=str(model.source), kind="mjcf", **options)  # type: ignore[arg-type]

    @classmethod
    def from_urdf(cls, path: str | Path, model: RobotModel, **options: object) -> SimRobot:
        """The URDF file itself, read by MuJoCo's parser; `model` (loaded from the same file) names the chain."""
        try:
            text = Path(path).read_text()
        except OSError as exc:
            raise ModelError(f"cannot read it: {exc.strerror}", source=str(path)) from None
        prepared = mjcf.prepare_urdf(text, model.joint_names, str(path))
        try:
            spec = mujoco.MjSpec.from_string(prepared)
        except ValueError as exc:
            raise ModelError(f"MuJoCo does not read it: {one_line(exc)}", source=str(path)) from None
        return cls(spec, model, model.tip_link, source=str(path), kind="urdf", **options)  # type: ignore[arg-type]

    def _fixed_rotation(self, body: str, source: str) -> NDArray[np.float64]:
        """The world rotation of a body that no chain joint moves (the URDF's base link), from MuJoCo's kinematics."""
        try:
            index = self.mj.body(body).id
        except KeyError:
            raise ModelError(f"MuJoCo's model has no body {body!r}", source=source) from None
        mujoco.mj_kinematics(self.mj, self.data)
        return self.data.xmat[index].reshape(3, 3).copy()

    def describe(self) -> str:
        what = "MuJoCo's reading of the URDF" if self.kind == "urdf" else "the model's MJCF export"
        tail = f"; mismatch: {self.mismatch.describe()}" if self.mismatch.active else ""
        return f"{Path(self.source).name} ({what}), dt = {self.timestep:g} s{tail}"

    # ------------------------------------------------------------------ state and stepping
    @property
    def time(self) -> float:
        return float(self.data.time)

    def reset(self, q: Vector, qd: Vector) -> None:
        mujoco.mj_resetData(self.mj, self.data)
        self.data.qpos[self._qpos] = q
        self.data.qvel[self._dof] = qd
        mujoco.mj_forward(self.mj, self.data)

    def state(self) -> tuple[Vector, Vector]:
        """(q, q̇) in the model's joint order (copies)."""
        return self.data.qpos[self._qpos].copy(), self.data.qvel[self._dof].copy()

    def step(self, tau: Vector) -> None:
        """One time step with joint torques τ held over it."""
        self.data.qfrc_applied[self._dof] = tau
        mujoco.mj_step(self.mj, self.data)

    def inverse(self, q: Vector, qd: Vector, qdd: Vector) -> Vector:
        """MuJoCo's inverse dynamics: the joint torques that give q̈ at (q, q̇) (mj_inverse)."""
        self.data.qpos[self._qpos] = q
        self.data.qvel[self._dof] = qd
        self.data.qacc[self._dof] = qdd
        mujoco.mj_inverse(self.mj, self.data)
        return self.data.qfrc_inverse[self._dof].copy()


def build_robot(model: RobotModel, model_path: str | Path, *, source: str = "auto", **options: object) -> SimRobot:
    """The simulated robot for `model` (loaded from `model_path`): `source` urdf, mjcf or auto (urdf for URDF files)."""
    is_urdf = Path(model_path).suffix.lower() not in (".yaml", ".yml")
    if not model.is_chain:  # MuJoCo's own reading and the export both simulate one serial chain of free joints
        raise ModelError(
            "the simulation takes a serial chain; this model has mimic joints or moving branches",
            source=str(model_path),
        )
    if source == "auto":
        source = "urdf" if is_urdf else "mjcf"
    if source == "urdf":
        if not is_urdf:
            raise ModelError(
                "a DH file has no URDF: simulate its MJCF export (--sim-model mjcf)", source=str(model_path)
            )
        return SimRobot.from_urdf(model_path, model, **options)
    if source != "mjcf":
        raise ModelError(f"unknown simulation model source {source!r}: use urdf, mjcf or auto")
    return SimRobot.from_model(model, **options)


def _attach_payload(spec: mujoco.MjSpec, tip_body: str, payload: Payload, source: str) -> None:
    tip = spec.body(tip_body)
    if tip is None:
        raise ModelError(f"MuJoCo's model has no tip body {tip_body!r} for the payload", source=source)
    body = tip.add_body(name="sim_payload")
    body.mass = payload.mass
    body.ipos = list(payload.com)
    body.fullinertia = payload.inertia
    body.explicitinertial = True
