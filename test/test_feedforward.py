"""robot_dynamics.feedforward without DDS: the checks, the differentiator, the pipeline against the core, clamping,
the serialized path (the node's, big-endian CDR too), and the batch path (the bag tools') against it.

Inputs are rclpy JointStates serialized by rclpy; `deserialized_values` (rclpy's own deserializer) is the reference
decoding that the pipeline's reader must agree with. test_ros_node.py runs the same code in the node over DDS.
"""

from __future__ import annotations

import math
import os
import re

import numpy as np
import pytest
from bagutil import big_endian
from rclpy.serialization import serialize_message

from robot_dynamics import load_model
from robot_dynamics.cdr import CdrError
from robot_dynamics.cdr.decode import JointStateValues, decode_jointstates
from robot_dynamics.feedforward.acceleration import AccelerationSource, Differentiator
from robot_dynamics.feedforward.checks import (
    JointMatcher,
    Reason,
    Rejection,
    Tally,
    finite_rows,
    non_finite,
    output_order,
    quoted,
    too_old,
)
from robot_dynamics.feedforward.pipeline import FeedforwardPipeline
from robot_dynamics.feedforward.settings import PipelineSettings
from robot_dynamics.ros.messages import deserialized_values, joint_state_from_arrays
from robot_dynamics.ros.model_file import resolve_model_file
from robot_dynamics.ros.processes import ament_prefixes
from robot_dynamics.sources import default_model_path

PANDA = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
NS = 1_000_000_000
ARM_JOINTS = ["joint1", "joint2"]


@pytest.fixture
def ament_path(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("AMENT_PREFIX_PATH", os.pathsep.join(ament_prefixes()))


@pytest.fixture
def arm():
    return load_model(default_model_path())


@pytest.fixture
def panda(ament_path):
    return load_model(resolve_model_file(PANDA), tip_link="panda_hand")


def state_msg(names, q, qd, qdd=(), stamp_ns=5 * NS, frame_id=""):
    return joint_state_from_arrays(names, q, qd, qdd, stamp_ns=stamp_ns, frame_id=frame_id)


def raw_of(msg) -> bytes:
    return bytes(serialize_message(msg))


def evaluate(p: FeedforwardPipeline, msg, now_ns: int | None = None):
    """The node's path: the message's CDR through the pipeline's reader."""
    return p.evaluate_serialized(raw_of(msg), now_ns)


def differentiate(cutoff_hz: float = 50.0) -> PipelineSettings:
    return PipelineSettings(acceleration_source=AccelerationSource.DIFFERENTIATE, cutoff_hz=cutoff_hz)


def assert_same(a, b) -> None:
    """Two results of the pipeline are the same: the same rejection, or every array bit for bit."""
    assert type(a) is type(b)
    if isinstance(a, Rejection):
        assert a == b
        return
    assert (a.stamp_ns, a.frame_id) == (b.stamp_ns, b.frame_id)
    for name in ("position", "velocity", "acceleration", "command", "clamped", "q_model"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
    for name in ("inertia", "coriolis", "gravity", "friction", "external", "total"):
        assert getattr(a.terms, name).tobytes() == getattr(b.terms, name).tobytes(), name


# ---------------------------------------------------------------------------------------------- checks: names, lengths
def test_matcher_finds_model_joints_in_any_order_and_ignores_extras():
    m = JointMatcher(["a", "b", "c"])
    found = m.layout(["x", "c", "a", "y", "b"], (5, 5, 0), False)
    assert found.rejection is None and list(found.index) == [2, 4, 1]
    assert m.layout(["x", "c", "a", "y", "b"], (5, 5, 0), False) is found  # cached per layout
    assert m.layout(["x", "c", "a", "y", "b"], (5, 5, 0), True).rejection.reason == Reason.WRONG_LENGTH


@pytest.mark.parametrize(
    "names, reason, words",
    [
        (["a", "b"], Reason.MISSING_JOINT, ["'c'", "(it has 'a', 'b')"]),
        (["a", "b", "c", "b"], Reason.DUPLICATE_NAME, ["'b'"]),
        (["a", "b", "c", "x", "x"], Reason.DUPLICATE_NAME, ["'x'"]),  # even an ignored joint: the message is malformed
        ([], Reason.EMPTY, ["no joint names"]),
    ],
)
def test_matcher_rejections_name_the_joints(names, reason, words):
    r = JointMatcher(["a", "b", "c"]).layout(names, (len(names),) * 3, True)
    assert r.index is None and r.rejection.reason == reason
    assert all(w in r.rejection.detail for w in words), r.rejection.detail


@pytest.mark.parametrize(
    "lengths, reads_effort, needle",
    [
        ((1, 2, 2), True, "position has 1 values for 2 names"),
        ((2, 3, 2), False, "velocity has 3 values for 2 names"),
        ((2, 2, 0), True, "effort has 0 values for 2 names (acceleration_source 'message' reads q̈ from effort"),
    ],
)
def test_matcher_checks_the_lengths_it_needs(lengths, reads_effort, needle):
    r = JointMatcher(["a", "b"]).layout(["a", "b"], lengths, reads_effort).rejection
    assert r is not None and r.reason == Reason.WRONG_LENGTH and needle in r.detail


def test_output_order_must_list_every_model_joint_once():
    assert list(output_order(["a", "b", "c"], ["c", "a", "b"])) == [2, 0, 1]
    assert list(output_order(["a", "b"], [])) == [0, 1]
    cases = ((["a", "z"], "unknown joint(s) 'z'"), (["a"], "missing model joint(s) 'b'"), (["a", "b", "a"], "repeated"))
    for joints, word in cases:
        with pytest.raises(ValueError, match=re.escape(word)):
            output_order(["a", "b"], joints)


# ---------------------------------------------------------------------------------------------- checks: numbers, age
def test_non_finite_names_the_model_joints_and_the_field():
    z = np.zeros(2)
    assert non_finite(["a", "b"], z, z, z) is None and non_finite(["a", "b"], z, z, None) is None
    r = non_finite(["a", "b"], z, np.array([0.0, math.inf]), None)
    assert r.reason == Reason.NON_FINITE and r.detail == "velocity of 'b' is NaN or Inf"
    assert "effort (q̈) of 'a', 'b'" in non_finite(["a", "b"], z, z, np.array([math.nan, -math.inf])).detail
    rows = np.zeros((3, 2))
    rows[1, 0] = math.nan
    assert finite_rows(rows, np.zeros((3, 2))).tolist() == [True, False, True]


def test_age_check_uses_the_given_clock():
    assert too_old(10 * NS, 10 * NS + NS // 2, 1.0) is None
    assert too_old(10 * NS, 100 * NS, 0.0) is None  # 0: no limit
    r = too_old(10 * NS, 12 * NS, 1.0)
    assert r is not None and r.reason == Reason.TOO_OLD and "2.000 s old" in r.detail


def test_quoted_names_and_the_tally_stay_short():
    assert quoted(["a", "b"]) == "'a', 'b'"
    assert quoted([str(k) for k in range(20)], limit=3) == "'0', '1', '2', … (20 in all)"
    assert quoted(["x" * 100]) == f"'{'x' * 40}…(100 characters)'"
    t = Tally()
    t.add(Rejection(Reason.NON_FINITE, "first"))
    t.add(Rejection(Reason.MISSING_JOINT, "m"), 3)
    t.add(Rejection(Reason.NON_FINITE, "second"))
    assert t.total == 5 and t.summary() == "missing_joint 3 (m); non_finite 2 (first)"
    assert str(Rejection(Reason.TOO_OLD, "d")) == "too_old: d"


# ---------------------------------------------------------------------------------------- reading through the pipeline
BAD = [
    (lambda: state_msg([], [], []), Reason.EMPTY, "no joint names"),
    (lambda: state_msg(ARM_JOINTS, [0.1], [0, 0], [0, 0]), Reason.WRONG_LENGTH, "position has 1 values for 2 names"),
    (lambda: state_msg(ARM_JOINTS, [0.1, 0.2], [0.0], [0, 0]), Reason.WRONG_LENGTH, "velocity has 1"),
    (
        lambda: state_msg(ARM_JOINTS, [0.1, 0.2], [0, 0], []),
        Reason.WRONG_LENGTH,
        "acceleration_source 'message' reads q̈ from effort",
    ),
    (lambda: state_msg(ARM_JOINTS, [math.nan, 0.2], [0, 0], [0, 0]), Reason.NON_FINITE, "position of 'joint1'"),
    (lambda: state_msg(ARM_JOINTS, [0, 0], [0, math.inf], [0, 0]), Reason.NON_FINITE, "velocity of 'joint2'"),
    (lambda: state_msg(ARM_JOINTS, [0, 0], [0, 0], [-math.inf, 0]), Reason.NON_FINITE, "effort (q̈) of 'joint1'"),
    (lambda: state_msg(["joint1", "jx"], [0, 0], [0, 0], [0, 0]), Reason.MISSING_JOINT, "'joint2'"),
    (lambda: state_msg(["joint1", "joint2", "joint1"], [0] * 3, [0] * 3, [0] * 3), Reason.DUPLICATE_NAME, "'joint1'"),
]


@pytest.mark.parametrize("build, reason, needle", BAD)
def test_the_pipeline_rejects_with_a_reason(arm, build, reason, needle):
    r = evaluate(FeedforwardPipeline(arm), build())
    assert isinstance(r, Rejection) and r.reason == reason
    assert needle in r.detail
    # rclpy's decoding of the same bytes gets the same verdict
    assert FeedforwardPipeline(arm).evaluate_one(deserialized_values(raw_of(build()))) == r


def test_bad_values_of_extra_joints_are_ignored_and_no_effort_is_needed_when_not_reading_qdd(arm):
    msg = state_msg(["x", "joint2", "joint1"], [math.nan, 0.2, 0.1], [math.inf, 0.4, 0.3], [], stamp_ns=7 * NS + 5)
    ev = evaluate(FeedforwardPipeline(arm, settings=PipelineSettings(acceleration_source=AccelerationSource.ZERO)), msg)
    assert not isinstance(ev, Rejection)
    assert ev.position.tolist() == [0.1, 0.2] and ev.velocity.tolist() == [0.3, 0.4]
    assert ev.acceleration.tolist() == [0.0, 0.0] and ev.stamp_ns == 7 * NS + 5


def test_plain_arrays_work_as_well_as_decoded_ones(arm):
    """evaluate_one takes any JointStateValues: a list of names and writable numpy arrays too."""
    values = JointStateValues(
        3 * NS + 4, "f", ("joint1", "joint2"), np.array([0.3, -0.7]), np.array([1.1, -0.4]), np.array([0.5, 2.0])
    )
    ev = FeedforwardPipeline(arm).evaluate_one(values)
    assert ev.stamp_ns == 3 * NS + 4 and ev.frame_id == "f"
    assert np.allclose(ev.command, arm.inverse_dynamics([0.3, -0.7], [1.1, -0.4], [0.5, 2.0]).total, atol=1e-12)


# ---------------------------------------------------------------------------------------------- differentiation
def test_differentiator_converges_to_a_constant_acceleration_from_message_stamps():
    d = Differentiator(cutoff_hz=20.0, dof=2)
    a = np.array([1.5, -3.0])
    dt = 0.001
    first = d.update_one(0, np.zeros(2))
    assert np.array_equal(first, np.zeros(2))  # no predecessor: q̈ = 0
    for k in range(1, 500):
        out = d.update_one(int(k * dt * NS), a * k * dt)
    assert np.allclose(out, a, rtol=1e-9)


def test_differentiator_filter_is_the_documented_first_order_lag():
    d = Differentiator(cutoff_hz=5.0, dof=1)
    d.update_one(0, np.array([0.0]))
    out = d.update_one(NS // 100, np.array([1.0]))  # raw (1 − 0)/0.01 = 100
    tau = 1 / (2 * math.pi * 5.0)
    assert out[0] == pytest.approx(100 * 0.01 / (0.01 + tau), rel=1e-12)


def test_differentiator_rejects_backward_stamps_and_recovers_on_the_next_message():
    d = Differentiator(cutoff_hz=1e6, dof=1)  # α ≈ 1: q̈ is the raw difference quotient
    d.update_one(10 * NS, np.array([0.0]))
    d.update_one(11 * NS, np.array([1.0]))
    r = d.update_one(5 * NS, np.array([2.0]))
    assert isinstance(r, Rejection) and r.reason == Reason.STAMP_BACKWARDS and "6.000000 s before" in r.detail
    assert isinstance(d.update_one(5 * NS, np.array([2.0])), Rejection)  # equal stamps cannot be differentiated
    out = d.update_one(6 * NS, np.array([4.0]))  # differentiated against the rejected one: the new time line
    assert out[0] == pytest.approx(2.0, rel=1e-5)


def test_differentiator_needs_a_positive_cutoff():
    with pytest.raises(ValueError, match="must be > 0 Hz"):
        Differentiator(0.0, 2)


def test_the_batch_differentiator_is_the_single_one_bit_for_bit():
    rng = np.random.default_rng(5)
    stamps = np.cumsum(rng.integers(200_000, 3_000_000, 500)).astype(np.int64)
    stamps[[100, 101, 300]] = stamps[[99, 99, 250]]  # equal and backwards stamps
    qd = rng.standard_normal((500, 7))
    one, batch = Differentiator(17.0, 7), Differentiator(17.0, 7)
    got, rejected = [], {}
    for a, b in ((0, 1), (1, 100), (100, 101), (101, 333), (333, 500)):  # the state carries across batches
        values, rej = batch.update(stamps[a:b], qd[a:b])
        got.extend(values)
        rejected.update({a + k: r for k, r in rej.items()})
    for i in range(500):
        expected = one.update_one(int(stamps[i]), qd[i])
        if isinstance(expected, Rejection):
            assert rejected[i] == expected
        else:
            assert i not in rejected and np.array_equal(got[i], expected), i
    assert sorted(rejected) == [100, 101, 300]


# ---------------------------------------------------------------------------------------------- the pipeline
def test_pipeline_equals_the_core_with_shuffled_and_extra_joints(arm):
    p = FeedforwardPipeline(arm)
    q, qd, qdd = np.array([0.3, -0.7]), np.array([1.1, -0.4]), np.array([0.5, 2.0])
    ev = evaluate(p, state_msg(["extra", "joint2", "joint1"], [9, q[1], q[0]], [9, qd[1], qd[0]], [9, qdd[1], qdd[0]]))
    assert not isinstance(ev, Rejection)
    ref = arm.inverse_dynamics(q, qd, qdd)
    for name in ("inertia", "coriolis", "gravity", "friction", "external"):
        assert np.allclose(getattr(ev.terms, name), getattr(ref, name), atol=1e-12)
    assert np.allclose(ev.command, ref.total, atol=1e-12)
    assert ev.position.tolist() == q.tolist() and ev.velocity.tolist() == qd.tolist()


def test_pipeline_outputs_follow_the_joints_order(arm):
    p = FeedforwardPipeline(arm, joints=["joint2", "joint1"])
    ev = evaluate(p, state_msg(ARM_JOINTS, [0.3, -0.7], [1.1, -0.4], [0.5, 2.0]))
    ref = arm.inverse_dynamics([0.3, -0.7], [1.1, -0.4], [0.5, 2.0])
    assert p.joint_names == ["joint2", "joint1"]
    assert np.allclose(ev.command, ref.total[::-1], atol=1e-12) and ev.q_model.tolist() == [0.3, -0.7]
    assert np.allclose(p.mass_matrix(ev), arm.mass_matrix([0.3, -0.7])[::-1, ::-1], atol=1e-12)


def test_pipeline_acceleration_sources(arm):
    q, qd = [0.3, -0.7], [1.1, -0.4]
    zero = FeedforwardPipeline(arm, settings=PipelineSettings(acceleration_source=AccelerationSource.ZERO))
    ev = evaluate(zero, state_msg(ARM_JOINTS, q, qd, []))  # effort not needed
    assert np.allclose(ev.command, arm.inverse_dynamics(q, qd, [0, 0]).total, atol=1e-12)
    diff = FeedforwardPipeline(arm, settings=differentiate(cutoff_hz=1e7))
    evaluate(diff, state_msg(ARM_JOINTS, q, [0.0, 0.0], [], stamp_ns=NS))
    ev = evaluate(diff, state_msg(ARM_JOINTS, q, [0.01, -0.02], [], stamp_ns=NS + NS // 100))
    assert np.allclose(ev.acceleration, [1.0, -2.0], rtol=1e-4)
    r = evaluate(diff, state_msg(ARM_JOINTS, q, qd, [], stamp_ns=NS))
    assert isinstance(r, Rejection) and r.reason == Reason.STAMP_BACKWARDS


def test_new_settings_restart_the_filter_and_a_new_model_takes_effect_on_the_next_input(arm):
    p = FeedforwardPipeline(arm, settings=differentiate(cutoff_hz=1e7))
    evaluate(p, state_msg(ARM_JOINTS, [0, 0], [0.0, 0.0], stamp_ns=NS))
    assert np.any(evaluate(p, state_msg(ARM_JOINTS, [0, 0], [1.0, 1.0], stamp_ns=2 * NS)).acceleration)
    p.settings = differentiate(cutoff_hz=10.0)
    assert evaluate(p, state_msg(ARM_JOINTS, [0, 0], [5.0, 5.0], stamp_ns=NS)).acceleration.tolist() == [0.0, 0.0]
    heavier = arm.with_payload(2.0, [0.05, 0.0, 0.0])
    p.model = heavier
    ev = evaluate(p, state_msg(ARM_JOINTS, [0.3, 0.1], [5.0, 5.0], stamp_ns=NS + 1))
    assert np.array_equal(ev.terms.gravity, heavier.inverse_dynamics([0.3, 0.1], [5.0, 5.0], ev.acceleration).gravity)
    assert not np.allclose(ev.terms.gravity, arm.inverse_dynamics([0.3, 0.1], [0, 0], [0, 0]).gravity)
    with pytest.raises(ValueError, match="same joints"):
        p.model = load_model(resolve_model_file("package://robot_dynamics/config/puma560.yaml"))


def test_pipeline_max_input_age(arm):
    p = FeedforwardPipeline(arm, settings=PipelineSettings(max_input_age=0.5))
    msg = state_msg(ARM_JOINTS, [0, 0], [0, 0], [0, 0], stamp_ns=10 * NS)
    assert not isinstance(evaluate(p, msg, now_ns=10 * NS + NS // 4), Rejection)
    assert not isinstance(evaluate(p, msg), Rejection)  # no clock given: no age
    r = evaluate(p, msg, now_ns=11 * NS)
    assert isinstance(r, Rejection) and r.reason == Reason.TOO_OLD


def test_pipeline_never_returns_a_non_finite_result(arm):
    r = evaluate(FeedforwardPipeline(arm), state_msg(ARM_JOINTS, [0, 0], [1e200, 1e200], [0, 0]))
    assert isinstance(r, Rejection) and r.reason == Reason.NON_FINITE_RESULT


def test_pipeline_clamps_to_urdf_effort_limits_and_reports_which(panda):
    p = FeedforwardPipeline(panda)
    names = panda.joint_names
    q, qd, qdd = np.zeros(7), np.zeros(7), np.full(7, 200.0)
    ev = evaluate(p, state_msg(names, q, qd, qdd))
    limits = panda.effort_limits
    tau = panda.inverse_dynamics(q, qd, qdd).total
    assert np.array_equal(ev.command, np.clip(tau, -limits, limits))
    assert ev.clamped.tolist() == (np.abs(tau) > limits).tolist() and ev.clamped.any()
    assert np.allclose(ev.terms.total, tau, atol=1e-12)  # the terms stay unclamped
    off = evaluate(
        FeedforwardPipeline(panda, settings=PipelineSettings(clamp_to_effort_limits=False)),
        state_msg(names, q, qd, qdd),
    )
    assert np.array_equal(off.command, tau) and not off.clamped.any()


def test_the_pipelines_terms_are_the_cores_bit_for_bit(arm, panda):
    """The node and the bag tools compute through the model's own inverse_dynamics: its numbers, not a copy."""
    rng = np.random.default_rng(7)
    for model in (arm, panda):
        loaded = model.with_friction(0.3, 0.2).with_wrench([1.0, -2.0, 3.0], [0.1, 0.0, -0.2], "tip")
        for m in (model, loaded):
            p = FeedforwardPipeline(m)
            for _ in range(20):
                q, qd, qdd = (rng.uniform(-2, 2, m.dof) for _ in range(3))
                ev = evaluate(p, state_msg(m.joint_names, q, qd, qdd))
                ref = m.inverse_dynamics(q, qd, qdd)
                for name in ("inertia", "coriolis", "gravity", "friction", "external", "total"):
                    assert np.array_equal(getattr(ev.terms, name), getattr(ref, name)), name
        assert np.any(ev.terms.friction) and np.any(ev.terms.external)


# ---------------------------------------------------------------------------------------------- the serialized path
def test_the_reader_path_equals_rclpys_decoding_bit_for_bit(arm):
    """evaluate_serialized (the node's raw subscription) gives what rclpy's decoding of the bytes gives."""
    rng = np.random.default_rng(3)
    p_raw, p_rclpy = (FeedforwardPipeline(arm, joints=["joint2", "joint1"]) for _ in range(2))
    layouts = [ARM_JOINTS, ["extra", "joint2", "joint1"], ["joint2", "joint1"]]
    for k in range(12):  # layouts alternate, so the reader re-parses and switches back
        names = layouts[k % 3]
        arrays = (rng.uniform(-2, 2, len(names)) for _ in range(3))
        raw = raw_of(state_msg(names, *arrays, stamp_ns=k * NS + 7, frame_id="base" if k % 2 else ""))
        a, b = p_raw.evaluate_serialized(raw), p_rclpy.evaluate_one(deserialized_values(raw))
        assert not isinstance(a, Rejection) and a.frame_id == ("base" if k % 2 else "")
        assert_same(a, b)


def test_the_serialized_path_reads_big_endian_and_rejects_what_is_no_jointstate(arm):
    raw = raw_of(state_msg(ARM_JOINTS, [0.3, -0.7], [1.1, -0.4], [0.5, 2.0]))
    p = FeedforwardPipeline(arm)
    assert_same(p.evaluate_serialized(big_endian(raw)), p.evaluate_serialized(raw))
    xcdr2 = p.evaluate_serialized(b"\x00\x11" + raw[2:])
    assert isinstance(xcdr2, Rejection) and xcdr2.reason == Reason.UNDECODABLE and "not plain CDR" in xcdr2.detail
    for garbage in (b"", b"\x00\x01\x00\x00" + b"\xff" * 40, b"\x00\x00\x00\x00" + b"\xff" * 40):  # LE, then BE
        r = p.evaluate_serialized(garbage)
        assert isinstance(r, Rejection) and r.reason == Reason.UNDECODABLE
        assert r.detail.startswith(f"{len(garbage)} bytes that are not a sensor_msgs/JointState in CDR (")
        assert not re.search(r"\.(c|cpp):\d+", r.detail)  # no C/C++ source locations in the warning


def test_the_serialized_path_reads_strings_as_rclpy_does(arm):
    """A NUL inside a name ends it, and a name that is not UTF-8 reads as in rclpy (U+FFFD).

    The same verdict either way.
    """
    p = FeedforwardPipeline(arm)
    raw = bytearray(raw_of(state_msg(ARM_JOINTS, [0.3, -0.7], [1.1, -0.4], [0.5, 2.0])))
    with_nul = bytearray(raw)
    at = with_nul.find(b"joint2")
    with_nul[at + 4 : at + 6] = b"\0x"  # "join\0x": rclpy reads "join"
    not_utf8 = bytearray(raw)
    not_utf8[not_utf8.find(b"joint1")] = 0xFF
    for data in (bytes(raw), bytes(with_nul), bytes(not_utf8)):
        try:
            reference = p.evaluate_one(deserialized_values(data))
        except CdrError as exc:  # rclpy cannot read it either: then it must be undecodable
            reference = exc
        got = p.evaluate_serialized(data)
        if isinstance(reference, CdrError):
            assert isinstance(got, Rejection) and got.reason == Reason.UNDECODABLE
        else:
            assert_same(got, reference)
    r = p.evaluate_serialized(bytes(with_nul))
    assert isinstance(r, Rejection) and r.reason == Reason.MISSING_JOINT  # "join" is not a joint of the arm


# ---------------------------------------------------------------------------------------------- the batch path
def _mixed_stream(model, n: int, seed: int):
    """Serialized JointStates for `model`: two frame_ids, an extra joint, shuffled names, large q̈ now and then,
    and one bad input of each kind that a batch can meet."""
    rng = np.random.default_rng(seed)
    names, n_joints = model.joint_names, model.dof
    z = np.zeros(n_joints)
    bad = {
        5: lambda t: state_msg(names, np.full(n_joints, math.nan), z, z, t),
        9: lambda t: state_msg(names[1:], z[1:], z[1:], z[1:], t),
        13: lambda t: state_msg(names, z, np.full(n_joints, 1e200), z, t),
        21: lambda t: state_msg(names, z, z, [], NS),  # no effort, and a stamp that goes back
        25: lambda t: state_msg([], [], [], [], t),
    }
    msgs = []
    stamp = NS
    for k in range(n):
        stamp += int(rng.integers(500_000, 2_000_000))
        q, qd, qdd = (rng.uniform(-1, 1, n_joints) for _ in range(3))
        if k in bad:
            msgs.append(raw_of(bad[k](stamp)))
        elif k == 17:
            msgs.append(b"\x00\x01\x00\x00\x01")
        elif k % 3 == 1:  # another layout: shuffled, with an extra joint
            order = list(rng.permutation(n_joints + 1))
            full = [names[i] if i < n_joints else "gripper" for i in order]
            extra = [np.append(a, 0.5)[order] for a in (q, qd, qdd)]
            msgs.append(raw_of(state_msg(full, *extra, stamp_ns=stamp, frame_id="other")))
        else:
            msgs.append(raw_of(state_msg(names, q, qd, 200.0 * qdd if k % 7 == 0 else qdd, stamp_ns=stamp)))
    return msgs


@pytest.mark.parametrize("source", list(AccelerationSource))
def test_a_batch_gives_each_inputs_evaluation_bit_for_bit_and_the_same_rejections(panda, source):
    model = panda.with_friction(0.2, 0.1).with_wrench([0.0, 0.0, -5.0], [0.1, 0.0, 0.0], "base")
    joints = list(reversed(model.joint_names))
    settings = PipelineSettings(acceleration_source=source, cutoff_hz=30.0)
    msgs = _mixed_stream(model, 60, seed=11)
    one, batch = (FeedforwardPipeline(model, joints, settings) for _ in range(2))
    tally = Tally()
    results = []
    for a, b in ((0, 7), (7, 8), (8, 40), (40, 60)):  # the differentiator's state carries from batch to batch
        results.append((a, batch.evaluate_batch(decode_jointstates(msgs[a:b]), tally, mass_matrix=True)))
    expected, reasons = {}, Tally()
    for i, raw in enumerate(msgs):
        ev = one.evaluate_serialized(raw)
        if isinstance(ev, Rejection):
            reasons.add(ev)
        else:
            expected[i] = ev
    assert dict(tally.counts) == dict(reasons.counts) and tally.total == len(msgs) - len(expected)
    assert {"non_finite", "missing_joint", "non_finite_result", "undecodable", "empty"} <= set(tally.counts)
    got = {}
    for start, result in results:
        for part in result.runs():
            assert len({int(g) for g in part.layout}) == 1  # a run has one frame_id
            for row, i in enumerate(part.index.tolist()):
                got[start + i] = (part, row)
    assert sorted(got) == sorted(expected)
    for i, ev in expected.items():
        part, row = got[i]
        assert part.frame_ids[int(part.layout[row])] == ev.frame_id and part.stamp_ns[row] == ev.stamp_ns
        for name in ("position", "velocity", "acceleration", "command", "clamped"):
            assert getattr(part, name)[row].tobytes() == getattr(ev, name).tobytes(), (i, name)
        for name in ("inertia", "coriolis", "gravity", "friction", "external", "total"):
            assert getattr(part.terms, name)[row].tobytes() == getattr(ev.terms, name).tobytes(), (i, name)
        assert part.mass_matrix[row].tobytes() == one.mass_matrix(ev).tobytes()
    if source == AccelerationSource.MESSAGE:
        assert any(result.clamped.any() for _, result in results)


def test_the_pipeline_and_the_codec_import_no_ros_module():
    """robot_dynamics.cdr and robot_dynamics.feedforward run where no ROS is installed (a plain venv)."""
    import subprocess
    import sys
    from pathlib import Path

    code = (
        "import sys, numpy as np, robot_dynamics as r\n"
        "from robot_dynamics.cdr.encode import jointstates\n"
        "from robot_dynamics.cdr.decode import decode_jointstates\n"
        "from robot_dynamics.feedforward.checks import Tally\n"
        "from robot_dynamics.feedforward.outputs import PER_INPUT, Encoder\n"
        "from robot_dynamics.feedforward.pipeline import FeedforwardPipeline\n"
        "import robot_dynamics.feedforward.trajectory, robot_dynamics.feedforward.timeout\n"
        "m = r.load_model(r.default_model_path())\n"
        "raw = jointstates(np.arange(3), m.joint_names, position=np.ones((3, 2)), velocity=np.ones((3, 2)),\n"
        "                  effort=np.ones((3, 2))).rows()\n"
        "p = FeedforwardPipeline(m)\n"
        "ev = p.evaluate_serialized(raw[0].tobytes())\n"
        "batch = p.evaluate_batch(decode_jointstates([row.tobytes() for row in raw]), Tally())\n"
        "assert batch.count == 3 and all(Encoder(p.joint_names).one(o, ev, p.mass_matrix(ev)) for o in PER_INPUT)\n"
        "roots = ('rclpy', 'rosidl_runtime_py', 'sensor_msgs', 'std_msgs', 'builtin_interfaces', 'rosbags')\n"
        "print(sorted(n for n in sys.modules if n.split('.')[0] in roots))\n"
    )
    root = Path(__file__).resolve().parent.parent
    result = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"
