"""The ROS-free parts of the ROS conventions: command_terms in both pipeline paths, trajectory annotation, the
input timeout's watchdog, and their parameters. The node over DDS is test_ros_conventions.py."""

from __future__ import annotations

import numpy as np
import pytest
from bagutil import panda_urdf

from robot_dynamics import load_model
from robot_dynamics.cdr.decode import JointStateValues, decode_jointstates
from robot_dynamics.cdr.encode import jointstates, stamp_column
from robot_dynamics.feedforward.checks import Reason, Rejection, Tally
from robot_dynamics.feedforward.outputs import TERMS
from robot_dynamics.feedforward.pipeline import FeedforwardPipeline
from robot_dynamics.feedforward.settings import PipelineSettings
from robot_dynamics.feedforward.timeout import NS, Transition, WatchdogState, check
from robot_dynamics.feedforward.trajectory import annotate, points
from robot_dynamics.ros.config import configure
from robot_dynamics.ros.declaration import ConfigError
from robot_dynamics.sources import default_model_path


@pytest.fixture
def arm():
    return load_model(default_model_path()).with_friction(0.3, 0.2).with_wrench([1.0, -2.0, 0.0])


def batch_of(names, q, qd, qdd):
    stamps = stamp_column(np.arange(1, len(q) + 1) * NS)
    rows = jointstates(stamps, names, position=q, velocity=qd, effort=qdd).rows()
    return decode_jointstates([row.tobytes() for row in rows])


# ---------------------------------------------------------------------------------------------- command_terms
@pytest.mark.parametrize("terms", [("gravity",), ("inertia", "coriolis"), ("friction", "external", "gravity"), TERMS])
def test_the_command_is_the_sum_of_the_chosen_terms_in_both_paths(arm, terms):
    rng = np.random.default_rng(5)
    q, qd, qdd = (rng.uniform(-2, 2, (20, 2)) for _ in range(3))
    settings = PipelineSettings(command_terms=tuple(t for t in TERMS if t in terms), clamp_to_effort_limits=False)
    batch = FeedforwardPipeline(arm, ["joint2", "joint1"], settings).evaluate_batch(
        batch_of(["joint1", "joint2"], q, qd, qdd), Tally()
    )
    ref = arm.inverse_dynamics(q, qd, qdd)
    expected = sum(getattr(ref, t) for t in terms)[:, [1, 0]]
    assert np.allclose(batch.command, expected, atol=1e-12, rtol=0)
    assert np.array_equal(batch.terms.total, ref.total[:, [1, 0]])  # the terms themselves are untouched
    if terms == TERMS:
        assert np.array_equal(batch.command, batch.terms.total)  # all of them: the kernel's total, bit for bit
    single = FeedforwardPipeline(arm, ["joint2", "joint1"], settings)
    for row in range(len(q)):
        one = single.evaluate_one(JointStateValues((row + 1) * NS, "", ("joint1", "joint2"), q[row], qd[row], qdd[row]))
        assert np.array_equal(one.command, batch.command[row])  # the node's path: the same numbers


def test_a_gravity_command_is_clamped_like_every_command():
    panda = load_model(panda_urdf(), tip_link="panda_hand")
    joints = list(reversed(panda.joint_names))
    p = FeedforwardPipeline(
        panda.with_gravity([0.0, 0.0, -100.0]), joints, PipelineSettings(command_terms=("gravity",))
    )
    q = np.full((1, 7), 0.4)
    ev = p.evaluate_states(q, np.zeros((1, 7)), np.zeros((1, 7)), Tally())
    assert np.all(np.abs(ev.command) <= panda.effort_limits[::-1]) and ev.clamped.any()
    assert np.array_equal(p.gravity_command(q[0]), ev.command[0])
    assert np.allclose(
        ev.terms.gravity,
        panda.with_gravity([0.0, 0.0, -100.0]).inverse_dynamics(q[0], q[0] * 0, q[0] * 0).gravity[::-1],
        atol=1e-12,
        rtol=0,
    )


@pytest.mark.parametrize(
    ("value", "needle"),
    [
        ((), "none given"),
        (("gravity", "gravity"), "a name repeated"),
        (("gravity", "magnetism"), "unknown 'magnetism'"),
        ("gravity", "must be a list of strings"),
    ],
)
def test_command_terms_are_validated(value, needle):
    with pytest.raises(ConfigError, match=needle):
        configure({"command_terms": value})


def test_the_settings_take_the_terms_in_the_models_order():
    settings = configure({"command_terms": ("gravity", "inertia")}).settings()
    assert settings.command_terms == ("inertia", "gravity") and not settings.all_terms
    assert configure({}).settings().all_terms


@pytest.mark.parametrize(
    ("name", "value", "needle"),
    [
        ("input_timeout", -1.0, "within 0"),
        ("timeout_policy", "panic", "hold, gravity, zero, stop"),
        ("timeout_period", 0.0, "within 0.001"),
    ],
)
def test_timeout_parameters_are_validated(name, value, needle):
    with pytest.raises(ConfigError, match=needle):
        configure({name: value})


# ---------------------------------------------------------------------------------------------- trajectories
def test_annotated_efforts_are_the_pipelines_commands_in_the_trajectorys_order(arm):
    p = FeedforwardPipeline(arm, ["joint2", "joint1"])
    rng = np.random.default_rng(7)
    q, qd, qdd = (rng.uniform(-2, 2, (5, 2)) for _ in range(3))
    rows = [([9.0, q[k, 1], q[k, 0]], [0.0, qd[k, 1], qd[k, 0]], [0.0, qdd[k, 1], qdd[k, 0]]) for k in range(5)]
    result = annotate(p, points(["extra", "joint2", "joint1"], rows))
    reference = FeedforwardPipeline(arm, ["joint2", "joint1"]).evaluate_states(q, qd, qdd, Tally())
    assert np.array_equal(result.effort[:, 1:], reference.command) and np.all(result.effort[:, 0] == 0.0)
    expected = np.clip(arm.inverse_dynamics(q, qd, qdd).total, -arm.effort_limits, arm.effort_limits)
    assert np.allclose(result.effort[:, [2, 1]], expected, atol=1e-12, rtol=0)


def test_efforts_a_trajectory_gave_for_other_joints_are_kept(arm):
    rows = [([0.1, 0.2, 5.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 2.0, 3.0])]
    result = annotate(FeedforwardPipeline(arm), points(["joint1", "joint2", "gripper"], rows))
    assert result.effort[0, 2] == 3.0 and result.effort[0, 0] != 1.0


@pytest.mark.parametrize(
    ("names", "rows", "reason", "needle"),
    [
        (
            ["joint1", "joint2"],
            [([0, 0], [0, 0], [0, 0]), ([0, 0], [0, 0], [])],
            Reason.WRONG_LENGTH,
            "point 1 has 0 accelerations for 2 joint names (q̈ comes from the points' accelerations",
        ),
        (["joint1", "joint2"], [([0, 0], [], [0, 0])], Reason.WRONG_LENGTH, "point 0 has 0 velocities"),
        (["joint1", "joint2"], [], Reason.EMPTY, "no points"),
        (["joint1"], [([0], [0], [0])], Reason.MISSING_JOINT, "'joint2' not in the message"),
        (["joint1", "joint1"], [([0, 0], [0, 0], [0, 0])], Reason.DUPLICATE_NAME, "'joint1' appear more than once"),
        (
            ["joint1", "joint2"],
            [([0, 0], [0, 0], [0, 0]), ([0, 0], [np.inf, 0], [0, 0])],
            Reason.NON_FINITE,
            "point 1: velocities of 'joint1' is NaN or Inf",
        ),
        (["joint1", "joint2"], [([0, 0], [1e200, 0], [0, 0])], Reason.NON_FINITE_RESULT, "point 0: the model's τ"),
    ],
)
def test_a_trajectory_that_cannot_be_annotated_is_rejected_with_the_point_named(arm, names, rows, reason, needle):
    result = annotate(FeedforwardPipeline(arm), points(names, rows))
    assert isinstance(result, Rejection) and result.reason is reason
    assert needle in result.detail


# ---------------------------------------------------------------------------------------------- the watchdog
def test_the_watchdog_times_out_after_the_timeout_and_recovers_with_the_next_input():
    state, t = WatchdogState(), 0
    state, tr = check(state, 0.5, 10 * NS, processed=0)
    assert tr is Transition.NONE and state.last_input_ns is None  # no input yet: nothing to time out
    state, tr = check(state, 0.5, 11 * NS, processed=1, input_ns=int(10.9 * NS))
    assert tr is Transition.NONE and state.last_input_ns == int(10.9 * NS)
    for t in (11.3, 11.399):
        state, tr = check(state, 0.5, int(t * NS), processed=1)
        assert tr is Transition.NONE and not state.timed_out
    state, tr = check(state, 0.5, int(11.4 * NS), processed=1)
    assert tr is Transition.TIMED_OUT and state.timed_out and state.timeouts == 1
    state, tr = check(state, 0.5, 12 * NS, processed=1)
    assert tr is Transition.NONE and state.timed_out  # said once
    state, tr = check(state, 0.5, 13 * NS, processed=2)
    assert tr is Transition.RECOVERED and not state.timed_out and state.last_input_ns == 13 * NS


def test_the_watchdog_restarts_its_count_when_the_clock_goes_back():
    state, _ = check(WatchdogState(), 0.5, 100 * NS, processed=1)
    state, tr = check(state, 0.5, 2 * NS, processed=1)
    assert tr is Transition.NONE and state.last_input_ns == 2 * NS
    assert check(state, 0.5, int(2.6 * NS), processed=1)[1] is Transition.TIMED_OUT
    assert check(state, 0.0, 1000 * NS, processed=1)[1] is Transition.NONE  # 0: off
