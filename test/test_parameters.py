"""robot_dynamics.ros.parameters, ros.config and ros.model_file without a node: the declarations, `configure` and
its one-line errors, `Config`, applying it to a model, params files as rcl reads them, and where the model file is.
(test_ros_node.py declares the same parameters on a running node, and checks its refusals over DDS.)"""

from __future__ import annotations

import math
import os
import re

import numpy as np
import pytest

from robot_dynamics import load_model
from robot_dynamics.feedforward.acceleration import AccelerationSource
from robot_dynamics.feedforward.settings import PipelineSettings
from robot_dynamics.ros.config import configure
from robot_dynamics.ros.declaration import ConfigError
from robot_dynamics.ros.model_file import load_configured_model, resolve_model_file
from robot_dynamics.ros.parameters import DECLARATIONS, RUNTIME, help_text, unknown
from robot_dynamics.ros.params_file import offered_qos, read_params_file
from robot_dynamics.ros.processes import ament_prefixes
from robot_dynamics.sources import default_model_path

PANDA = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
STATE = ([0.3, -0.7], [1.1, -0.4], [0.5, 2.0])


@pytest.fixture
def ament_path(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("AMENT_PREFIX_PATH", os.pathsep.join(ament_prefixes()))


@pytest.fixture
def arm():
    return load_model(default_model_path())


# ---------------------------------------------------------------------------------------------- declarations
def test_every_parameter_is_declared_once_with_a_default_that_passes_its_own_check():
    names = [d.name for d in DECLARATIONS]
    assert len(names) == len(set(names))
    assert {"gravity", "payload.mass", "friction.viscous", "acceleration_source", "terms_decimation"} <= RUNTIME
    assert not {"model_file", "joints", "publish_mass_matrix", "executor"} & RUNTIME
    text = help_text()
    for d in DECLARATIONS:
        assert d.check(d.default) == d.default and f"  {d.name} = " in text
    assert not any(name.startswith("qos") for name in names)  # QoS is rclpy's qos_overrides


# ---------------------------------------------------------------------------------------------- configure
@pytest.mark.parametrize(
    "changes, message",
    [
        # types (ROS 2 parameters are strictly typed)
        (
            {"payload.mass": 2},
            "parameter payload.mass must be a double (e.g. 1.0), got 2 (ROS 2 parameters are "
            "strictly typed: write 1.0, not 1)",
        ),
        ({"gravity": [0, 0, -9.81]}, "parameter gravity must be a list of numbers, got [0, 0, -9.81] (ROS 2"),
        ({"publish_mass_matrix": 1}, "parameter publish_mass_matrix must be a bool, got 1"),
        ({"terms_decimation": 2.5}, "parameter terms_decimation must be a"),
        ({"joints": "joint1"}, "parameter joints must be a list of strings, got 'joint1'"),
        ({"model_file": None}, "parameter model_file must be set"),
        # lengths
        ({"gravity": [0.0, 0.0]}, "parameter gravity must be 3 numbers, got 2"),
        ({"payload.inertia": [1.0]}, "parameter payload.inertia must be 6 numbers, got 1"),
        ({"friction.coulomb": []}, "parameter friction.coulomb must have at least one number"),
        # ranges, signs, finiteness
        ({"payload.mass": -1.0}, "parameter payload.mass must be within 0 … 10000; got -1.0"),
        ({"terms_decimation": 0}, "parameter terms_decimation must be within 1 … 100000; got 0"),
        ({"differentiation.cutoff_frequency": 0.0}, "parameter differentiation.cutoff_frequency must be within"),
        ({"friction.viscous": [-1.0]}, "parameter friction.viscous must be ≥ 0, got [-1.0]"),
        ({"wrench.force": [0.0, math.nan, 0.0]}, "parameter wrench.force must be finite"),
        # choices
        (
            {"acceleration_source": "sometimes"},
            "parameter acceleration_source must be one of message, differentiate, zero; got 'sometimes'",
        ),
        ({"wrench.frame": "world"}, "parameter wrench.frame must be one of tip, base"),
        ({"executor": "multi"}, "parameter executor must be one of events, single_threaded"),
        # drives
        ({"drive.armature": [-0.1]}, "parameter drive.armature must be ≥ 0, got [-0.1]"),
        ({"drive.gear_ratio": [100.0, 0.0]}, "parameter drive.gear_ratio must not be 0, got [100.0, 0.0]"),
        ({"drive.coulomb_negative": [-0.4]}, "parameter drive.coulomb_negative must be ≥ 0"),
        ({"drive.viscous": [1]}, "parameter drive.viscous must be a list of numbers, got [1] (ROS 2"),
        ({"strict_inertia": "yes"}, "parameter strict_inertia must be a bool"),
        # together
        (
            {"model_file": "a.urdf", "robot_description": "<robot/>"},
            "parameters robot_description and model_file are both set",
        ),
    ],
)
def test_configure_refuses_what_does_not_fit_in_one_line_naming_the_parameter(changes, message):
    with pytest.raises(ConfigError) as info:
        configure(changes)
    text = str(info.value)
    assert text.startswith(message) and "\n" not in text, text


def test_config_is_read_by_path_and_changed_as_a_whole():
    base = configure({})
    assert base.gravity is None and base.joints is None and base.model_from_topic
    assert base.friction.viscous == (0.0,) and base.differentiation.cutoff_frequency == 50.0
    with pytest.raises(AttributeError, match="no parameter friction.dry"):
        base.friction.dry  # noqa: B018
    changed = base.with_changes({"payload.mass": 2.0, "friction.viscous": [0.1, 0.2]})
    assert changed.payload.mass == 2.0 and changed.friction.viscous == (0.1, 0.2)
    assert base.payload.mass == 0.0 and base == configure({}) and changed != base  # a new Config, the old one kept
    with pytest.raises(ConfigError, match="parameter wrench.frame"):
        changed.with_changes({"wrench.frame": "world", "payload.mass": 3.0})
    assert (
        configure({"unheard_of": 1.0, "payload.mass": 1.0}).values
        == changed.with_changes({"payload.mass": 1.0, "friction.viscous": [0.0]}).values
    )  # undeclared names are left out


def test_settings_come_from_the_config():
    config = configure(
        {
            "acceleration_source": "differentiate",
            "differentiation.cutoff_frequency": 12.0,
            "clamp_to_effort_limits": False,
            "max_input_age": 0.25,
        }
    )
    assert config.settings() == PipelineSettings(AccelerationSource.DIFFERENTIATE, 12.0, False, 0.25)
    assert configure({}).settings() == PipelineSettings()


# ---------------------------------------------------------------------------------------------- applied to a model
def test_applied_to_is_the_models_own_with_methods_and_leaves_the_model_alone(arm):
    config = configure(
        {
            "payload.mass": 1.5,
            "payload.com": [0.05, 0.0, 0.0],
            "friction.viscous": [0.1, 0.2],
            "friction.coulomb": [0.3],
            "wrench.force": [0.0, -5.0, 0.0],
            "wrench.frame": "base",
            "gravity": [0.0, -9.0, 0.0],
        }
    )
    before = arm.inverse_dynamics(*STATE).total
    configured = config.applied_to(arm)
    ref = (
        arm.with_payload(1.5, [0.05, 0, 0])
        .with_friction([0.1, 0.2], 0.3)
        .with_wrench([0, -5.0, 0], [0, 0, 0], "base")
        .with_gravity([0, -9.0, 0])
    )
    a, b = configured.inverse_dynamics(*STATE), ref.inverse_dynamics(*STATE)
    assert np.array_equal(a.total, b.total) and np.any(a.friction) and np.any(a.external)
    assert configured is not arm and np.array_equal(arm.inverse_dynamics(*STATE).total, before)
    assert not arm.friction.active and not arm.wrench.active and arm.payload is None
    assert configured.gravity.tolist() == [0.0, -9.0, 0.0]
    unset = configure({}).applied_to(arm)  # gravity unset: the model file's
    assert unset.gravity.tolist() == arm.gravity.tolist() and unset.payload is None
    assert np.array_equal(unset.inverse_dynamics(*STATE).total, before)


@pytest.mark.parametrize(
    "changes, message",
    [
        (
            {"friction.viscous": [0.1, 0.2, 0.3]},
            "parameter friction.viscous must have 1 value or 2 (one per joint, model order), got 3",
        ),
        ({"payload.mass": 1.0, "payload.inertia": [1.0, 0.0, 0.0, 1.0, 0.0, 5.0]}, "parameter payload"),
    ],
)
def test_what_does_not_fit_the_model_is_a_one_line_config_error(arm, changes, message):
    with pytest.raises(ConfigError) as info:
        configure(changes).applied_to(arm)
    text = str(info.value)
    assert text.startswith(message) and "\n" not in text, text
    if "payload.inertia" in changes:
        assert "not physically valid" in text


def test_drive_parameters_replace_the_files_fields_and_unset_ones_keep_them():
    puma = load_model("config/puma560.yaml")
    state = (np.full(6, 0.2), np.full(6, 0.5), np.full(6, -1.0))
    unset = configure({}).applied_to(puma)
    assert np.array_equal(unset.inverse_dynamics(*state).drive, puma.inverse_dynamics(*state).drive)
    config = configure({"drive.rotor_inertia": [0.0], "drive.armature": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]})
    changed = config.applied_to(puma)
    assert changed.drives.reflected_armature.tolist() == [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    assert np.array_equal(changed.drives.gear_ratio, puma.drives.gear_ratio)  # unset: the file's
    assert np.array_equal(changed.drives.viscous, puma.drives.viscous)
    arm = load_model(default_model_path())
    assert not configure({}).applied_to(arm).drives.active  # the lecture's arm has none, and gets none
    geared = configure({"drive.gear_ratio": [50.0], "drive.rotor_inertia": [1e-4]}).applied_to(arm)
    assert geared.drives.reflected_armature.tolist() == pytest.approx([0.25, 0.25])
    for changes, message in (
        (
            {"drive.armature": [0.1, 0.2, 0.3]},
            "parameter drive.armature must have 1 value or 2 (one per joint, model order), got 3",
        ),
    ):
        with pytest.raises(ConfigError) as info:
            configure(changes).applied_to(arm)
        assert str(info.value).startswith(message) and "\n" not in str(info.value), str(info.value)


def test_friction_from_urdf_is_opt_in_and_not_beside_friction_parameters():
    text = (
        '<robot name="r"><link name="a"/><link name="b"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" '
        'ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link><joint name="j" type="revolute"><parent link="a"/>'
        '<child link="b"/><axis xyz="0 0 1"/><dynamics damping="0.7" friction="0.05"/></joint></robot>'
    )
    model = load_model(text)
    assert not configure({}).applied_to(model).friction.active
    used = configure({"friction.from_urdf": True, "friction.smoothing": 0.01}).applied_to(model)
    assert used.friction.viscous.tolist() == [0.7] and used.friction.coulomb.tolist() == [0.05]
    assert used.friction.smoothing == 0.01
    with pytest.raises(ConfigError, match=r"^parameter friction.viscous is set and so is friction.from_urdf"):
        configure({"friction.from_urdf": True, "friction.viscous": [0.1]}).applied_to(model)


def test_strict_inertia_and_drive_file_reach_the_loaded_model(tmp_path):
    odd = tmp_path / "odd.yaml"
    odd.write_text(
        "gravity: [0, 0, -9.81]\njoints: [{name: j, type: revolute, link: {mass: 1, inertia: [1, 0, 0, 1, 0, 5]}}]\n"
    )
    model = load_configured_model(configure({"model_file": str(odd)}))
    assert len(model.warnings) == 1 and "triangle inequality" in model.warnings[0]
    with pytest.raises(ConfigError, match=r"^model_file '.*odd.yaml': body of the link moved by joint 'j': inertia"):
        load_configured_model(configure({"model_file": str(odd), "strict_inertia": True}))
    drives = tmp_path / "drives.yaml"
    drives.write_text("drives:\n  joint2: {gear_ratio: 10, rotor_inertia: 1.0e-3}\n")
    arm = load_configured_model(configure({"model_file": str(default_model_path()), "drive_file": str(drives)}))
    assert arm.drives.reflected_armature.tolist() == pytest.approx([0.0, 0.1])
    drives.write_text("drives:\n  joint3: {armature: 1}\n")
    with pytest.raises(ConfigError, match=r"^drive_file '.*drives.yaml': drives.joint3: the model has no joint"):
        load_configured_model(configure({"model_file": str(default_model_path()), "drive_file": str(drives)}))


# ---------------------------------------------------------------------------------------------- params files
def test_read_params_file_applies_sections_as_rcl_does(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(
        "/**:\n  ros__parameters:\n    a: 1\n    payload: {mass: 2.0, com: [0.0, 0.0, 1.0]}\n"
        "other:\n  ros__parameters:\n    a: 5\n/ns/inverse_dynamics:\n  ros__parameters:\n    a: 3\n"
        "/**/inverse_dynamics:\n  ros__parameters:\n    b: x\n"
    )
    assert read_params_file(path, "/ns/inverse_dynamics") == {
        "a": 3,
        "b": "x",
        "payload.mass": 2.0,
        "payload.com": [0.0, 0.0, 1.0],
    }
    assert read_params_file(path, "/inverse_dynamics")["a"] == 1
    assert read_params_file(path, "/other")["a"] == 5


@pytest.mark.parametrize(
    "text, message",
    [
        (None, "cannot read the parameters file"),
        ("a: [1,\n", "cannot read the parameters file"),
        ("- 1\n- 2\n", "is not a ROS 2 parameters file"),
        (
            "somebody_else:\n  ros__parameters:\n    a: 1\n",
            "has no parameters for node /inverse_dynamics (sections: somebody_else)",
        ),
    ],
)
def test_a_params_file_that_cannot_be_used_is_a_one_line_error(tmp_path, text, message):
    path = tmp_path / "p.yaml"
    if text is not None:
        path.write_text(text)
    with pytest.raises(ConfigError) as info:
        read_params_file(path, "/inverse_dynamics")
    assert message in str(info.value) and "\n" not in str(info.value)


def test_unknown_names_are_what_no_declaration_rclpy_or_qos_override_accounts_for():
    given = [
        "typo_parameter",
        "use_sim_time",
        "qos_overrides./joint_states.subscription.depth",
        "payload.mass",
        "qos.input.depth",
        "friction.viscous",
    ]
    assert unknown(given) == ["qos.input.depth", "typo_parameter"]  # the old qos.* parameters are gone


def test_offered_qos_is_the_publishers_override_or_the_default():
    values = {
        "qos_overrides./arm/effort_commands.publisher.depth": 3,
        "qos_overrides./arm/effort_commands.publisher.reliability": "best_effort",
        "qos_overrides./arm/inverse_dynamics/gravity.subscription.depth": 1,
    }
    assert offered_qos(values, "/arm/effort_commands") == (3, "best_effort")
    assert offered_qos(values, "/arm/inverse_dynamics/gravity") == (10, "reliable")  # a subscription's: not ours


# ---------------------------------------------------------------------------------------------- the model file
def test_resolve_model_file(ament_path, tmp_path):
    assert resolve_model_file(PANDA).is_file()
    assert resolve_model_file("package://robot_dynamics/config/two_link_arm.yaml").is_file()
    assert resolve_model_file("file:///x/y.urdf").as_posix() == "/x/y.urdf"
    assert resolve_model_file("rel/model.urdf").as_posix() == "rel/model.urdf"
    with pytest.raises(ConfigError, match="package 'no_such_package' is not in the ament index"):
        resolve_model_file("package://no_such_package/robot.urdf")
    with pytest.raises(ConfigError, match=re.escape("expected package://<package>/<path>")):
        resolve_model_file("package://robot_dynamics")


def test_resolve_model_file_without_an_ament_index(monkeypatch):
    """No AMENT_PREFIX_PATH (a plain venv, nothing sourced): our own package:// still resolves, others say why."""
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    assert resolve_model_file("package://robot_dynamics/config/two_link_arm.yaml").is_file()
    with pytest.raises(ConfigError, match="AMENT_PREFIX_PATH=<unset>"):
        resolve_model_file(PANDA)


def test_load_configured_model(ament_path, arm):
    model = load_configured_model(configure({"model_file": "package://robot_dynamics/config/two_link_arm.yaml"}))
    assert model.joint_names == arm.joint_names and np.array_equal(
        model.inverse_dynamics(*STATE).total, arm.inverse_dynamics(*STATE).total
    )
    panda = load_configured_model(configure({"model_file": PANDA, "tip_link": "panda_hand"}))
    assert panda.dof == 7
    for values, message in (
        ({"robot_description": "not xml"}, "robot_description parameter: not URDF XML (starts with 'not xml')"),
        ({"model_file": "/no/such.urdf"}, "model_file '/no/such.urdf': no such file: /no/such.urdf"),
        ({"model_file": PANDA, "tip_link": "panda_nose"}, f"model_file '{PANDA}' ("),
    ):
        with pytest.raises(ConfigError) as info:
            load_configured_model(configure(values))
        assert str(info.value).startswith(message) and "\n" not in str(info.value), str(info.value)
    with pytest.raises(ConfigError, match="robot_description topic: "):
        load_configured_model(configure({}), "<robot name='x'><link name='a'/></robot>")
