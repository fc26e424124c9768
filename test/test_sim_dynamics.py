"""The simulated robot is the node's model: MuJoCo's mj_inverse equals RobotModel.inverse_dynamics's total
(contacts, joint limits and passive forces off), for the MJCF export (DH files) and MuJoCo's own URDF reading.

The export gives MuJoCo each inertia in principal axes and agrees to rounding; from a URDF, MuJoCo diagonalises the
full tensors itself, which it does to ~1e-9 kg·m², hence 1e-8 relative there."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")  # the simulation's one dependency (requirements.txt pins it)

from chains import random_model

import robot_dynamics
from robot_dynamics.errors import ModelError
from robot_dynamics.sim import mjcf
from robot_dynamics.sim.robot import Mismatch, Payload, SimRobot, build_robot

ROOT = Path(__file__).resolve().parent.parent
TWO_LINK = ROOT / "config" / "two_link_arm.yaml"
PUMA = ROOT / "config" / "puma560.yaml"


def panda_urdf() -> Path:
    for site in sys.path:
        path = Path(site) / "cmeel.prefix/share/example-robot-data/robots/panda_description/urdf/panda.urdf"
        if path.is_file():
            return path
    pytest.fail("panda.urdf of the example-robot-data wheel is not installed")


def states(dof: int, count: int = 25, seed: int = 3) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(count, 3, dof)) * np.array([1.5, 2.0, 5.0])[None, :, None]


EXPORT, URDF = 1e-12, 1e-8  # relative to the largest torque


def assert_same_dynamics(model: robot_dynamics.RobotModel, robot, rtol: float = EXPORT) -> None:
    samples = states(model.dof)
    # MuJoCo has the drives' armature (the export gives it) but not their motor friction: τ without that friction
    armature = model.drives.reflected_armature
    ours = np.array([(t := model.inverse_dynamics(*s)).total - t.drive + armature * s[2] for s in samples])
    theirs = np.array([robot.inverse(*s) for s in samples])
    scale = float(np.max(np.abs(ours)))
    assert scale > 1.0  # the states exercise every term
    assert np.max(np.abs(theirs - ours)) <= rtol * scale


@pytest.mark.parametrize("path", [TWO_LINK, PUMA], ids=["two_link_arm", "puma560"])
def test_mjcf_export_of_a_dh_model(path: Path) -> None:
    model = robot_dynamics.load_model(path)
    robot = build_robot(model, path)
    assert robot.kind == "mjcf" and robot.mj.nv == model.dof
    assert_same_dynamics(model, robot)


@pytest.mark.parametrize("source", ["urdf", "mjcf"])
def test_panda_from_its_urdf_and_from_the_export(source: str) -> None:
    path = panda_urdf()
    model = robot_dynamics.load_model(path, tip_link="panda_hand")
    robot = build_robot(model, path, source=source)
    assert robot.joint_names == [f"panda_joint{k}" for k in range(1, 8)] and robot.mj.nv == 7  # fingers locked
    assert_same_dynamics(model, robot, URDF if source == "urdf" else EXPORT)


@pytest.mark.parametrize("seed", range(6))
def test_mjcf_export_of_random_chains_revolute_and_prismatic(seed: int) -> None:
    rng = np.random.default_rng(seed)
    model = random_model(rng, dof=1 + seed, prismatic_share=0.4)  # random axes, joint frames, full inertias, tip
    assert_same_dynamics(model, SimRobot.from_model(model))
    payload = Payload(0.7, (0.05, -0.02, 0.1))  # at the random tip frame
    ixx, iyy, izz, ixy, ixz, iyz = payload.inertia
    robot = SimRobot.from_model(model, mismatch=Mismatch(payload))
    model = model.with_payload(payload.mass, payload.com, [ixx, ixy, ixz, iyy, iyz, izz])
    assert_same_dynamics(model, robot)


def test_gravity_of_the_model_in_any_direction() -> None:
    model = robot_dynamics.load_model(TWO_LINK, gravity=[3.0, -8.0, 1.5])
    assert_same_dynamics(model, build_robot(model, TWO_LINK))


@pytest.mark.parametrize("which", ["two_link", "panda"])
def test_the_sims_payload_sits_where_the_models_would(which: str) -> None:
    path, tip = (TWO_LINK, None) if which == "two_link" else (panda_urdf(), "panda_hand")
    payload = Payload(0.8, (0.02, -0.01, 0.05), radius=0.04)
    robot = build_robot(robot_dynamics.load_model(path, tip_link=tip), path, mismatch=Mismatch(payload))
    model = robot_dynamics.load_model(path, tip_link=tip)
    ixx, iyy, izz, ixy, ixz, iyz = payload.inertia
    model = model.with_payload(payload.mass, payload.com, [ixx, ixy, ixz, iyy, iyz, izz])
    assert_same_dynamics(model, robot, URDF if which == "panda" else EXPORT)


def test_mass_scale_scales_every_torque_but_gravity_free_of_it() -> None:
    model = robot_dynamics.load_model(TWO_LINK)
    nominal = build_robot(model, TWO_LINK)
    heavier = build_robot(model, TWO_LINK, mismatch=Mismatch(mass_scale=1.1))
    for q, qd, qdd in states(2, count=5):
        np.testing.assert_allclose(
            heavier.inverse(q, qd, qdd), 1.1 * nominal.inverse(q, qd, qdd), rtol=1e-9, atol=1e-12
        )


def test_export_is_valid_mjcf_with_the_models_joints() -> None:
    import xml.etree.ElementTree as ET

    model = robot_dynamics.load_model(TWO_LINK)
    root = ET.fromstring(mjcf.export_mjcf(model))
    joints = root.findall(".//joint")
    assert [j.get("name") for j in joints] == ["joint1", "joint2"] and {j.get("type") for j in joints} == {"hinge"}
    assert root.find("option").get("gravity") == "0.0 -9.81 0.0"
    assert not root.findall(".//geom")  # nothing to collide with


def test_a_urdf_mujoco_cannot_read_is_one_model_error(tmp_path: Path) -> None:
    model = robot_dynamics.load_model(TWO_LINK)
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/></robot")
    with pytest.raises(ModelError, match="not valid XML"):
        build_robot(model, bad)


def test_a_model_with_mimic_joints_is_not_simulated(tmp_path: Path) -> None:
    path = tmp_path / "twin.urdf"
    path.write_text(
        '<robot name="twin"><link name="a"/><link name="b"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" '
        'ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link><link name="c"><inertial><mass value="1"/><inertia '
        'ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link><joint name="j1" type="revolute">'
        '<parent link="a"/><child link="b"/><axis xyz="0 0 1"/><limit effort="1" lower="-1" upper="1" velocity="1"/>'
        '</joint><joint name="j2" type="revolute"><parent link="b"/><child link="c"/><origin xyz="0.3 0 0"/>'
        '<axis xyz="0 0 1"/><limit effort="1" lower="-1" upper="1" velocity="1"/><mimic joint="j1"/></joint></robot>'
    )
    model = robot_dynamics.load_model(path)
    with pytest.raises(robot_dynamics.ModelError, match="the simulation takes a serial chain; this model has mimic"):
        build_robot(model, path)
