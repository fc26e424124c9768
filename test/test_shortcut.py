"""The node's compiled shortcut (feedforward.shortcut): for every input it takes, the full path's effort_commands
bytes exactly; every input it cannot vouch for, and every setting it does not cover, left to the full path."""

from __future__ import annotations

import numpy as np
import pytest
from bagutil import big_endian
from conftest_ros import CONFIG, probe, ros_context, ros_env  # noqa: F401 (fixtures)
from diagnostic_msgs.msg import DiagnosticArray
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from rclpy.serialization import serialize_message

from robot_dynamics import load_model
from robot_dynamics.cdr.encode import jointstates
from robot_dynamics.feedforward.acceleration import AccelerationSource
from robot_dynamics.feedforward.checks import Reason, Rejection
from robot_dynamics.feedforward.evaluation import Evaluation
from robot_dynamics.feedforward.outputs import ALL_TERMS, EFFORT_COMMANDS, Encoder
from robot_dynamics.feedforward.pipeline import FeedforwardPipeline
from robot_dynamics.feedforward.settings import PipelineSettings
from robot_dynamics.ros.diagnostics import values_of
from robot_dynamics.sources.urdf import load_urdf_string
from robot_dynamics.warm import MIMIC_URDF  # a chain with a mimic joint

ARM_URDF = """<robot name="arm">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.25 0 0"/><mass value="3"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.07" iyz="0" izz="0.07"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.2 0 0"/><mass value="2"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.03"/></inertial></link>
  <joint name="joint1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 1 0"/>
    <limit effort="40" lower="-3" upper="3" velocity="5"/></joint>
  <joint name="joint2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.5 0 0"/>
    <axis xyz="0 1 0"/><limit effort="15" lower="-3" upper="3" velocity="5"/></joint>
</robot>"""
ARM = load_urdf_string(ARM_URDF)  # a two-link arm with effort limits
LOADED = ARM.with_friction(0.3, 0.5).with_wrench([1.0, -2.0, 0.5], [0.0, 0.2, 0.0])
DRIVEN = ARM.with_drives(gear_ratio=[50.0, 30.0], rotor_inertia=[1e-4, 2e-4])


NS = 1_000_000_000


def messages(names, q, qd, qdd, frame_id: str = "") -> list[bytes]:
    stamps = 1_000_000_000 + np.arange(len(q), dtype=np.int64)
    rows = jointstates(stamps, names, position=q, velocity=qd, effort=qdd, frame_id=frame_id).rows()
    return [row.tobytes() for row in rows]


def states(n: int, count: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.uniform(-3, 3, (count, n)), rng.uniform(-4, 4, (count, n)), rng.uniform(-30, 30, (count, n))


@pytest.mark.parametrize("model", [ARM, LOADED, DRIVEN], ids=["plain", "friction+wrench", "drives"])
@pytest.mark.parametrize("joints", [(), ("joint2", "joint1")], ids=["model order", "reversed"])
@pytest.mark.parametrize("source", [AccelerationSource.MESSAGE, AccelerationSource.ZERO])
def test_the_shortcut_gives_the_full_paths_effort_commands_bit_for_bit(model, joints, source):
    q, qd, qdd = states(2, 400, seed=len(joints))
    qd[::7] *= 10  # beyond the effort limits: clamped commands, which the full path takes
    qdd[::7] *= 40
    names = ["joint2", "joint1"]  # not the model's order: the shortcut gathers as the full path does
    raws = messages(names, q[:, ::-1], qd[:, ::-1], qdd[:, ::-1])
    pipeline = FeedforwardPipeline(model, joints, PipelineSettings(source))
    encoder = Encoder(pipeline.joint_names)
    assert pipeline.shortcut(raws[0]) is None  # nothing learned yet
    assert isinstance(pipeline.evaluate_serialized(raws[0]), Evaluation)  # now it is
    taken = clamped = 0
    for i, raw in enumerate(raws):
        out = pipeline.shortcut(raw, terms=i % 2 == 0)  # with ~/terms every other input
        result = pipeline.evaluate_serialized(raw)
        assert isinstance(result, Evaluation)
        if out is None:
            clamped += 1
            assert result.clamped.any()  # the only input of this layout it leaves: one the full path clamps
        else:
            taken += 1
            assert out[0] == encoder.one(EFFORT_COMMANDS, result)
            assert out[1] == (encoder.one(ALL_TERMS, result) if i % 2 == 0 else None)
    assert taken > 300 and clamped > 10


def test_the_shortcut_leaves_every_input_it_cannot_vouch_for_to_the_full_path():
    pipeline = FeedforwardPipeline(ARM)
    names = ["joint1", "joint2"]
    ok = messages(names, np.array([[0.1, 0.2]]), np.array([[0.3, 0.4]]), np.array([[0.5, 0.6]]))[0]
    assert isinstance(pipeline.evaluate_serialized(ok), Evaluation)
    assert pipeline.shortcut(ok) is not None
    one = np.array([[0.1, 0.2]])
    others = {
        "another frame_id": messages(names, one, one, one, frame_id="base")[0],
        "another order": messages(names[::-1], one, one, one)[0],
        "an extra joint": messages([*names, "gripper"], np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)))[0],
        "NaN position": messages(names, np.array([[np.nan, 0.2]]), one, one)[0],
        "Inf acceleration": messages(names, one, one, np.array([[0.1, np.inf]]))[0],
        "τ overflows": messages(names, one, np.array([[1e200, 1e200]]), one)[0],
        "big-endian": big_endian(ok),
        "not a JointState": ok[:-3],
    }
    for what, raw in others.items():
        assert pipeline.shortcut(raw) is None, what
    assert pipeline.evaluate_serialized(others["NaN position"]).reason == Reason.NON_FINITE
    assert pipeline.evaluate_serialized(others["τ overflows"]).reason == Reason.NON_FINITE_RESULT
    assert pipeline.shortcut(ok) is not None  # the layout it knows is still taken


@pytest.mark.parametrize(
    "settings",
    [
        PipelineSettings(AccelerationSource.DIFFERENTIATE),
        PipelineSettings(max_input_age=0.5),
        PipelineSettings(max_input_delay=0.5),
        PipelineSettings(command_terms=("gravity",)),
    ],
    ids=["differentiate", "max_input_age", "max_input_delay", "command_terms"],
)
def test_settings_that_need_more_than_the_message_never_take_the_shortcut(settings):
    pipeline = FeedforwardPipeline(ARM, settings=settings)
    raws = messages(["joint1", "joint2"], *states(2, 3, seed=5))
    for raw in raws:
        result = pipeline.evaluate_serialized(raw, 2_000_000_000)
        assert isinstance(result, (Evaluation, Rejection))
        assert pipeline.shortcut(raw) is None


def test_a_model_with_mimic_joints_never_takes_the_shortcut():
    pipeline = FeedforwardPipeline(load_urdf_string(MIMIC_URDF))
    raw = messages(["j1"], np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)))[0]
    assert isinstance(pipeline.evaluate_serialized(raw), Evaluation)
    assert pipeline.shortcut(raw) is None


def test_a_new_model_or_new_settings_start_the_shortcut_afresh():
    pipeline = FeedforwardPipeline(ARM)
    raw = messages(["joint1", "joint2"], *states(2, 1, seed=9))[0]
    pipeline.evaluate_serialized(raw)
    before = pipeline.shortcut(raw)
    pipeline.model = LOADED
    assert pipeline.shortcut(raw) is None  # the layout is learned again, from the next accepted input
    result = pipeline.evaluate_serialized(raw)
    after = pipeline.shortcut(raw)
    assert after == (Encoder(pipeline.joint_names).one(EFFORT_COMMANDS, result), None) and after != before
    pipeline.settings = PipelineSettings(clamp_to_effort_limits=False)
    assert pipeline.shortcut(raw) is None


# ---------------------------------------------------------------------------------------------- in the node
def test_the_node_answers_through_the_shortcut_with_the_full_paths_bytes(ros_env, probe):
    """A node whose only listener takes effort_commands: after the first input, every one goes the shortcut
    (/diagnostics counts them), and every message it publishes is the full path's, byte for byte."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from robot_dynamics.ros.messages import joint_state_from_arrays

    namespace, count = "/shortcut", 50
    args = ["--params-file", str(CONFIG / "two_link_arm_node.yaml"), "-r", f"__ns:={namespace}"]
    args += ["-p", "diagnostics_period:=0.2", "-p", f"qos_overrides.{namespace}/joint_states.subscription.depth:=100"]
    node = ros_env.node("shortcut", args).start()
    try:
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        answers: list[bytes] = []
        probe.node.create_subscription(Float64MultiArray, f"{namespace}/effort_commands", answers.append, qos, raw=True)
        diagnostics = probe.collect(DiagnosticArray, "/diagnostics")
        pub = probe.publisher(JointState, f"{namespace}/joint_states", qos)
        probe.wait_for_match(pub, process=node)
        probe.wait_for_publishers(f"{namespace}/effort_commands", process=node)
        q, qd, qdd = states(2, count, seed=11)
        inputs = [
            joint_state_from_arrays(["joint1", "joint2"], q[i], qd[i], qdd[i], stamp_ns=NS + i) for i in range(count)
        ]
        for msg in inputs:
            pub.publish(msg)
        probe.spin_until(lambda: len(answers) >= count, what=f"{count} answers", process=node)
        model = load_model(CONFIG / "two_link_arm.yaml")
        pipeline, encoder = FeedforwardPipeline(model), Encoder(model.joint_names)
        for msg, answer in zip(inputs, answers):
            expected = encoder.one(EFFORT_COMMANDS, pipeline.evaluate_serialized(serialize_message(msg)))
            assert answer == expected

        def counted() -> dict[str, str] | None:
            for d in diagnostics:
                if d.status and d.status[0].name == f"{namespace}/inverse_dynamics: inverse dynamics":
                    values = values_of(d)
                    if int(values["messages processed"]) >= count:
                        return values
            return None

        probe.spin_until(lambda: counted() is not None, what="diagnostics counting every input", process=node)
        assert int(counted()["messages through the shortcut"]) >= count - 1  # all but the first
    finally:
        node.stop()


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_bytes_changed_anywhere_give_the_full_paths_answer_or_no_shortcut(data):
    """Any byte of a valid input changed, or the stamp, the numbers or the length: what the shortcut answers is the
    full path's message, and it never answers an input the full path rejects."""
    pipeline = FeedforwardPipeline(ARM)
    encoder = Encoder(pipeline.joint_names)
    good = messages(["joint1", "joint2"], *states(2, 1, seed=3))[0]
    assert isinstance(pipeline.evaluate_serialized(good), Evaluation)
    raw = bytearray(good)
    for _ in range(data.draw(st.integers(1, 4))):
        at = data.draw(st.integers(0, len(raw) - 1))
        raw[at] = data.draw(st.integers(0, 255))
    if data.draw(st.booleans()):
        raw = raw[: data.draw(st.integers(1, len(raw)))] + data.draw(st.binary(max_size=16))
    out = pipeline.shortcut(bytes(raw), terms=True)
    result = pipeline.evaluate_serialized(bytes(raw))
    event("shortcut" if out is not None else "full path")
    if out is not None:
        assert isinstance(result, Evaluation)
        assert out == (encoder.one(EFFORT_COMMANDS, result), encoder.one(ALL_TERMS, result))
