"""Drive files (sources/drives.py): a URDF's motors and gearboxes from a small YAML beside it, and every bad file."""

from __future__ import annotations

import numpy as np
import pytest

import robot_dynamics
from robot_dynamics import ModelError

INERTIAL = '<inertial>{}<mass value="{}"/><inertia ixx="{}" ixy="0" ixz="0" iyy="{}" iyz="0" izz="{}"/></inertial>'
URDF = f"""<robot name="arm">
  <link name="base"/>
  <link name="l1">{INERTIAL.format("", 2, 0.1, 0.1, 0.1)}</link>
  <link name="l2">{INERTIAL.format('<origin xyz="0.2 0 0"/>', 1, 0.01, 0.02, 0.02)}</link>
  <link name="l3">{INERTIAL.format("", 0.1, 0.001, 0.001, 0.001)}</link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/></joint>
  <joint name="elbow" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 1 0"/></joint>
  <joint name="twin" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.4 0 0"/><axis xyz="0 1 0"/>
    <mimic joint="elbow" multiplier="-1"/></joint>
</robot>
"""


@pytest.fixture
def arm(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(URDF)
    return path


def drive_file(tmp_path, text: str | bytes):
    path = tmp_path / "drives.yaml"
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return path


def test_a_drive_file_gives_the_urdf_its_drives(tmp_path, arm):
    path = drive_file(
        tmp_path,
        """# the arm's motors
drives:
  shoulder: {gear_ratio: -100, rotor_inertia: 2e-4, viscous: 1.0e-3, coulomb: [0.3, 0.4]}
  elbow:
    armature: 0.05
    coulomb: 0.2
""",
    )
    model = robot_dynamics.load_model(arm, drives=path)
    bare = robot_dynamics.load_model(arm)
    assert not bare.drives.active and model.drives.active and "drives" in model.describe()
    d = model.drives
    assert d.gear_ratio.tolist() == [-100.0, 1.0] and d.rotor_inertia.tolist() == [2e-4, 0.0]
    assert d.reflected_armature.tolist() == pytest.approx([2.0, 0.05])
    assert d.coulomb_positive.tolist() == [0.3, 0.2] and d.coulomb_negative.tolist() == [0.4, 0.2]
    q, qd, qdd = np.array([0.1, 0.2]), np.array([-0.5, 0.7]), np.array([1.0, -2.0])
    drive = model.inverse_dynamics(q, qd, qdd).drive
    np.testing.assert_allclose(
        drive,
        [2.0 * 1.0 + 1e4 * 1e-3 * -0.5 + 100 * 0.4 * np.tanh(-500.0), 0.05 * -2.0 + 0.2 * np.tanh(700.0)],
        rtol=1e-14,
    )
    base = bare.inverse_dynamics(q, qd, qdd)
    terms = model.inverse_dynamics(q, qd, qdd)
    for name in ("inertia", "coriolis", "gravity"):  # the rigid-body terms are the lecture's, untouched
        np.testing.assert_array_equal(getattr(terms, name), getattr(base, name))
    np.testing.assert_allclose(terms.total, base.total + drive, rtol=1e-14)


def test_a_drive_file_replaces_a_dh_files_drives_joint_by_joint(tmp_path):
    path = drive_file(tmp_path, "drives:\n  joint6: {gear_ratio: 10, rotor_inertia: 1.0e-3}\n")
    puma = robot_dynamics.load_model("config/puma560.yaml")
    replaced = robot_dynamics.load_model("config/puma560.yaml", drives=path)
    assert replaced.drives.gear_ratio.tolist() == [*puma.drives.gear_ratio[:5].tolist(), 10.0]
    assert replaced.drives.viscous[5] == puma.drives.viscous[5]  # a field the file does not give: kept
    assert replaced.drives.reflected_armature[5] == pytest.approx(0.1)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("drives:\n  shoulder: {armature: -0.1}\n", r"drive.armature must be ≥ 0, got -0.1 for joint 'shoulder'"),
        ("drives:\n  elbow: {gear_ratio: 0}\n", r"drive.gear_ratio must not be 0 \(joint 'elbow'\)"),
        (
            "drives:\n  elbow: {coulomb: [0.1, 0.2, 0.3]}\n",
            r"drives.elbow.coulomb must be one number or two \[moving \+, moving −\], got 3",
        ),
        ("drives:\n  elbow: {coulomb: [0.1, -0.2]}\n", r"coulomb_negative must be ≥ 0, got -0.2 for joint 'elbow'"),
        ("drives:\n  elbow: {gearing: 3}\n", r"drives.elbow: unknown field 'gearing' \(allowed: gear_ratio,"),
        ("drives:\n  elbow: {viscous: lots}\n", r"drives.elbow.viscous must be a number, got 'lots'"),
        ("drives:\n  elbow: {viscous: .inf}\n", r"drives.elbow.viscous must be finite"),
        ("drives:\n  elbow: 5\n", r"drives.elbow must be a mapping of gear_ratio, rotor_inertia"),
        ("drives:\n  elbo: {armature: 1}\n", r"drives.elbo: the model has no joint 'elbo'; did you mean 'elbow'\?"),
        (
            "drives:\n  twin: {armature: 1}\n",
            r"drives.twin: it is a mimic joint: give the drive of the joint it "
            r"follows",
        ),
        ("drives: [shoulder]\n", r"a drive file is one mapping 'drives:' of joint name → its drive"),
        ("motors:\n  elbow: {armature: 1}\n", r"a drive file is one mapping 'drives:'"),
        ("drives:\n  elbow: {armature: [1\n", r"not valid YAML at line 3, the end of the file: expected ','"),
        ("drives:\n  elbow: {armature: [1}\n  shoulder: {}\n", r"not valid YAML at line 2: expected ','"),
        (b"drives:\n  elbow: {viscous: 0.1} # caf\xe9\n", r"not UTF-8 text: byte 0xe9 on line 2"),  # Latin-1
    ],
)
def test_a_bad_drive_file_is_one_line_naming_the_file(tmp_path, arm, text, message):
    path = drive_file(tmp_path, text)
    with pytest.raises(ModelError, match=message) as info:
        robot_dynamics.load_model(arm, drives=path)
    assert str(info.value).startswith(f"{path}: ") and "\n" not in str(info.value), str(info.value)


def test_a_missing_drive_file(tmp_path, arm):
    with pytest.raises(ModelError, match=r"nowhere.yaml: cannot read the drive file: No such file"):
        robot_dynamics.load_model(arm, drives=tmp_path / "nowhere.yaml")
