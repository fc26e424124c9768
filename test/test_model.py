"""RobotModel's configuration (gravity, payload, friction, wrench: each a new model) and its input checks."""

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
    payload = RigidBody.of(1.5, [0.05, 0.02, -0.01], np.diag([0.01, 0.02, 0.015]))
    merged = RobotModel(
        list(arm.joints),
        [arm.bodies[0], arm.bodies[1] + payload],
        gravity=arm.gravity,
    )
    state = (np.array([0.4, -0.8]), np.array([1.0, 2.0]), np.array([-3.0, 0.5]))
    without = arm.inverse_dynamics(*state)
    carrying = arm.with_payload(1.5, [0.05, 0.02, -0.01], [0.01, 0.0, 0.0, 0.02, 0.0, 0.015])
    with_payload, reference = carrying.inverse_dynamics(*state), merged.inverse_dynamics(*state)
    assert with_payload.total == pytest.approx(reference.total, rel=1e-12)
    assert not np.allclose(with_payload.total, without.total)
    assert np.array_equal(arm.inverse_dynamics(*state).total, without.total)  # the model it came from is unchanged
    unloaded = carrying.with_payload(0.0)  # mass 0: no payload at all, the very numbers of the bare arm
    assert unloaded.payload is None and np.array_equal(unloaded.inverse_dynamics(*state).total, without.total)


def test_payload_is_given_in_the_tip_frame_of_a_model_with_a_tip_offset():
    rng = np.random.default_rng(3)
    model = random_model(rng, 3)
    payload = RigidBody.of(2.0, [0.1, 0.0, 0.05], np.diag([0.02, 0.03, 0.04]))
    merged = RobotModel(
        list(model.joints),
        [*model.bodies[:2], model.bodies[2] + payload.transformed(model.chain.tip)],
        gravity=model.gravity,
    )
    model = model.with_payload(payload.mass, payload.com, payload.inertia)
    state = random_state(rng, 3)
    assert model.inverse_dynamics(*state).total == pytest.approx(merged.inverse_dynamics(*state).total, rel=1e-12)


def test_gravity_changes_only_the_gravity_term(arm):
    state = (np.array([0.4, -0.8]), np.array([1.0, 2.0]), np.array([-3.0, 0.5]))
    before = arm.inverse_dynamics(*state)
    after = arm.with_gravity([0.0, -2 * 9.81, 0.0]).inverse_dynamics(*state)
    assert after.gravity == pytest.approx(2 * before.gravity, rel=1e-12)
    assert after.inertia == pytest.approx(before.inertia, rel=1e-12)
    assert after.coriolis == pytest.approx(before.coriolis, rel=1e-12)


def test_friction_of_scalars_applies_to_every_joint():
    f = Friction(0.1, 0.2, smoothing=0.05)
    assert f.table(3).tolist() == [[0.1, 0.2, 0.05]] * 3
    assert f.torque(np.array([1.0, -1.0])) == pytest.approx([0.1 + 0.2 * np.tanh(20.0), -0.1 - 0.2 * np.tanh(20.0)])


def test_friction_is_viscous_plus_smoothed_coulomb(arm):
    arm = arm.with_friction(viscous=[0.5, 0.2], coulomb=[1.0, 2.0], smoothing=0.01)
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
    model = model.with_wrench(force, torque, frame=frame)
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
    model = model.with_friction(0.1, 0.3).with_wrench([1, 2, 3], [0, 0, 1])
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
        (lambda m: m.with_gravity([0, 1]), "gravity must be a list of 3 numbers"),
        (lambda m: m.with_gravity([0, np.nan, 0]), "gravity must be finite"),
        (lambda m: m.with_payload(-1.0), "negative mass"),
        (lambda m: m.with_payload(1.0, [0, 0, 0], [1, 0, 0, 1, 0, 3]), "triangle inequality"),
        (lambda m: m.with_payload("x"), "payload.mass must be a number"),
        (lambda m: m.with_payload(1.0, inertia=["a", 0, 0, 1, 0, 1]), "payload.inertia must be six numbers"),
        (lambda m: m.with_friction(viscous=[1, 2, 3]), "friction.viscous must be a list of 2 numbers"),
        (lambda m: m.with_friction(coulomb=-1), "friction coefficients must be ≥ 0"),
        (lambda m: m.with_friction(smoothing=0), "smoothing must be > 0"),
        (lambda m: m.with_wrench([1, 0, 0], frame="world"), "wrench.frame must be 'tip' or 'base'"),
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
    text = arm.with_payload(0.5).describe()
    assert "\n" not in text and "2-DoF RR" in text and "payload 0.5 kg" in text and "two_link_arm.yaml" in text


def test_a_joint_axis_is_normalised_and_a_zero_axis_refused():
    from robot_dynamics import Joint

    joint = Joint.of("j", 0, [0.0, 0.0, 2.0], np.eye(4), np.eye(4))
    assert joint.axis == pytest.approx([0.0, 0.0, 1.0])
    with pytest.raises(ModelError, match="joint 'j': axis .* has no direction"):
        Joint.of("j", 0, [0.0, 0.0, 0.0], np.eye(4), np.eye(4))
    with pytest.raises(ModelError, match=r"joint 'j': axis \[0.0, 0.0, 2.0\] is not a unit vector \(Joint.of"):
        Joint("j", 0, np.array([0.0, 0.0, 2.0]), np.eye(4), np.eye(4))


def test_value_types_take_arrays_and_their_builders_take_lists():
    with pytest.raises(ModelError, match=r"RigidBody.com must be a float64 array of shape \(3,\) \(RigidBody.of"):
        RigidBody(1.0, [0.0, 0.0, 0.1], np.eye(3))
    body = RigidBody.of(1.0, [0.0, 0.0, 0.1], [[1, 0, 0], [0, 1, 0], [0, 0, 1]])
    assert body.com.dtype == np.float64 and body.inertia.shape == (3, 3) and body.mass == 1.0


def test_with_methods_return_new_models_and_leave_the_original_as_it_was(arm):
    state = ([0.4, -0.8], [1.0, 2.0], [-3.0, 0.5])
    before = arm.inverse_dynamics(*state)
    changed = [
        arm.with_gravity([0.0, 0.0, -9.81]),
        arm.with_payload(1.0, [0.1, 0.0, 0.0]),
        arm.with_friction(0.2, 0.1),
        arm.with_wrench([1.0, 0.0, 0.0], frame="base"),
    ]
    for model in changed:
        assert model is not arm and model.joint_names == arm.joint_names
        assert not np.array_equal(model.inverse_dynamics(*state).total, before.total)
    assert arm.payload is None and not arm.friction.active and not arm.wrench.active
    assert arm.describe() == robot_dynamics.load_model(robot_dynamics.default_model_path()).describe()
    for name in ("inertia", "coriolis", "gravity", "friction", "external", "total"):
        assert np.array_equal(getattr(arm.inverse_dynamics(*state), name), getattr(before, name)), name
    # settings carry over: a payload survives a gravity change, and friction a wrench
    both = arm.with_payload(1.0, [0.1, 0.0, 0.0]).with_gravity([0.0, 0.0, -9.81])
    assert both.payload is not None and both.payload.mass == 1.0 and both.gravity.tolist() == [0.0, 0.0, -9.81]
    assert arm.with_friction(0.2).with_wrench([1.0, 0.0, 0.0]).friction.active


def test_the_chain_is_read_only(arm):
    with pytest.raises(ValueError, match="read-only"):
        arm.chain.gravity[1] = 0.0
