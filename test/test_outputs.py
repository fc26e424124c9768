"""robot_dynamics.feedforward.outputs: the one table of outputs, and their encoding.

The node publishes `Encoder.one`'s bytes; they must deserialize (with rclpy) to exactly the messages that
test/oracle.py builds field by field, as the node's messages were built before they became templates. The bag
tools write `Encoder.many`'s rows, which must be those same bytes.
"""

from __future__ import annotations

import os

import numpy as np
import oracle
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from robot_dynamics import load_model
from robot_dynamics.cdr.decode import decode_jointstates
from robot_dynamics.cdr.encode import stamp_column
from robot_dynamics.feedforward.acceleration import AccelerationSource
from robot_dynamics.feedforward.checks import Rejection, Tally
from robot_dynamics.feedforward.outputs import (
    EFFORT_COMMANDS,
    FLOAT64_MULTI_ARRAY,
    JOINT_STATE,
    JOINT_TRAJECTORY,
    OUTPUTS,
    PER_INPUT,
    TERMS,
    Encoder,
    When,
    fields,
    published,
)
from robot_dynamics.feedforward.pipeline import FeedforwardPipeline
from robot_dynamics.feedforward.settings import PipelineSettings
from robot_dynamics.ros.messages import MESSAGE_CLASSES, joint_state_arrays, joint_state_from_arrays
from robot_dynamics.ros.model_file import resolve_model_file
from robot_dynamics.ros.processes import ament_prefixes
from robot_dynamics.sources import default_model_path

PANDA = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
NS = 1_000_000_000
ALL_TOPICS = {
    "effort_commands",
    "~/torques",
    "~/inertia",
    "~/coriolis",
    "~/gravity",
    "~/terms",
    "~/friction",
    "~/external",
    "~/drive",
    "~/mass_matrix",
    "~/joint_trajectory",
}


@pytest.fixture
def arm():
    return load_model(default_model_path())


@pytest.fixture
def panda(monkeypatch):
    monkeypatch.setenv("AMENT_PREFIX_PATH", os.pathsep.join(ament_prefixes()))
    return load_model(resolve_model_file(PANDA), tip_link="panda_hand")


def state_msg(names, q, qd, qdd=(), stamp_ns=5 * NS, frame_id=""):
    return joint_state_from_arrays(names, q, qd, qdd, stamp_ns=stamp_ns, frame_id=frame_id)


def evaluate(p: FeedforwardPipeline, msg):
    ev = p.evaluate_serialized(bytes(serialize_message(msg)))
    assert not isinstance(ev, Rejection), ev
    return ev


def decoded(encoder: Encoder, p: FeedforwardPipeline, ev, mass_matrix: bool) -> dict[str, object]:
    """Output quantity → the node's bytes for `ev`, deserialized by rclpy."""
    out = {}
    for output in p.outputs(mass_matrix):
        D = p.mass_matrix(ev) if output.quantity == "mass_matrix" else None
        out[output.quantity] = deserialize_message(encoder.one(output, ev, D), MESSAGE_CLASSES[output.msgtype])
    return out


# ---------------------------------------------------------------------------------------------- the table
def test_the_table_lists_every_output_once_effort_commands_first():
    assert OUTPUTS[0] is EFFORT_COMMANDS and EFFORT_COMMANDS.topic == "effort_commands"
    assert {o.topic for o in OUTPUTS} == ALL_TOPICS and len({o.quantity for o in OUTPUTS}) == len(OUTPUTS)
    assert [o.quantity for o in OUTPUTS if o.is_term] == list(TERMS)
    types = {o.quantity: o.msgtype for o in OUTPUTS}
    assert types["effort_commands"] == types["mass_matrix"] == FLOAT64_MULTI_ARRAY
    assert {types[q] for q in ("torques", *TERMS)} == {JOINT_STATE}
    assert types["joint_trajectory"] == JOINT_TRAJECTORY and [o.when for o in OUTPUTS if o not in PER_INPUT] == [
        When.TRAJECTORY
    ]
    for o in OUTPUTS:
        assert o.content and (o.topic == "effort_commands" or o.topic == f"~/{o.quantity}")
        cls = MESSAGE_CLASSES[o.msgtype]
        assert f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}" == o.msgtype


@pytest.mark.parametrize("friction", [False, True])
@pytest.mark.parametrize("wrench", [False, True])
@pytest.mark.parametrize("mass_matrix", [False, True])
@pytest.mark.parametrize("drive", [False, True])
def test_published_outputs_follow_the_configuration(friction, wrench, mass_matrix, drive):
    given = dict(friction=friction, wrench=wrench, mass_matrix=mass_matrix, drive=drive)
    quantities = [o.quantity for o in published(**given)]
    expected = ["effort_commands", "torques", "inertia", "coriolis", "gravity"]
    expected += ["friction"] * friction + ["external"] * wrench + ["drive"] * drive + ["mass_matrix"] * mass_matrix
    expected += ["terms"]
    assert quantities == expected
    offline = [o.quantity for o in published(**given, live=False)]
    assert offline == expected[:-1]  # ~/terms is the node's: a bag has the term topics
    assert all(o.when == When.ALWAYS for o in OUTPUTS if o.quantity in expected[:5])


def test_the_pipeline_publishes_what_its_model_has(arm):
    def topics(model, mass_matrix=False):
        return {o.topic for o in FeedforwardPipeline(model).outputs(mass_matrix)}

    assert topics(arm) == {"effort_commands", "~/torques", "~/inertia", "~/coriolis", "~/gravity", "~/terms"}
    assert topics(arm.with_friction(viscous=0.5)) - topics(arm) == {"~/friction"}
    assert topics(arm.with_wrench([0.0, 1.0, 0.0]), True) - topics(arm) == {"~/external", "~/mass_matrix"}
    assert topics(arm.with_drives(armature=0.01)) - topics(arm) == {"~/drive"}
    assert topics(arm.with_drives(gear_ratio=50.0)) == topics(arm)  # a gear ratio alone adds no torque


def test_fields_of_each_output(arm):
    p = FeedforwardPipeline(arm, joints=["joint2", "joint1"])
    ev = evaluate(p, state_msg(["joint1", "joint2"], [0.3, -0.7], [1.1, -0.4], [0.5, 2.0]))
    by = {o.quantity: o for o in OUTPUTS}
    assert fields(by["effort_commands"], ev)["data"] is ev.command
    f = fields(by["torques"], ev)
    assert f["position"] is ev.position and f["velocity"] is ev.velocity and f["effort"] is ev.command
    coriolis = fields(by["coriolis"], ev)
    assert list(coriolis) == ["effort"] and coriolis["effort"].tolist() == ev.terms.coriolis.tolist()
    t = ev.terms
    rows = [t.inertia, t.coriolis, t.gravity, t.friction, t.external, t.drive, t.total, ev.command]
    assert fields(by["terms"], ev)["effort"].tolist() == np.concatenate(rows).tolist()
    D = p.mass_matrix(ev)
    assert fields(by["mass_matrix"], ev, D)["data"].tolist() == D.reshape(-1).tolist()


# ---------------------------------------------------------------------------------------------- one message
def test_the_nodes_messages_carry_the_cores_numbers(arm):
    model = arm.with_friction(viscous=0.5)
    p = FeedforwardPipeline(model)
    ev = evaluate(p, state_msg(["joint2", "joint1"], [-0.7, 0.3], [-0.4, 1.1], [2.0, 0.5], stamp_ns=42 * NS + 17))
    out = decoded(Encoder(p.joint_names), p, ev, mass_matrix=True)
    ref = model.inverse_dynamics([0.3, -0.7], [1.1, -0.4], [0.5, 2.0])
    assert list(out["effort_commands"].data) == ev.command.tolist() and not out["effort_commands"].layout.dim
    torques = out["torques"]
    assert torques.header.stamp.sec == 42 and torques.header.stamp.nanosec == 17
    assert torques.name == ["joint1", "joint2"]
    assert list(torques.position) == [0.3, -0.7] and list(torques.velocity) == [1.1, -0.4]
    assert set(out) == {
        "effort_commands",
        "torques",
        "inertia",
        "coriolis",
        "gravity",
        "friction",
        "mass_matrix",
        "terms",
    }
    terms = out["terms"]
    assert terms.header.stamp == torques.header.stamp and len(terms.name) == 8 * 2
    assert terms.name[:2] == ["inertia/joint1", "inertia/joint2"] and terms.name[-2:] == [
        "command/joint1",
        "command/joint2",
    ]
    for k, row in enumerate(("inertia", "coriolis", "gravity", "friction", "external", "drive", "total")):
        assert list(terms.effort[2 * k : 2 * k + 2]) == getattr(ev.terms, row).tolist()
    assert list(terms.effort[14:]) == ev.command.tolist()
    for name in ("inertia", "coriolis", "gravity", "friction"):  # no wrench configured: no external
        assert np.allclose(out[name].effort, getattr(ref, name), atol=1e-12)
        assert out[name].header.stamp == torques.header.stamp
        assert len(out[name].position) == len(out[name].velocity) == 0
    mm = out["mass_matrix"]
    assert [(d.label, d.size, d.stride) for d in mm.layout.dim] == [("rows", 2, 4), ("cols", 2, 2)]
    assert np.allclose(np.array(mm.data).reshape(2, 2), model.mass_matrix([0.3, -0.7]), atol=1e-12)


def test_the_nodes_encoding_deserializes_to_exactly_the_oracles_messages(panda):
    """Every field of every output, for several frame_ids, more of them than the encoder keeps templates for."""
    model = panda.with_friction(0.2).with_wrench([0.0, 0.0, -5.0], [0.0, 0.0, 0.0], "base")
    model = model.with_drives(gear_ratio=100.0, rotor_inertia=1e-5, viscous=[1e-5] * 7, coulomb_positive=0.01)
    p = FeedforwardPipeline(model, joints=list(reversed(model.joint_names)))
    encoder = Encoder(p.joint_names)
    rng = np.random.default_rng(11)
    frame_ids = ["", "", "world", "", "a/much/longer/frame_id", "ü"] + [f"f{k}" for k in range(Encoder._MAX_TEMPLATES)]
    for k, frame_id in enumerate(frame_ids + ["", "world"]):
        arrays = (rng.uniform(-1, 1, 7) for _ in range(3))
        ev = evaluate(p, state_msg(model.joint_names, *arrays, stamp_ns=k * 123_456_789_987 + 3, frame_id=frame_id))
        expected = oracle.model_outputs(ev, p, with_mass_matrix=True)
        got = decoded(encoder, p, ev, mass_matrix=True)
        assert set(got) == set(expected) == {o.quantity for o in PER_INPUT}
        for quantity, msg in got.items():
            assert msg == expected[quantity], (k, quantity)


# ---------------------------------------------------------------------------------------------- N messages
@pytest.mark.parametrize("source", [AccelerationSource.MESSAGE, AccelerationSource.DIFFERENTIATE])
def test_encoder_many_rows_are_encoder_one_messages(panda, source):
    model = panda.with_friction(0.1, 0.3).with_drives(armature=[0.1 * k for k in range(7)], coulomb_negative=0.2)
    joints = list(reversed(model.joint_names))
    settings = PipelineSettings(acceleration_source=source)
    batch, one = (FeedforwardPipeline(model, joints, settings) for _ in range(2))
    rng = np.random.default_rng(12)
    names = model.joint_names
    msgs = [
        state_msg(
            names,
            *(rng.uniform(-1, 1, 7) for _ in range(3)),
            stamp_ns=NS + k * NS // 1000,
            frame_id=["", "base", "base", "tool"][(k // 5) % 4],
        )
        for k in range(40)
    ]
    raws = [bytes(serialize_message(m)) for m in msgs]
    raws[12] = raws[12][:20]  # rejected in both paths
    result = batch.evaluate_batch(decode_jointstates(raws), Tally(), mass_matrix=True)
    evaluated = {i: one.evaluate_serialized(raw) for i, raw in enumerate(raws)}  # in input order: one filter
    assert isinstance(evaluated.pop(12), Rejection)
    encoder, single = Encoder(joints), Encoder(joints)
    runs = result.runs()
    assert len(runs) == 6 and sum(part.count for part in runs) == 39  # "", base (10), tool, "", base, tool
    outputs = batch.outputs(True)
    assert {o.quantity for o in outputs} == {o.quantity for o in PER_INPUT} - {"external"}
    for part in runs:
        for stamps in (stamp_column(part.stamp_ns), None):  # a column shared by every topic, or each its own
            for output in outputs:
                rows = encoder.many(output, part, stamps).rows()
                assert rows.shape[0] == part.count
                for row, i in enumerate(part.index.tolist()):
                    ev = evaluated[i]
                    D = one.mass_matrix(ev) if output.quantity == "mass_matrix" else None
                    assert rows[row].tobytes() == single.one(output, ev, D), (i, output.quantity)


# ---------------------------------------------------------------------------------------------- reading outputs back
def test_joint_state_arrays_reads_outputs_back():
    msg = state_msg(["b", "a"], [2.0, 1.0], [20.0, 10.0], [])
    pos, vel, eff = joint_state_arrays(msg, ["a", "b"])
    assert pos.tolist() == [1.0, 2.0] and vel.tolist() == [10.0, 20.0] and eff.size == 0
    with pytest.raises(ValueError, match="'c'"):
        joint_state_arrays(msg, ["c"])
    short = state_msg(["a", "b"], [1.0], [], [])
    with pytest.raises(ValueError, match="position has 1 values for 2 names"):
        joint_state_arrays(short, ["a"])
