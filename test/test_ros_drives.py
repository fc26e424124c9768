"""The node with drives over real DDS: the Puma 560 of config/puma560.yaml publishes ~/drive beside the other terms,
~/mass_matrix with the armature on its diagonal, takes drive.* parameters at run time (validated: a bad value is
refused with its reason and changes nothing), and logs a physically invalid inertia at start-up (strict_inertia
refuses it with one line and exit code 2). The plumbing is test_ros_node.py's."""

from __future__ import annotations

import subprocess
from collections.abc import Iterator

import numpy as np
import pytest
from conftest_ros import CONFIG, DEADLINE, Probe, module_probe, ros_context, ros_env  # noqa: F401 (fixtures)
from test_ros_node import TOL, Wire, assert_outputs_equal_core, start_node

from robot_dynamics import RobotModel, load_model

PUMA = str(CONFIG / "puma560.yaml")
JOINTS = [f"joint{k}" for k in range(1, 7)]
STATE = (JOINTS, [0.1, 0.7, -0.4, 0.3, 0.2, -0.5], [0.5, -0.8, 0.6, 1.2, -1.0, 0.9], [1.0, -2.0, 0.5, 3.0, -1.5, 2.0])


class DriveWire(Wire):
    TERMS = (*Wire.TERMS, "drive")


@pytest.fixture(scope="module")
def puma_model() -> RobotModel:
    return load_model(PUMA)


@pytest.fixture(scope="module")
def puma(ros_env, probe) -> Iterator[DriveWire]:
    args = ["-p", f"model_file:={PUMA}", "-p", "publish_mass_matrix:=true", "-r", "__ns:=/puma"]
    process = start_node(ros_env, "puma", args)
    try:
        wire = DriveWire(probe, process, "/puma", JOINTS, with_mass_matrix=True).connect()
        wire.wait_for_output("drive")
        yield wire
    finally:
        process.stop()


def test_the_drive_term_is_a_topic_and_the_armature_is_in_the_mass_matrix(puma, puma_model):
    names, q, qd, qdd = STATE
    out = puma.send(puma.state(names, q, qd, qdd), terms=("inertia", "coriolis", "gravity", "drive"))
    assert_outputs_equal_core(out, puma_model, JOINTS, q, qd, qdd)
    assert np.any(out.terms["drive"].effort)
    D = np.array(out.mass_matrix.data).reshape(6, 6)
    np.testing.assert_allclose(D, puma_model.mass_matrix(q, armature=True), atol=TOL)
    assert np.all(np.diag(D - puma_model.mass_matrix(q)) > 0.1)  # the wrist's rotors: G² Jm ≈ 0.2 kg·m²


@pytest.mark.parametrize(
    "values, needle",
    [
        ({"drive.gear_ratio": [100.0, 0.0, 1.0, 1.0, 1.0, 1.0]}, "drive.gear_ratio must not be 0"),
        ({"drive.armature": [-1.0]}, "drive.armature must be ≥ 0"),
        ({"drive.viscous": [0.1, 0.2, 0.3]}, "drive.viscous must have 1 value or 6"),
        ({"drive.coulomb_negative": [1]}, "type"),
    ],
)
def test_bad_drive_parameters_are_refused_and_change_nothing(puma, puma_model, values, needle):
    results = puma.set(**values)
    refused = [r for r in results if not r.successful]
    assert refused and any(needle in r.reason for r in refused), results
    names, q, qd, qdd = STATE
    out = puma.send(puma.state(names, q, qd, qdd), terms=("drive",))
    assert_outputs_equal_core(out, puma_model, JOINTS, q, qd, qdd)


def test_drive_parameters_take_effect_on_the_next_message(puma, puma_model):
    names, q, qd, qdd = STATE
    try:
        assert all(r.successful for r in puma.set(**{"drive.armature": [0.5], "drive.coulomb_negative": [0.0]}))
        changed = puma_model.with_drives(
            puma_model.drives.__class__(
                puma_model.drives.gear_ratio,
                np.full(6, 0.5),
                puma_model.drives.rotor_inertia,
                puma_model.drives.viscous,
                puma_model.drives.coulomb_positive,
                np.zeros(6),
            )
        )
        out = puma.send(puma.state(names, q, qd, qdd), terms=("drive",))
        assert_outputs_equal_core(out, changed, JOINTS, q, qd, qdd)
    finally:
        file = puma_model.drives
        restored = puma.set(
            **{"drive.armature": file.armature.tolist(), "drive.coulomb_negative": file.coulomb_negative.tolist()}
        )
        assert all(r.successful for r in restored), restored
    out = puma.send(puma.state(names, q, qd, qdd), terms=("drive",))
    assert_outputs_equal_core(out, puma_model, JOINTS, q, qd, qdd)


def test_an_unphysical_inertia_is_a_start_up_warning_and_strict_inertia_refuses_it(ros_env, probe, tmp_path):
    odd = tmp_path / "odd.yaml"
    odd.write_text(
        "gravity: [0, 0, -9.81]\njoints: [{name: j, type: revolute, link: {mass: 1, inertia: [1, 0, 0, 1, 0, 5]}}]\n"
    )
    strict = ros_env.node("strict", ["-p", f"model_file:={odd}", "-p", "strict_inertia:=true"])
    result = subprocess.run(list(strict.args), env=dict(ros_env.env), capture_output=True, text=True, timeout=DEADLINE)
    errors = [line for line in result.stderr.splitlines() if "error" in line.lower()]
    assert result.returncode == 2 and len(errors) == 1, result.stderr
    assert "body of the link moved by joint 'j': inertia not physically valid" in errors[0]
    process = start_node(ros_env, "lenient", ["-p", f"model_file:={odd}", "-r", "__ns:=/odd"])
    try:
        Wire(probe, process, "/odd", ["j"]).connect()
        log = process.output()
        assert "model: " in log and "triangle inequality" in log and "strict_inertia refuses it" in log, log
    finally:
        process.stop()
