"""DH files: both conventions, prismatic joints, primitives, expressions, and every kind of bad file."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

import robot_dynamics
from robot_dynamics import ModelError
from robot_dynamics.sources.dh import primitive_inertia


def write(tmp_path: Path, text: str, name: str = "robot.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


TWO_LINK_MODIFIED = """
    convention: modified
    parameters: {L1: 0.5, L2: 0.4, m1: 3.0, m2: 2.0, r: 0.03}
    gravity: [0, -9.81, 0]
    joints:
      - {name: joint1, type: revolute, a: 0, alpha: 0,
         link: {mass: m1, com: [L1/2, 0, 0], cylinder: {length: L1, radius: r, axis: x}}}
      - {name: joint2, type: revolute, a: L1, alpha: 0,
         link: {mass: m2, com: [L2/2, 0, 0], cylinder: {length: L2, radius: r, axis: x}}}
"""


def test_modified_dh_with_proximal_frames_gives_the_same_torques_as_the_lecture_standard_dh(tmp_path):
    standard = robot_dynamics.load_model(robot_dynamics.default_model_path())
    modified = robot_dynamics.load_model(write(tmp_path, TWO_LINK_MODIFIED))
    rng = np.random.default_rng(1)
    for _ in range(20):
        state = rng.uniform(-2, 2, (3, 2))
        a, b = standard.inverse_dynamics(*state), modified.inverse_dynamics(*state)
        for term in ("inertia", "coriolis", "gravity", "total"):
            assert np.allclose(getattr(a, term), getattr(b, term), rtol=1e-12, atol=1e-12), term


def test_a_prismatic_joint_lifting_a_mass_needs_m_times_qdd_plus_g(tmp_path):
    path = write(
        tmp_path,
        """
        gravity: [0, 0, -9.81]
        joints:
          - {name: lift, type: prismatic, d: 0.2, link: {mass: 4.0, box: {size: [0.1, 0.2, 0.3]}}}
          - {name: turn, type: revolute, a: 0.3, link: {mass: 0.0}}
        """,
    )
    model = robot_dynamics.load_model(path)
    terms = model.inverse_dynamics([0.7, 0.2], [0.3, 0.0], [1.5, 0.0])
    assert terms.total[0] == pytest.approx(4.0 * (1.5 + 9.81), rel=1e-12)
    assert terms.coriolis == pytest.approx([0.0, 0.0], abs=1e-12)


def test_standard_dh_prismatic_offset_and_theta_place_the_link(tmp_path):
    """A standard-DH prismatic joint: d = q + d0 along z0, θ fixed; the tip sits at (a cos θ, a sin θ, q + d0)."""
    path = write(
        tmp_path,
        """
        gravity: [0, 0, -9.81]
        joints:
          - {name: p, type: prismatic, a: 0.3, theta: pi/2, d: 0.1, link: {mass: 1.0}}
        """,
    )
    model = robot_dynamics.load_model(path)
    assert model.tip_pose([0.5])[:3, 3] == pytest.approx([0.0, 0.3, 0.6], abs=1e-12)


@pytest.mark.parametrize(
    ("shape", "args", "expected"),
    [
        ("cylinder", {"length": 2.0, "radius": 0.5, "axis": "x"}, [0.125, (3 * 0.25 + 4) / 12, (3 * 0.25 + 4) / 12]),
        ("rod", {"length": 2.0, "axis": "z"}, [4 / 12, 4 / 12, 0.0]),
        ("box", {"size": [1.0, 2.0, 3.0]}, [(4 + 9) / 12, (1 + 9) / 12, (1 + 4) / 12]),
        ("sphere", {"radius": 0.5}, [0.1, 0.1, 0.1]),
        ("point", {}, [0.0, 0.0, 0.0]),
    ],
)
def test_primitive_inertias_are_the_textbook_formulas_for_unit_mass(shape, args, expected):
    assert np.diag(np.array(primitive_inertia(shape, 1.0, args), dtype=float)) == pytest.approx(expected)


BAD_FILES = [
    ("joints: [", "not valid YAML"),
    ("- 1\n- 2", "the file must be a mapping"),
    ("gravity: [0, 0, -9.81]", "missing field 'joints'"),
    ("joints: [{type: revolute, link: {mass: 1}}]", "missing field 'gravity'"),
    ("gravity: [0, 0]\njoints: [{type: revolute, link: {mass: 1}}]", "gravity must be a list of three values"),
    ("gravity: [0, 0, -9.81]\njoints: []", "joints must be a non-empty list"),
    ("gravity: [0, 0, -9.81]\njoints: [{name: j1, link: {mass: 1}}]", r"joints\[0\] \(j1\): missing field 'type'"),
    ("gravity: [0, 0, -9.81]\njoints: [{type: helical, link: {mass: 1}}]", "type must be 'revolute' or 'prismatic'"),
    ("gravity: [0, 0, -9.81]\njoints: [{type: revolute}]", "missing field 'link'"),
    ("gravity: [0, 0, -9.81]\njoints: [{type: revolute, link: {com: [0, 0, 0]}}]", "missing field 'mass'"),
    ("gravity: [0, 0, -9.81]\njoints: [{type: revolute, link: {mass: -2}}]", "negative mass -2"),
    ("gravity: [0, 0, -9.81]\njoints: [{type: revolute, link: {mass: heavy}}]", "unknown name 'heavy'"),
    ("gravity: [0, 0, -9.81]\njoints: [{type: revolute, link: {mass: [1]}}]", "expected a number or an expression"),
    ("gravity: [0, 0, -9.81]\njoints: [{type: revolute, a: 1 +, link: {mass: 1}}]", "cannot read '1 \\+'"),
    (
        "gravity: [0, 0, -9.81]\njoints: [{type: revolute, a: __import__('os'), link: {mass: 1}}]",
        "not plain arithmetic",
    ),
    ("gravity: [0, 0, -9.81]\njoints: [{type: revolute, lenght: 1, link: {mass: 1}}]", "unknown field 'lenght'"),
    ("convention: craig\ngravity: [0, 0, -9.81]\njoints: [{type: revolute, link: {mass: 1}}]", "convention must be"),
    ("gravity: [0, 0, -9.81]\njoints: [{type: revolute, link: {mass: 1, inertia: [1, 0]}}]", "six values"),
    (
        "gravity: [0, 0, -9.81]\n"
        "joints: [{type: revolute, link: {mass: 1, box: {size: [1, 2, 3]}, sphere: {radius: 1}}}]",
        "not box and sphere",
    ),
    (
        "gravity: [0, 0, -9.81]\njoints: [{type: revolute, link: {mass: 1, cylinder: {length: 1}}}]",
        "missing field 'radius'",
    ),
    (
        "gravity: [0, 0, -9.81]\njoints: [{type: revolute, link: {mass: 1, rod: {length: 1, axis: w}}}]",
        "axis must be x, y or z",
    ),
    ("gravity: [0, 0, -9.81]\njoints: [{type: revolute, link: {mass: 1/0}}]", "division by zero"),
    (
        "gravity: [0, 0, -9.81]\njoints: [{type: revolute, effort_limit: -5, link: {mass: 1}}]",
        "effort_limit must be > 0",
    ),
    ("parameters: {off: 1}\ngravity: [0, 0, -9.81]\njoints: [{type: revolute, link: {mass: 1}}]", "quote the name"),
    (
        "gravity: [0, 0, -9.81]\n"
        "joints: [{name: a, type: revolute, link: {mass: 1}}, {name: a, type: revolute, link: {mass: 1}}]",
        "duplicate joint names",
    ),
    # drives (sources/drives.py's fields)
    (
        "gravity: [0, 0, -9.81]\njoints: [{type: revolute, drive: {armature: -1}, link: {mass: 1}}]",
        r"drive.armature must be ≥ 0, got -1 for joint 'joint1'",
    ),
    (
        "gravity: [0, 0, -9.81]\njoints: [{type: revolute, drive: {gear_ratio: 0}, link: {mass: 1}}]",
        r"drive.gear_ratio must not be 0 \(joint 'joint1'\)",
    ),
    (
        "gravity: [0, 0, -9.81]\njoints: [{type: revolute, drive: {coulomb: [1, 2, 3]}, link: {mass: 1}}]",
        r"joints\[0\] \(joint1\).drive.coulomb must be one number or two \[moving \+, moving −\], got 3",
    ),
    (
        "gravity: [0, 0, -9.81]\njoints: [{type: revolute, drive: {coulomb: [1, -2]}, link: {mass: 1}}]",
        r"coulomb_negative must be ≥ 0, got -2 for joint 'joint1' \(a magnitude",
    ),
    (
        "gravity: [0, 0, -9.81]\njoints: [{type: revolute, drive: {gear: 5}, link: {mass: 1}}]",
        r"drive: unknown field 'gear' \(allowed: gear_ratio, rotor_inertia, armature, viscous, coulomb\)",
    ),
    (
        "gravity: [0, 0, -9.81]\njoints: [{type: revolute, drive: {viscous: fast}, link: {mass: 1}}]",
        r"drive.viscous: unknown name 'fast'",
    ),
    ("gravity: [0, 0, -9.81]\njoints: [{type: revolute, drive: 5, link: {mass: 1}}]", r"drive must be a mapping"),
]


@pytest.mark.parametrize(("text", "message"), BAD_FILES)
def test_bad_dh_files_give_one_model_error_naming_file_and_problem(tmp_path, text, message):
    path = write(tmp_path, text, "bad.yaml")
    with pytest.raises(ModelError, match=message) as info:
        robot_dynamics.load_model(path)
    assert str(path) in str(info.value)
    assert "\n" not in str(info.value)


def test_a_missing_file_is_named(tmp_path):
    with pytest.raises(ModelError, match="no such file: .*nowhere.yaml"):
        robot_dynamics.load_model(tmp_path / "nowhere.yaml")


def test_gravity_from_the_file_can_be_overridden_at_load(tmp_path):
    model = robot_dynamics.load_model(robot_dynamics.default_model_path(), gravity=[0, 0, -9.81])
    assert model.gravity == pytest.approx([0, 0, -9.81])
    assert model.inverse_dynamics([0.3, 0.2], [0, 0], [0, 0]).gravity == pytest.approx([0, 0], abs=1e-12)


@pytest.mark.parametrize(
    ("six", "violated"),
    [([1, 0, 0, 1, 0, 5], "triangle inequality"), ([-1, 0, 0, 1, 0, 1], "principal moment is negative")],
)
def test_a_physically_invalid_inertia_loads_with_a_warning_and_strict_refuses_it(tmp_path, six, violated):
    text = f"gravity: [0, 0, -9.81]\njoints: [{{type: revolute, link: {{mass: 1, inertia: {six}}}}}]"
    path = write(tmp_path, text, "odd.yaml")
    with pytest.warns(robot_dynamics.ModelWarning, match=f"joint 'joint1': inertia not physically valid: .*{violated}"):
        model = robot_dynamics.load_model(path)
    assert len(model.warnings) == 1 and "strict_inertia refuses it" in model.warnings[0]
    assert "1 warning at load" in model.describe()
    with pytest.raises(ModelError, match=f"{path}: body of the link moved by joint 'joint1': .*{violated}") as info:
        robot_dynamics.load_model(path, strict_inertia=True)
    assert "\n" not in str(info.value)
