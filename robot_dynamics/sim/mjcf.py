"""MuJoCo models of the robot: an MJCF export of a RobotModel, and a URDF prepared for MuJoCo's compiler.

Export. Joint k moves link k by A_k(q) = before_k · exp(Q_k q) · after_k (model.py). MuJoCo rotates a body's frame
about its joint, so MJCF body k is the frame *between* before_k and after_k: it sits at after_{k-1} · before_k in
its parent, carries a hinge (revolute) or slide (prismatic) joint along the model's axis through its origin, and
holds link k's rigid body moved into it by after_k (c' = R c + p, I' = R I Rᵀ), in principal axes. Masses, centres
of mass and inertia tensors are the model's own, so DH files (the lecture's two-link arm) simulate as URDFs do.

URDF. MuJoCo compiles a URDF once its <visual>/<collision> elements (meshes it cannot find) are gone. Joints off
the base → tip chain are made fixed at 0, as the project locks them, and static bodies are not fused (MuJoCo's
fusing of fixed links moved the Panda hand's centre of mass: gravity torques off by 0.7 N·m).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.errors import ModelError
from robot_dynamics.model import RobotModel

Matrix = NDArray[np.float64]
# MuJoCo refuses a moving body without mass or inertia (the Puma 560's first link has no mass): such a body gets
# this much, its mass on its joint's origin; torques change by ~1e-8 N·m at most.
MIN_MASS, MIN_MOMENT = 1e-9, 1e-12  # kg, kg·m²
TIP_BODY = "tip"  # the MJCF export's body at the tip frame (welded to the last link): where a payload attaches


def _numbers(values: Sequence[float] | NDArray[np.float64]) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(values))  # repr: every digit, so the export loses nothing


def quaternion(R: Matrix) -> NDArray[np.float64]:
    """The unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method: the largest pivot first)."""
    t = float(np.trace(R))
    pivots = [t, R[0, 0], R[1, 1], R[2, 2]]
    i = int(np.argmax(pivots))
    if i == 0:
        s = 2.0 * np.sqrt(1.0 + t)
        q = [s / 4, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif i == 1:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [(R[2, 1] - R[1, 2]) / s, s / 4, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif i == 2:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, s / 4, (R[1, 2] + R[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, s / 4]
    q = np.array(q)
    return q / np.linalg.norm(q)


def _place(element: ET.Element, T: Matrix) -> None:
    element.set("pos", _numbers(T[:3, 3]))
    element.set("quat", _numbers(quaternion(T[:3, :3])))


def _inertial(parent: ET.Element, mass: float, com: Matrix, inertia: Matrix) -> None:
    """<inertial> about the centre of mass, in principal axes: I = V diag(λ) Vᵀ diagonalised here, since MuJoCo's
    own diagonalisation of a fullinertia is good to ~1e-9 kg·m² only (torques off by ~1e-8 relative)."""
    moments, V = np.linalg.eigh(0.5 * (inertia + inertia.T))
    if np.linalg.det(V) < 0:
        V[:, 0] = -V[:, 0]  # a rotation, not a reflection
    ET.SubElement(
        parent,
        "inertial",
        pos=_numbers(com),
        quat=_numbers(quaternion(V)),
        mass=repr(float(mass)),
        diaginertia=_numbers(np.maximum(moments, 0.0)),
    )


def body_name(joint_name: str) -> str:
    """The MJCF body that joint `joint_name` moves."""
    return f"{joint_name}_link"


def export_mjcf(model: RobotModel, *, timestep: float = 1e-3) -> str:
    """The MJCF text of `model`: one body per link, its joint, its rigid body; gravity as the model's.

    No geoms (nothing collides) and no limits. The tip frame is a massless body `tip` welded to the last link.
    """
    root = ET.Element("mujoco", model=Path(str(model.source)).stem or "robot")
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    ET.SubElement(root, "option", timestep=repr(float(timestep)), gravity=_numbers(model.gravity))
    parent = ET.SubElement(root, "worldbody")
    previous_after = np.eye(4)
    last_after = np.eye(4)
    armature = model.drives.reflected_armature  # the drives' inertia (their friction is not simulated)
    for joint, body, rotor in zip(model.joints, model.bodies, armature):
        element = ET.SubElement(parent, "body", name=body_name(joint.name))
        _place(element, previous_after @ joint.before)
        kind = "hinge" if joint.kind_name == "revolute" else "slide"
        ET.SubElement(
            element,
            "joint",
            name=joint.name,
            type=kind,
            axis=_numbers(joint.axis),
            pos="0 0 0",
            limited="false",
            damping="0",
            armature=repr(float(rotor)),
        )
        R, p = joint.after[:3, :3], joint.after[:3, 3]
        mass, com, inertia = body.mass, R @ body.com + p, R @ body.inertia @ R.T
        if mass < MIN_MASS:
            mass, com = MIN_MASS, np.zeros(3)
        if np.linalg.eigvalsh(inertia)[0] < MIN_MOMENT:
            inertia = inertia + MIN_MOMENT * np.eye(3)
        _inertial(element, mass, com, inertia)
        parent, previous_after, last_after = element, joint.after, joint.after
    tip = ET.SubElement(parent, "body", name=TIP_BODY)
    _place(tip, last_after @ tip_offset(model))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def tip_offset(model: RobotModel) -> Matrix:
    """The tip frame in the last link's frame: T_n(0)⁻¹ · tip_pose(0), T_n(0) = Π before_k · after_k at q = 0."""
    T = np.eye(4)
    for joint in model.joints:
        T = T @ joint.before @ joint.after
    return np.linalg.solve(T, model.tip_pose(np.zeros(model.dof)))


def prepare_urdf(text: str, chain_joints: Sequence[str], source: str) -> str:
    """URDF text MuJoCo compiles to exactly the project's chain: no visuals or collisions, off-chain joints fixed at 0,
    static bodies kept apart."""
    try:
        robot = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError(f"not valid XML: {exc}", source=source) from None
    for link in robot.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    chain = set(chain_joints)
    for joint in robot.iter("joint"):
        if joint.get("type") != "fixed" and joint.get("name") not in chain:
            joint.set("type", "fixed")
            for tag in ("axis", "limit", "mimic", "dynamics", "calibration", "safety_controller"):
                for element in joint.findall(tag):
                    joint.remove(element)
    for element in robot.findall("mujoco"):
        robot.remove(element)
    extension = ET.SubElement(robot, "mujoco")
    ET.SubElement(extension, "compiler", fusestatic="false", discardvisual="true", angle="radian")
    return ET.tostring(robot, encoding="unicode")
