"""RobotModel's configuration without reloading (gravity, payload, friction, wrench) and its input checks."""

from __future__ import annotations

import numpy as np
import pytest
from chains import random_model, random_state

import robot_dynamics
from robot_dynamics import ModelError, RigidBody, RobotModel, StateError
from robot_dynamics.model import Friction


@pytest.fixture()
def arm() -> RobotModel:
    return robot_dynamics.load_model(robot_dynamics.default_model_path())


def test_payload_adds_to_the_tip_link_and_never_replaces_it(arm):
    payload = RigidBody(1.5, [0.05, 0.02, -0.01], np.diag([0.01, 0.02, 0.015]))
    merged = RobotModel(
        list(arm.joints),
        [arm.bodies[0], arm.bodies[1] + payload],
        gravity=arm.gravity,
    )
    state = (np.array([0.4, -0.8]), np.array([1.0, 2.0]), np.array([-3.0, 0.5]))
    without = arm.inverse_dynamics(*state)
    arm.set_payload(1.5, [0.05, 0.02, -0.01], [0.01, 0.0, 0.0, 0.02, 0.0, 0.015])
    with_payload, reference = arm.inverse_dynamics(*state), merged.inverse_dynamics(*state)
    assert with_payload.total == pytest.approx(reference.total, rel=1e-12)
    assert not np.allclose(with_payload.total, without.total)
    arm.set_payload(0.0)
    assert arm.inverse_dynamics(*state).total == pytest.approx(without.total, rel=1e-12)
    arm.clear_payload()
    assert arm.inverse_dynamics(*state).total == pytest.approx(without.total, rel=1e-12)


def test_payload_is_given_in_the_tip_frame_of_a_model_with_a_tip_offset():
    rng = np.random.default_rng(3)
    model = random_model(rng, 3)
    payload = RigidBody(2.0, [0.1, 0.0, 0.05], np.diag([0.02, 0.03, 0.04]))
    merged = RobotModel(
        list(model.joints),
        [*model.bodies[:2], model.bodies[2] + payload.transformed(model.chain.tip)],
        gravity=model.gravity,
    )
    model.set_payload(payload.mass, payload.com, payload.inertia)
    state = random_state(rng, 3)
    assert model.inverse_dynamics(*state).total == pytest.approx(merged.inverse_dynamics(*state).total, rel=1e-12)


def test_gravity_changes_only_the_gravity_term(arm):
    state = (np.array([0.4, -0.8]), np.array([1.0, 2.0]), np.array([-3.0, 0.5]))
    before = arm.inverse_dynamics(*state)
    arm.set_gravity([0.0, -2 * 9.81, 0.0])
    after = arm.inverse_dynamics(*state)
    assert after.gravity == pytest.approx(2 * before.gravity, rel=1e-12)
    assert after.inertia == pytest.approx(before.inertia, rel=1e-12)
    assert after.coriolis == pytest.approx(before.coriolis, rel=1e-12)


def test_friction_of_scalars_applies_to_every_joint():
    f = Friction(0.1, 0.2, smoothing=0.05)
    assert f.table(3).tolist() == [[0.1, 0.2, 0.05]] * 3
    assert f.torque(np.array([1.0, -1.0])) == pytest.approx([0.1 + 0.2 * np.tanh(20.0), -0.1 - 0.2 * np.tanh(20.0)])


def test_friction_is_viscous_plus_smoothed_coulomb(arm):
    arm.set_friction(viscous=[0.5, 0.2], coulomb=[1.0, 2.0], smoothing=0.01)
    qd = np.array([0.3, -0.004])
    terms = arm.inverse_dynamics([0.0, 0.0], qd, [0.0, 0.0])
    assert terms.friction == pytest.approx([0.5 * 0.3 + np.tanh(30.0), 0.2 * -0.004 + 2.0 * np.tanh(-0.4)])
    assert terms.total == pytest.approx(terms.inertia + terms.coriolis + terms.gravity + terms.friction)
    assert arm.inverse_dynamics([0.0, 0.0], [0.0, 0.0], [0.0, 0.0]).friction == pytest.approx([0.0, 0.0])


def finite_difference_jacobian(model: RobotModel, q: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """(6, n): ∂p_tip/∂q_k and the angular rates vee(∂R/∂q_k Rᵀ), by central differences of the tip pose."""
    J = np.zeros((6, model.dof))
    R = model.tip_pose(q)[:3, :3]
    for k in range(model.dof):
        e = np.zeros(model.dof)
        e[k] = eps
        dT = (model.tip_pose(q + e) - model.tip_pose(q - e)) / (2 * eps)
        W = dT[:3, :3] @ R.T
        J[:3, k] = dT[:3, 3]
        J[3:, k] = W[2, 1], W[0, 2], W[1, 0]
    return J


@pytest.mark.parametrize("frame", ["base", "tip"])
def test_external_wrench_term_is_plus_J_transpose_w(frame):
    rng = np.random.default_rng(11)
    model = random_model(rng, 5)
    force, torque = np.array([3.0, -1.0, 2.0]), np.array([0.2, 0.5, -0.3])
    model.set_wrench(force, torque, frame=frame)
    q, qd, qdd = random_state(rng, 5)
    J = finite_difference_jacobian(model, q)
    w = np.concatenate([force, torque])
    if frame == "tip":
        R = model.tip_pose(q)[:3, :3]
        w = np.concatenate([R @ force, R @ torque])
    assert model.tip_jacobian(q) == pytest.approx(J, abs=1e-7)
    terms = model.inverse_dynamics(q, qd, qdd)
    assert terms.external == pytest.approx(J.T @ w, abs=1e-6)
    batch = model.inverse_dynamics(np.array([q, q]), np.array([qd, qd]), np.array([qdd, qdd]))
    assert batch.external[1] == pytest.approx(terms.external, rel=1e-12)


@pytest.mark.parametrize("method", ["explicit", "fast"])
def test_batch_equals_row_by_row(method):
    rng = np.random.default_rng(5)
    model = random_model(rng, 4)
    model.set_friction(0.1, 0.3)
    model.set_wrench([1, 2, 3], [0, 0, 1])
    q, qd, qdd = random_state(rng, 4, batch=7)
    batch = model.inverse_dynamics(q, qd, qdd, method=method)
    for i in range(7):
        row = model.inverse_dynamics(q[i], qd[i], qdd[i], method=method)
        for term in ("inertia", "coriolis", "gravity", "friction", "external", "total"):
            assert getattr(batch, term)[i] == pytest.approx(getattr(row, term), rel=1e-12, abs=1e-12)
    assert model.mass_matrix(q, method=method)[3] == pytest.approx(model.mass_matrix(q[3], method=method), rel=1e-12)


@pytest.mark.parametrize(
    ("state", "message"),
    [
        (([0.0], [0.0, 0.0], [0.0, 0.0]), r"q must have shape \(2,\) or \(N, 2\), got \(1,\)"),
        (([0.0, 0.0], [0.0, np.nan], [0.0, 0.0]), "qd contains NaN or Inf"),
        (([0.0, 0.0], [0.0, 0.0], [np.inf, 0.0]), "qdd contains NaN or Inf"),
        (([[0.0, 0.0]], [0.0, 0.0], [0.0, 0.0]), r"qd has shape \(2,\) but q has \(1, 2\)"),
        ((["a", 0.0], [0.0, 0.0], [0.0, 0.0]), "q is not an array of numbers"),
    ],
)
def test_bad_states_are_refused_with_a_state_error(arm, state, message):
    with pytest.raises(StateError, match=message):
        arm.inverse_dynamics(*state)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda m: m.set_gravity([0, 1]), "gravity must be a list of 3 numbers"),
        (lambda m: m.set_gravity([0, np.nan, 0]), "gravity must be finite"),
        (lambda m: m.set_payload(-1.0), "negative mass"),
        (lambda m: m.set_payload(1.0, [0, 0, 0], [1, 0, 0, 1, 0, 3]), "triangle inequality"),
        (lambda m: m.set_payload("x"), "payload.mass must be a number"),
        (lambda m: m.set_payload(1.0, inertia=["a", 0, 0, 1, 0, 1]), "payload.inertia must be six numbers"),
        (lambda m: m.set_friction(viscous=[1, 2, 3]), "friction.viscous must be a list of 2 numbers"),
        (lambda m: m.set_friction(coulomb=-1), "friction coefficients must be ≥ 0"),
        (lambda m: m.set_friction(smoothing=0), "smoothing must be > 0"),
        (lambda m: m.set_wrench([1, 0, 0], frame="world"), "wrench.frame must be 'tip' or 'base'"),
        (lambda m: m.inverse_dynamics([0, 0], [0, 0], [0, 0], method="rnea"), "unknown method 'rnea'"),
    ],
)
def test_bad_values_are_refused_and_leave_the_model_as_it_was(arm, call, message):
    state = ([0.4, -0.8], [1.0, 2.0], [-3.0, 0.5])
    before = arm.inverse_dynamics(*state).total
    with pytest.raises(ModelError, match=message):
        call(arm)
    assert arm.inverse_dynamics(*state).total == pytest.approx(before, rel=1e-15)


def test_describe_is_one_line_naming_the_model(arm):
    arm.set_payload(0.5)
    text = arm.describe()
    assert "\n" not in text and "2-DoF RR" in text and "payload 0.5 kg" in text and "two_link_arm.yaml" in text


def test_a_joint_axis_is_normalised_and_a_zero_axis_refused():
    from robot_dynamics import Joint

    joint = Joint("j", 0, [0.0, 0.0, 2.0], np.eye(4), np.eye(4))
    assert joint.axis == pytest.approx([0.0, 0.0, 1.0])
    with pytest.raises(ModelError, match="joint 'j': axis .* has no direction"):
        Joint("j", 0, [0.0, 0.0, 0.0], np.eye(4), np.eye(4))
