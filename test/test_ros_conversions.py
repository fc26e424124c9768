"""The node's message side without DDS: JointState ↔ arrays, validation reasons, q̈ sources, output messages,
parameters and diagnostics. (test_ros_node.py runs the same code in the node process over DDS.)"""

from __future__ import annotations

import math
import re
import os

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from robot_dynamics import load_model
from robot_dynamics.errors import ModelError
from robot_dynamics.ros import conversions as conv
from robot_dynamics.ros.conversions import (
    AccelerationSource,
    FeedforwardPipeline,
    JointMatcher,
    PipelineSettings,
    Reason,
    Rejection,
    VelocityDifferentiator,
    build_outputs,
    joint_state_arrays,
    joint_state_from_arrays,
    read_joint_state,
    read_joint_values,
)
from robot_dynamics.ros.jointstate_cdr import CdrError, JointStateReader, decode_jointstate
from robot_dynamics.ros.diagnostics import NodeStatistics, Throttle, TimingWindow, percentiles_us
from robot_dynamics.ros.parameters import ConfigError, RuntimeConfig, apply_to_model, resolve_model_file
from robot_dynamics.ros.processes import ament_prefixes
from robot_dynamics.sources import default_model_path

PANDA = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
NS = 1_000_000_000


@pytest.fixture
def ament_path(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("AMENT_PREFIX_PATH", os.pathsep.join(ament_prefixes()))


@pytest.fixture
def arm():
    return load_model(default_model_path())


@pytest.fixture
def panda(ament_path):
    return load_model(resolve_model_file(PANDA), tip_link="panda_hand")


def state_msg(names, q, qd, qdd=(), stamp_ns=5 * NS):
    return joint_state_from_arrays(names, q, qd, qdd, stamp_ns=stamp_ns)


# ---------------------------------------------------------------------------------------------- names
def test_matcher_finds_model_joints_in_any_order_and_ignores_extras():
    m = JointMatcher(["a", "b", "c"])
    idx = m.indices(["x", "c", "a", "y", "b"])
    assert list(idx) == [2, 4, 1]
    assert m.indices(["x", "c", "a", "y", "b"]) is idx  # cached per name list


@pytest.mark.parametrize(
    "names, reason, words",
    [
        (["a", "b"], Reason.MISSING_JOINT, ["'c'"]),
        (["a", "b", "c", "b"], Reason.DUPLICATE_NAME, ["'b'"]),
        (["a", "b", "c", "x", "x"], Reason.DUPLICATE_NAME, ["'x'"]),  # even an ignored joint: the message is malformed
    ],
)
def test_matcher_rejections_name_the_joints(names, reason, words):
    r = JointMatcher(["a", "b", "c"]).indices(names)
    assert isinstance(r, Rejection) and r.reason == reason
    assert all(w in r.detail for w in words)


def test_output_order_must_list_every_model_joint_once():
    assert list(conv.output_order(["a", "b", "c"], ["c", "a", "b"])) == [2, 0, 1]
    assert list(conv.output_order(["a", "b"], [])) == [0, 1]
    for joints, word in ((["a", "z"], "unknown joint(s) 'z'"), (["a"], "missing model joint(s) 'b'"), (["a", "b", "a"], "repeated")):
        with pytest.raises(ValueError, match=re.escape(word)):
            conv.output_order(["a", "b"], joints)


# ---------------------------------------------------------------------------------------------- reading
@pytest.mark.parametrize(
    "build, reason, needle",
    [
        (lambda: state_msg([], [], []), Reason.EMPTY, "no joint names"),
        (lambda: state_msg(["j1", "j2"], [0.1], [0, 0], [0, 0]), Reason.WRONG_LENGTH, "position has 1 values for 2 names"),
        (lambda: state_msg(["j1", "j2"], [0.1, 0.2], [0.0], [0, 0]), Reason.WRONG_LENGTH, "velocity has 1"),
        (lambda: state_msg(["j1", "j2"], [0.1, 0.2], [0, 0], []), Reason.WRONG_LENGTH, "acceleration_source 'message' reads q̈ from effort"),
        (lambda: state_msg(["j1", "j2"], [math.nan, 0.2], [0, 0], [0, 0]), Reason.NON_FINITE, "position of 'j1'"),
        (lambda: state_msg(["j1", "j2"], [0, 0], [0, math.inf], [0, 0]), Reason.NON_FINITE, "velocity of 'j2'"),
        (lambda: state_msg(["j1", "j2"], [0, 0], [0, 0], [-math.inf, 0]), Reason.NON_FINITE, "effort (q̈) of 'j1'"),
        (lambda: state_msg(["j1", "jx"], [0, 0], [0, 0], [0, 0]), Reason.MISSING_JOINT, "'j2'"),
        (lambda: state_msg(["j1", "j2", "j1"], [0, 0, 0], [0, 0, 0], [0, 0, 0]), Reason.DUPLICATE_NAME, "'j1'"),
    ],
)
def test_read_joint_state_rejects_with_a_reason(build, reason, needle):
    r = read_joint_state(build(), JointMatcher(["j1", "j2"]), effort_is_acceleration=True)
    assert isinstance(r, Rejection) and r.reason == reason
    assert needle in r.detail
    # The node's path: the same message as CDR bytes, decoded without a message object, gets the same verdict.
    values = JointStateReader().read(bytes(serialize_message(build())))
    assert read_joint_values(values, JointMatcher(["j1", "j2"]), effort_is_acceleration=True) == r


def test_read_joint_state_ignores_bad_values_of_extra_joints_and_needs_no_effort_when_not_reading_qdd():
    msg = state_msg(["x", "j2", "j1"], [math.nan, 0.2, 0.1], [math.inf, 0.4, 0.3], [], stamp_ns=7 * NS + 5)
    s = read_joint_state(msg, JointMatcher(["j1", "j2"]), effort_is_acceleration=False)
    assert not isinstance(s, Rejection)
    assert s.q.tolist() == [0.1, 0.2] and s.qd.tolist() == [0.3, 0.4] and s.qdd is None
    assert s.stamp_ns == 7 * NS + 5


def test_age_check_uses_the_given_clock():
    assert conv.check_age(10 * NS, 10 * NS + NS // 2, 1.0) is None
    assert conv.check_age(10 * NS, 100 * NS, 0.0) is None  # 0: no limit
    r = conv.check_age(10 * NS, 12 * NS, 1.0)
    assert r is not None and r.reason == Reason.TOO_OLD and "2.000 s old" in r.detail


# ---------------------------------------------------------------------------------------------- differentiation
def test_differentiator_converges_to_a_constant_acceleration_from_message_stamps():
    d = VelocityDifferentiator(cutoff_hz=20.0)
    a = np.array([1.5, -3.0])
    dt = 0.001
    first = d.update(0, np.zeros(2))
    assert np.array_equal(first, np.zeros(2))  # no predecessor: q̈ = 0
    for k in range(1, 500):
        out = d.update(int(k * dt * NS), a * k * dt)
    assert np.allclose(out, a, rtol=1e-9)


def test_differentiator_filter_is_the_documented_first_order_lag():
    d = VelocityDifferentiator(cutoff_hz=5.0)
    d.update(0, np.array([0.0]))
    out = d.update(NS // 100, np.array([1.0]))  # raw (1 − 0)/0.01 = 100
    tau = 1 / (2 * math.pi * 5.0)
    assert out[0] == pytest.approx(100 * 0.01 / (0.01 + tau), rel=1e-12)


def test_differentiator_rejects_backward_stamps_and_recovers_on_the_next_message():
    d = VelocityDifferentiator(cutoff_hz=1e6)  # α ≈ 1: q̈ is the raw difference quotient
    d.update(10 * NS, np.array([0.0]))
    d.update(11 * NS, np.array([1.0]))
    r = d.update(5 * NS, np.array([2.0]))
    assert isinstance(r, Rejection) and r.reason == Reason.STAMP_BACKWARDS
    assert isinstance(d.update(5 * NS, np.array([2.0])), Rejection)  # equal stamps cannot be differentiated either
    out = d.update(6 * NS, np.array([4.0]))  # differentiated against the rejected one: the new time line
    assert out[0] == pytest.approx(2.0, rel=1e-5)


# ---------------------------------------------------------------------------------------------- the pipeline
def test_pipeline_equals_the_core_with_shuffled_and_extra_joints(arm):
    p = FeedforwardPipeline(arm)
    q, qd, qdd = np.array([0.3, -0.7]), np.array([1.1, -0.4]), np.array([0.5, 2.0])
    msg = state_msg(["extra", "joint2", "joint1"], [9, q[1], q[0]], [9, qd[1], qd[0]], [9, qdd[1], qdd[0]])
    ev = p.evaluate(msg)
    assert not isinstance(ev, Rejection)
    ref = arm.inverse_dynamics(q, qd, qdd)
    for name in ("inertia", "coriolis", "gravity", "friction", "external"):
        assert np.allclose(getattr(ev.terms, name), getattr(ref, name), atol=1e-12)
    assert np.allclose(ev.command, ref.total, atol=1e-12)
    assert ev.position.tolist() == q.tolist() and ev.velocity.tolist() == qd.tolist()


def test_pipeline_outputs_follow_the_joints_order(arm):
    p = FeedforwardPipeline(arm, joints=["joint2", "joint1"])
    ev = p.evaluate(state_msg(["joint1", "joint2"], [0.3, -0.7], [1.1, -0.4], [0.5, 2.0]))
    ref = arm.inverse_dynamics([0.3, -0.7], [1.1, -0.4], [0.5, 2.0])
    assert p.joint_names == ["joint2", "joint1"]
    assert np.allclose(ev.command, ref.total[::-1], atol=1e-12)
    D = p.mass_matrix(ev)
    assert np.allclose(D, arm.mass_matrix([0.3, -0.7])[::-1, ::-1], atol=1e-12)


def test_pipeline_acceleration_sources(arm):
    q, qd = [0.3, -0.7], [1.1, -0.4]
    zero = FeedforwardPipeline(arm, settings=PipelineSettings(acceleration_source=AccelerationSource.ZERO))
    ev = zero.evaluate(state_msg(["joint1", "joint2"], q, qd, []))  # effort not needed
    assert np.allclose(ev.command, arm.inverse_dynamics(q, qd, [0, 0]).total, atol=1e-12)
    diff = FeedforwardPipeline(arm, settings=PipelineSettings(acceleration_source=AccelerationSource.DIFFERENTIATE, cutoff_hz=1e7))
    diff.evaluate(state_msg(["joint1", "joint2"], q, [0.0, 0.0], [], stamp_ns=NS))
    ev = diff.evaluate(state_msg(["joint1", "joint2"], q, [0.01, -0.02], [], stamp_ns=NS + NS // 100))
    assert np.allclose(ev.acceleration, [1.0, -2.0], rtol=1e-4)
    r = diff.evaluate(state_msg(["joint1", "joint2"], q, qd, [], stamp_ns=NS))
    assert isinstance(r, Rejection) and r.reason == Reason.STAMP_BACKWARDS


def test_pipeline_max_input_age(arm):
    p = FeedforwardPipeline(arm, settings=PipelineSettings(max_input_age=0.5))
    msg = state_msg(["joint1", "joint2"], [0, 0], [0, 0], [0, 0], stamp_ns=10 * NS)
    assert not isinstance(p.evaluate(msg, now_ns=10 * NS + NS // 4), Rejection)
    r = p.evaluate(msg, now_ns=11 * NS)
    assert isinstance(r, Rejection) and r.reason == Reason.TOO_OLD


def test_pipeline_never_returns_a_non_finite_result(arm):
    r = FeedforwardPipeline(arm).evaluate(state_msg(["joint1", "joint2"], [0, 0], [1e200, 1e200], [0, 0]))
    assert isinstance(r, Rejection) and r.reason == Reason.NON_FINITE_RESULT


def test_pipeline_clamps_to_urdf_effort_limits_and_reports_which(panda):
    p = FeedforwardPipeline(panda)
    names = panda.joint_names
    q, qd, qdd = np.zeros(7), np.zeros(7), np.full(7, 200.0)
    ev = p.evaluate(state_msg(names, q, qd, qdd))
    limits = panda.effort_limits
    tau = panda.inverse_dynamics(q, qd, qdd).total
    assert np.array_equal(ev.command, np.clip(tau, -limits, limits))
    assert ev.clamped.tolist() == (np.abs(tau) > limits).tolist() and ev.clamped.any()
    assert np.allclose(ev.terms.total, tau, atol=1e-12)  # the terms stay unclamped
    off = FeedforwardPipeline(panda, settings=PipelineSettings(clamp_to_effort_limits=False)).evaluate(state_msg(names, q, qd, qdd))
    assert np.array_equal(off.command, tau) and not off.clamped.any()


# ---------------------------------------------------------------------------------------------- output messages
def test_build_outputs_messages(arm):
    arm = arm.with_friction(viscous=0.5)
    p = FeedforwardPipeline(arm)
    ev = p.evaluate(state_msg(["joint2", "joint1"], [-0.7, 0.3], [-0.4, 1.1], [2.0, 0.5], stamp_ns=42 * NS + 17))
    out = build_outputs(ev, p.joint_names, p.mass_matrix(ev))
    ref = arm.inverse_dynamics([0.3, -0.7], [1.1, -0.4], [0.5, 2.0])
    assert list(out.effort_commands.data) == ev.command.tolist()
    assert out.torques.header.stamp.sec == 42 and out.torques.header.stamp.nanosec == 17
    assert out.torques.name == ["joint1", "joint2"]
    assert list(out.torques.position) == [0.3, -0.7] and list(out.torques.velocity) == [1.1, -0.4]
    assert set(out.terms) == {"inertia", "coriolis", "gravity", "friction"}  # no wrench configured: no external
    for name, msg in out.terms.items():
        assert np.allclose(msg.effort, getattr(ref, name), atol=1e-12)
        assert msg.header.stamp == out.torques.header.stamp
    mm = out.mass_matrix
    assert [d.size for d in mm.layout.dim] == [2, 2] and [d.stride for d in mm.layout.dim] == [4, 2]
    assert np.allclose(np.array(mm.data).reshape(2, 2), arm.mass_matrix([0.3, -0.7]), atol=1e-12)
    assert set(out.by_topic()) == {"effort_commands", "~/torques", "~/inertia", "~/coriolis", "~/gravity", "~/friction", "~/mass_matrix"}


def test_joint_state_arrays_reads_outputs_back():
    msg = state_msg(["b", "a"], [2.0, 1.0], [20.0, 10.0], [])
    pos, vel, eff = joint_state_arrays(msg, ["a", "b"])
    assert pos.tolist() == [1.0, 2.0] and vel.tolist() == [10.0, 20.0] and eff.size == 0
    with pytest.raises(ValueError, match="'c'"):
        joint_state_arrays(msg, ["c"])


def test_reads_rosbags_style_messages_too(arm):
    """Duck typing: numpy arrays and plain attribute objects (as rosbags deserialises) work like rclpy messages."""

    class Obj:
        def __init__(self, **kw):
            self.__dict__.update(kw)

    msg = Obj(
        header=Obj(stamp=Obj(sec=3, nanosec=4), frame_id=""),
        name=["joint1", "joint2"],
        position=np.array([0.3, -0.7]),
        velocity=np.array([1.1, -0.4]),
        effort=np.array([0.5, 2.0]),
    )
    ev = FeedforwardPipeline(arm).evaluate(msg)
    assert ev.stamp_ns == 3 * NS + 4
    assert np.allclose(ev.command, arm.inverse_dynamics([0.3, -0.7], [1.1, -0.4], [0.5, 2.0]).total, atol=1e-12)


def test_the_serialized_path_equals_the_message_path_bit_for_bit(arm):
    """evaluate_serialized (the node's raw subscription) gives evaluate's Evaluation for the same message."""
    rng = np.random.default_rng(3)
    p_msg, p_raw = FeedforwardPipeline(arm, joints=["joint2", "joint1"]), FeedforwardPipeline(arm, joints=["joint2", "joint1"])
    layouts = [["joint1", "joint2"], ["extra", "joint2", "joint1"], ["joint2", "joint1"]]
    for k in range(12):  # layouts alternate, so the reader re-parses and switches back
        names = layouts[k % 3]
        msg = state_msg(names, rng.uniform(-2, 2, len(names)), rng.uniform(-2, 2, len(names)), rng.uniform(-2, 2, len(names)), stamp_ns=k * NS + 7)
        msg.header.frame_id = "base" if k % 2 else ""
        a, b = p_msg.evaluate(msg), p_raw.evaluate_serialized(bytes(serialize_message(msg)))
        assert a.stamp_ns == b.stamp_ns and a.frame_id == b.frame_id
        for name in ("position", "velocity", "acceleration", "command"):
            assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
        assert a.terms.total.tobytes() == b.terms.total.tobytes()


def test_the_serialized_path_falls_back_to_rclpy_and_rejects_what_neither_reads(arm):
    from bagutil import typestore

    ts = typestore()
    msg = state_msg(["joint1", "joint2"], [0.3, -0.7], [1.1, -0.4], [0.5, 2.0])
    T = ts.types["sensor_msgs/msg/JointState"]
    big_endian = bytes(ts.serialize_cdr(ts.deserialize_cdr(bytes(serialize_message(msg)), T.__msgtype__), T.__msgtype__, little_endian=False))
    with pytest.raises(CdrError, match="not little-endian"):
        JointStateReader().read(big_endian)
    p = FeedforwardPipeline(arm)
    assert p.evaluate_serialized(big_endian).command.tobytes() == p.evaluate(msg).command.tobytes()
    for garbage in (b"", b"\x00\x01\x00\x00" + b"\xff" * 40, b"\x00\x00\x00\x00" + b"\xff" * 40):  # LE, then BE
        r = p.evaluate_serialized(garbage)
        assert isinstance(r, Rejection) and r.reason == Reason.UNDECODABLE and f"{len(garbage)} bytes" in r.detail
        assert not re.search(r"\.(c|cpp):\d+", r.detail)  # no C/C++ source locations in the warning


def test_the_serialized_path_reads_strings_as_rclpy_does(arm):
    """A NUL inside a name ends it, and a name that is not UTF-8 is rclpy's to decode: the same verdict either way."""
    p = FeedforwardPipeline(arm)
    raw = bytearray(serialize_message(state_msg(["joint1", "joint2"], [0.3, -0.7], [1.1, -0.4], [0.5, 2.0])))
    with_nul = bytearray(raw)
    at = with_nul.find(b"joint2")
    with_nul[at + 4 : at + 6] = b"\0x"[:2]  # "join\0x": rclpy reads "join"
    not_utf8 = bytearray(raw)
    not_utf8[not_utf8.find(b"joint1")] = 0xFF
    for data in (bytes(raw), bytes(with_nul), bytes(not_utf8)):
        a, b = p.evaluate(deserialize_message(data, JointState)), p.evaluate_serialized(data)
        assert type(a) is type(b)
        if isinstance(a, Rejection):
            assert (a.reason, a.detail) == (b.reason, b.detail)
        else:
            assert a.command.tobytes() == b.command.tobytes()
    assert isinstance(p.evaluate_serialized(bytes(with_nul)), Rejection)  # "join" is not a joint of the arm


def test_the_reader_keeps_a_layout_but_never_trusts_it_blindly():
    names = ["a", "bb", "c"]
    raw = bytearray(serialize_message(state_msg(names, [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0], stamp_ns=3 * NS + 9)))
    reader = JointStateReader()
    first = reader.read(bytes(raw))
    assert first.names == tuple(names) and first.stamp_ns == 3 * NS + 9 and first.effort.tolist() == [7.0, 8.0, 9.0]
    # encapsulation 4, stamp 8, frame_id "" (length 4, NUL 1), 3 padding, name count 4, "a" (length 4, "a\0" 2):
    padding = 4 + 8 + 5 + 3 + 4 + 6  # then 2 bytes of padding before the length of "bb"
    raw[padding] ^= 0xAA  # padding is left as the buffer had it (rclpy's serializer does too): still the same layout
    assert reader.read(bytes(raw)).position.tolist() == [1.0, 2.0, 3.0]
    same_size = bytes(serialize_message(state_msg(["c", "bb", "a"], [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0])))
    assert len(same_size) == len(raw) and reader.read(same_size).names == ("c", "bb", "a")
    no_effort = bytes(serialize_message(state_msg(names, [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [])))
    got, ref = reader.read(no_effort), decode_jointstate(no_effort)
    assert got.names == ref.names and got.velocity.tolist() == ref.velocity.tolist() == [4.0, 5.0, 6.0] and got.effort.size == 0
    with pytest.raises(CdrError, match="truncated"):
        reader.read(bytes(raw[:-9]))


# ---------------------------------------------------------------------------------------------- parameters
def test_runtime_config_checks_shapes_and_choices():
    base = RuntimeConfig()
    assert base.with_changes({"payload.mass": 2.0}).payload_mass == 2.0
    for changes, needle in (
        ({"gravity": [0.0, 0.0]}, "gravity must be 3 numbers"),
        ({"payload.inertia": [1.0]}, "payload.inertia must be 6 numbers"),
        ({"acceleration_source": "sometimes"}, "acceleration_source must be one of message, differentiate, zero"),
        ({"wrench.frame": "world"}, "wrench.frame must be one of tip, base"),
        ({"friction.viscous": [-1.0]}, "friction.viscous must be ≥ 0"),
        ({"wrench.force": [0.0, math.nan, 0.0]}, "wrench.force must be finite"),
        ({"terms_decimation": 0}, "terms_decimation must be an integer ≥ 1; got 0"),
        ({"terms_decimation": 2.5}, "terms_decimation must be an integer ≥ 1; got 2.5"),
    ):
        with pytest.raises(ConfigError, match=re.escape(needle)):
            base.with_changes(changes)


def test_apply_to_model_matches_the_models_own_with_methods(arm):
    config = RuntimeConfig().with_changes(
        {"payload.mass": 1.5, "payload.com": [0.05, 0.0, 0.0], "friction.viscous": [0.1, 0.2], "friction.coulomb": [0.3],
         "wrench.force": [0.0, -5.0, 0.0], "wrench.frame": "base", "gravity": [0.0, -9.0, 0.0]}
    )
    configured = apply_to_model(arm, config)
    ref = load_model(default_model_path()).with_payload(1.5, [0.05, 0, 0]).with_friction([0.1, 0.2], 0.3)
    ref = ref.with_wrench([0, -5.0, 0], [0, 0, 0], "base").with_gravity([0, -9.0, 0])
    assert not arm.friction.active and arm.payload is None  # the model given is left as it was
    a = configured.inverse_dynamics([0.3, -0.7], [1.1, -0.4], [0.5, 2.0])
    b = ref.inverse_dynamics([0.3, -0.7], [1.1, -0.4], [0.5, 2.0])
    assert np.allclose(a.total, b.total, atol=1e-12) and np.any(a.friction) and np.any(a.external)
    with pytest.raises(ModelError, match="friction.viscous must have 1 value or 2"):
        apply_to_model(arm, RuntimeConfig().with_changes({"friction.viscous": [0.1, 0.2, 0.3]}))


def test_resolve_model_file(ament_path, tmp_path):
    assert resolve_model_file(PANDA).is_file()
    assert resolve_model_file("package://robot_dynamics/config/two_link_arm.yaml").is_file()
    assert resolve_model_file("file:///x/y.urdf").as_posix() == "/x/y.urdf"
    assert resolve_model_file("rel/model.urdf").as_posix() == "rel/model.urdf"
    with pytest.raises(ConfigError, match="package 'no_such_package' is not in the ament index"):
        resolve_model_file("package://no_such_package/robot.urdf")


def test_resolve_model_file_without_an_ament_index(monkeypatch):
    """No AMENT_PREFIX_PATH (a plain venv, nothing sourced): our own package:// still resolves, others say why."""
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    assert resolve_model_file("package://robot_dynamics/config/two_link_arm.yaml").is_file()
    with pytest.raises(ConfigError, match="AMENT_PREFIX_PATH=<unset>"):
        resolve_model_file(PANDA)


# ---------------------------------------------------------------------------------------------- diagnostics
def test_throttle_allows_one_warning_per_key_and_period_and_counts_the_rest():
    t = Throttle(period_ns=NS)
    assert t.allow("a", 0) == 0
    assert t.allow("a", NS // 2) is None
    assert t.allow("b", NS // 2) == 0
    assert t.allow("a", NS // 2 + 1) is None
    assert t.allow("a", NS + 1) == 2


def test_timing_window_and_percentiles():
    w = TimingWindow(capacity=4)
    assert percentiles_us(w.take()) is None
    for v in (1000, 2000, 3000, 4000, 5000):
        w.add(v)
    values = w.take()
    assert len(values) == 4  # the ring keeps the newest `capacity`
    p50, p99 = percentiles_us(values)
    assert 2.0 <= p50 <= 5.0 and p99 <= 5.0
    assert len(w.take()) == 0


def test_statistics_status_counts_by_reason_and_clamps():
    s = NodeStatistics(["a", "b"])
    s.status(0, model_line="m", settings_line="s")
    for _ in range(3):
        s.received()
    s.rejected(Rejection(Reason.NON_FINITE, "x"))
    s.processed(np.array([True, False]), 1000, 2000)
    s.processed(np.array([False, False]), 3000, 4000)
    level, message, pairs = s.status(2 * NS, model_line="the model", settings_line="s")
    d = dict(pairs)
    assert level == 1 and "1 input(s) rejected" in message and "1 command(s) clamped" in message
    assert d["model"] == "the model" and d["input rate (Hz)"] == "1.5"
    assert d["rejected: non_finite"] == "1" and d["rejected: empty"] == "0" and d["rejected"] == "1"
    assert d["effort-limit clamps"] == "1" and d["clamped: a"] == "1" and d["clamped: b"] == "0"
    assert d["last rejection"] == "non_finite: x"
    assert float(d["compute time p50 (us)"]) == pytest.approx(2.0)
    level, message, _ = s.status(3 * NS, model_line="m", settings_line="s")
    assert level == 1 and message == "no joint_states in the last period"


def test_the_pipelines_terms_are_the_cores_bit_for_bit(arm, panda):
    """The node (and the bag tools) compute through conversions.model_terms: the core's numbers, not a copy of them."""
    rng = np.random.default_rng(7)
    for base in (arm, panda):
        for configure in (lambda m: m, lambda m: m.with_friction(0.3, 0.2).with_wrench([1.0, -2.0, 3.0], [0.1, 0.0, -0.2], "tip")):
            model = configure(base)
            p = FeedforwardPipeline(model)
            for _ in range(20):
                q, qd, qdd = (rng.uniform(-2, 2, model.dof) for _ in range(3))
                ev = p.evaluate(state_msg(model.joint_names, q, qd, qdd))
                ref = model.inverse_dynamics(q, qd, qdd)
                for name in ("inertia", "coriolis", "gravity", "friction", "external", "total"):
                    assert np.array_equal(getattr(ev.terms, name), getattr(ref, name)), name


def test_the_nodes_serialized_outputs_are_exactly_build_outputs_messages(panda):
    """The node publishes bytes filled into templates (serialized.py); the bag tools build messages
    (build_outputs): every field of every topic must be the same."""
    from rclpy.serialization import deserialize_message

    from robot_dynamics.ros.serialized import SerializedOutputs

    panda = panda.with_friction(0.2).with_wrench([0.0, 0.0, -5.0], [0.0, 0.0, 0.0], "base")
    p = FeedforwardPipeline(panda, joints=list(reversed(panda.joint_names)))
    serialized = SerializedOutputs(p.joint_names)
    rng = np.random.default_rng(11)
    for k, frame_id in enumerate(["", "", "world", "", "a/much/longer/frame_id"]):
        msg = state_msg(panda.joint_names, *(rng.uniform(-1, 1, 7) for _ in range(3)), stamp_ns=k * 123_456_789_987 + 3)
        msg.header.frame_id = frame_id
        ev = p.evaluate(msg)
        expected = build_outputs(ev, p.joint_names, p.mass_matrix(ev)).by_topic()
        raw = serialized.build(ev, p.mass_matrix(ev))
        assert set(raw) == set(expected) == {"effort_commands", "~/torques", "~/inertia", "~/coriolis", "~/gravity",
                                             "~/friction", "~/external", "~/mass_matrix"}
        for topic, data in raw.items():
            assert deserialize_message(data, type(expected[topic])) == expected[topic], topic
