"""The robots of bench/compute.py, each as both libraries see it: the lecture's two-link arm, a UR5 and the Franka
Panda (example-robot-data URDFs; the Panda to panda_hand with its fingers locked, in Pinocchio too), and random
chains of 6, 12, 24 and 48 joints written as URDF text, so that both libraries load the very same robot.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from machine import robots_dir  # bench/machine.py: python puts the script's folder on sys.path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import pinocchio as pin  # noqa: E402

import robot_dynamics  # noqa: E402
from robot_dynamics.model import Joint, RigidBody, RobotModel  # noqa: E402
from robot_dynamics.spatial import REVOLUTE, trans  # noqa: E402

SYNTHETIC_SIZES = (6, 12, 24, 48)


@dataclass
class Robot:
    """One robot as both libraries see it."""

    name: str
    model: RobotModel
    pin_model: pin.Model
    note: str = ""


# ====================================================================== the robots
def robot_data_dir() -> Path:
    """example-robot-data's robots/ directory (bench/machine.py finds it)."""
    found = robots_dir()
    if found is None:
        raise SystemExit("example-robot-data not found: pip install example-robot-data")
    return found


def two_link_urdf(L1: float = 0.5, L2: float = 0.4, m1: float = 3.0, m2: float = 2.0, r: float = 0.03) -> str:
    """The lecture's arm as a URDF: link frames at the proximal ends, so the centres of mass sit at +L/2."""

    def link(name: str, L: float, m: float) -> str:
        ixx, iyy = m * r * r / 2, m * (3 * r * r + L * L) / 12
        return (
            f'<link name="{name}"><inertial><origin xyz="{L / 2} 0 0"/><mass value="{m}"/>'
            f'<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{iyy}"/></inertial></link>'
        )

    return (
        '<robot name="two_link_arm"><link name="base"/>'
        + link("link1", L1, m1)
        + link("link2", L2, m2)
        + '<link name="tip"/>'
        + '<joint name="joint1" type="revolute"><parent link="base"/><child link="link1"/><axis xyz="0 0 1"/>'
        '<limit effort="100" velocity="10" lower="-10" upper="10"/></joint>'
        f'<joint name="joint2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="{L1} 0 0"/>'
        '<axis xyz="0 0 1"/><limit effort="100" velocity="10" lower="-10" upper="10"/></joint>'
        f'<joint name="tool" type="fixed"><parent link="link2"/><child link="tip"/><origin xyz="{L2} 0 0"/></joint>'
        "</robot>"
    )


def two_link_model() -> tuple[RobotModel, str]:
    """The lecture's arm from config/two_link_arm.yaml, or built directly from its DH table if the loader fails."""
    try:
        return robot_dynamics.load_model(ROOT / "config" / "two_link_arm.yaml"), "config/two_link_arm.yaml"
    except Exception as exc:  # the DH loader is being written in parallel; the bench must still run
        L, m, r = (0.5, 0.4), (3.0, 2.0), 0.03
        joints = [Joint(f"joint{i + 1}", REVOLUTE, np.array([0.0, 0.0, 1.0]), np.eye(4), trans(L[i])) for i in range(2)]
        bodies = []
        for Li, mi in zip(L, m):
            ixx, iyy = mi * r * r / 2, mi * (3 * r * r + Li * Li) / 12
            bodies.append(RigidBody(mi, np.array([-Li / 2, 0.0, 0.0]), np.diag([ixx, iyy, iyy])))
        return RobotModel(joints, bodies, gravity=(0.0, -9.81, 0.0), source="two-link (DH, built)"), f"built ({exc!r})"


def synthetic_urdf(n: int, seed: int) -> str:
    """A random serial chain of n joints (about a third prismatic), rotated origins, rotated inertial frames."""
    rng = np.random.default_rng(seed)
    parts = ['<robot name="synthetic"><link name="base"/>']
    for k in range(n):
        m = rng.uniform(0.5, 3.0)
        a, b, c = rng.uniform(0.05, 0.4, 3)  # a solid box's sides: physically valid by construction
        ixx, iyy, izz = m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12
        xyz = " ".join(f"{v:.17g}" for v in rng.uniform(-0.1, 0.1, 3))
        rpy = " ".join(f"{v:.17g}" for v in rng.uniform(-np.pi, np.pi, 3))
        parts.append(
            f'<link name="l{k}"><inertial><origin xyz="{xyz}" rpy="{rpy}"/><mass value="{m:.17g}"/>'
            f'<inertia ixx="{ixx:.17g}" ixy="0" ixz="0" iyy="{iyy:.17g}" iyz="0" izz="{izz:.17g}"/></inertial></link>'
        )
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        kind = "prismatic" if rng.random() < 0.3 else "revolute"
        parent = "base" if k == 0 else f"l{k - 1}"
        oxyz = " ".join(f"{v:.17g}" for v in rng.uniform(-0.15, 0.15, 3))
        orpy = " ".join(f"{v:.17g}" for v in rng.uniform(-np.pi, np.pi, 3))
        parts.append(
            f'<joint name="j{k}" type="{kind}"><parent link="{parent}"/><child link="l{k}"/>'
            f'<origin xyz="{oxyz}" rpy="{orpy}"/><axis xyz="{" ".join(f"{v:.17g}" for v in axis)}"/>'
            '<limit effort="100" velocity="10" lower="-10" upper="10"/></joint>'
        )
    parts.append("</robot>")
    return "".join(parts)


def pin_from_xml(xml: str) -> pin.Model:
    return pin.buildModelFromXML(xml)


def build_robots() -> list[Robot]:
    robots = []
    model, how = two_link_model()
    pm = pin_from_xml(two_link_urdf())
    pm.gravity.linear = np.array([0.0, -9.81, 0.0])
    robots.append(Robot("two-link", model, pm, how))

    data = robot_data_dir()
    ur5 = data / "ur_description" / "urdf" / "ur5_robot.urdf"
    ur5_model = robot_dynamics.load_model(ur5, tip_link="tool0")
    robots.append(Robot("UR5", ur5_model, pin.buildModelFromUrdf(str(ur5)), ur5.name))

    panda = data / "panda_description" / "urdf" / "panda.urdf"
    full = pin.buildModelFromUrdf(str(panda))
    fingers = [full.getJointId(name) for name in ("panda_finger_joint1", "panda_finger_joint2")]
    locked = pin.buildReducedModel(full, fingers, pin.neutral(full))
    panda_model = robot_dynamics.load_model(panda, tip_link="panda_hand")
    robots.append(Robot("Panda", panda_model, locked, "panda.urdf, fingers locked at 0"))

    for n in SYNTHETIC_SIZES:
        xml = synthetic_urdf(n, seed=n)
        robots.append(Robot(f"random-{n}", robot_dynamics.load_model(xml), pin_from_xml(xml), "synthetic URDF"))
    for r in robots:
        if r.model.dof != r.pin_model.nv:
            raise SystemExit(f"{r.name}: {r.model.dof} joints here but {r.pin_model.nv} in Pinocchio")
    return robots
