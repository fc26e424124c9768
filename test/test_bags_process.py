"""`robot-dynamics process` and the bulk bag writer it writes with.

Input bags are written with rosbags' own serializer (bagutil), in both storage formats. The output is checked
against the core's batch form, and message by message against the node's own per-message path (rclpy's decoding,
FeedforwardPipeline.evaluate_one and the oracle's messages, set up here independently of `process`): same numbers
bit for bit, same rejected messages with the same reasons. The CDR codec is tested in test_cdr.py, the batch
pipeline in test_feedforward.py, the DDS comparison with the running node in test_bags_replay_record.py.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np
import oracle
import pytest
from bagutil import (
    PANDA_JOINTS,
    TWO_LINK,
    TWO_LINK_JOINTS,
    State,
    cli_command,
    panda_urdf,
    png_size,
    rclpy_messages,
    read_topic,
    topics_of,
    trajectory_states,
    write_bag,
)

from robot_dynamics import load_model
from robot_dynamics.bags.bagfile import BagError, BagReader, BagWriter
from robot_dynamics.bags.node_setup import NodeOptions
from robot_dynamics.bags.process import ProcessOptions, process
from robot_dynamics.cdr.encode import Encoded, float64_multiarrays, jointstates, stamp_column
from robot_dynamics.cli import main

STORAGES = ("mcap", "sqlite3")
NS = 1_000_000_000


# ---------------------------------------------------------------------------------------------- the bulk bag writer
def _five_topics(n: int, seed: int = 0):
    """The node's five output topics for n messages: a function of a slice giving their `Encoded` batches."""
    rng = np.random.default_rng(seed)
    stamps = NS + np.arange(n) * 1_000_000
    values = [rng.standard_normal((n, 7)) for _ in range(6)]

    def batches(part: slice) -> list[Encoded]:
        column = stamp_column(stamps[part])
        state = {"position": values[1][part], "velocity": values[2][part], "effort": values[3][part]}
        return [float64_multiarrays(values[0][part]), jointstates(column, PANDA_JOINTS, **state)] + [
            jointstates(column, PANDA_JOINTS, effort=v[part], frame_id="f") for v in (values[4], values[5], values[0])
        ]

    topics = [("/effort_commands", "std_msgs/msg/Float64MultiArray")]
    topics += [(f"/n/{t}", "sensor_msgs/msg/JointState") for t in ("torques", "a", "b", "c")]
    return stamps, batches, topics


@pytest.mark.parametrize("storage", STORAGES)
def test_bulk_writes_are_the_same_files_as_rosbags_per_message_writes(tmp_path, storage):
    """Blocks of uneven sizes, chunk boundaries inside blocks, a message after the blocks, one over 1 MiB."""
    # rosbags' Writer.write per message is the reference: what it writes is what the bulk path must write.
    stamps, batches, topics = _five_topics(3000)
    big = np.zeros((1, (1 << 20) + 16), dtype=np.uint8)
    big[0, :4] = (0, 1, 0, 0)
    files = {}
    for bulk in (True, False):
        path = tmp_path / str(bulk) / "bag"  # the same directory name: metadata.yaml names the storage file
        path.parent.mkdir()
        with BagWriter(path, storage, bulk=bulk) as writer:
            assert writer.bulk == (f"{storage}-bulk" if bulk else "per-message")
            connections = [writer.add_topic(name, msgtype) for name, msgtype in topics]
            for a, b in ((0, 7), (7, 1000), (1000, 1001), (1001, 2000), (2000, 3000)):  # the record buffer is reused
                writer.write_block(connections, stamps[a:b], batches(slice(a, b)))
            writer.write_block(connections[:1], stamps[-1:], [big])  # raw rows, one message over 1 MiB
            writer.write(connections[2], int(stamps[-1]), batches(slice(0, 1))[2].rows()[0].tobytes())
        files[bulk] = {f.name: f.read_bytes() for f in sorted(path.iterdir())}
    assert files[True] == files[False]
    assert topics_of(tmp_path / "True" / "bag")["/n/a"] == ("sensor_msgs/msg/JointState", 3001)


# -------------------------------------------------------------------------------------- process against the core
def _process(tmp_path: Path, bag: Path, name: str = "out", **kwargs) -> tuple[Path, object]:
    node_keys = {"model", "params", "parameters", "node"}
    node = NodeOptions(**{k: v for k, v in kwargs.items() if k in node_keys})
    rest = {k: v for k, v in kwargs.items() if k not in node_keys}
    options = ProcessOptions(bag=bag, output=tmp_path / name, progress=False, **rest)
    with open(os.devnull, "w") as quiet:
        report = process(options, node, stream=quiet)
    return tmp_path / name, report


def _efforts(path: Path, topic: str) -> np.ndarray:
    from sensor_msgs.msg import JointState

    return np.array([np.asarray(m.effort) for _, m in rclpy_messages(path, topic, JointState)])


@pytest.mark.parametrize("storage", STORAGES)
def test_process_equals_the_core_batch_form_for_the_two_link_arm(tmp_path, storage):
    states = trajectory_states(TWO_LINK_JOINTS, 300)
    bag = write_bag(tmp_path / "in", states, storage)
    out, report = _process(tmp_path, bag, model=str(TWO_LINK), batch_size=128, storage=storage)  # several batches
    assert report.processed == 300 and report.rejected == 0 and report.storage == storage
    model = load_model(TWO_LINK)
    q, qd, qdd = (np.array([getattr(s, f) for s in states], dtype=float) for f in ("position", "velocity", "effort"))
    terms = model.inverse_dynamics(q, qd, qdd)
    assert set(topics_of(out)) == {
        "/effort_commands",
        "/inverse_dynamics/torques",
        "/inverse_dynamics/inertia",
        "/inverse_dynamics/coriolis",
        "/inverse_dynamics/gravity",
    }
    for name in ("inertia", "coriolis", "gravity"):
        assert np.array_equal(_efforts(out, f"/inverse_dynamics/{name}"), getattr(terms, name))
    assert np.array_equal(_efforts(out, "/inverse_dynamics/torques"), terms.total)  # no effort limits in the DH file
    logged = [t for t, _ in read_topic(out, "/effort_commands")]
    assert logged == [s.stamp_ns for s in states]  # logged at the input's time


# -------------------------------------------------------------------------------- process against the node's code
def _reference_pipeline(model_path: str, tip: str | None, joints: list[str], runtime: dict):
    """The node's pipeline built directly (not through `process`)."""
    from robot_dynamics.feedforward.pipeline import FeedforwardPipeline
    from robot_dynamics.ros.config import configure

    model = load_model(model_path, tip_link=tip) if tip else load_model(model_path)
    config = configure(runtime)
    return FeedforwardPipeline(config.applied_to(model), joints, config.settings())


def _messy_panda_states(n: int) -> list[State]:
    """Panda states with the fingers added and the names shuffled, and one bad message of each kind."""
    base = trajectory_states(PANDA_JOINTS, n, rate_hz=500.0, seed=3)
    order = [3, 0, 8, 6, 1, 5, 7, 2, 4]  # 9 names: 7 arm joints and 2 fingers, in no particular order
    names = PANDA_JOINTS + ["panda_finger_joint1", "panda_finger_joint2"]
    out = []
    for s in base:
        full = [np.append(np.asarray(a, dtype=float), [0.01, 0.01]) for a in (s.position, s.velocity, s.effort)]
        out.append(State(s.stamp_ns, [names[k] for k in order], *(a[order] for a in full), frame_id="panda_link0"))
    out[10] = replace(out[10], position=np.where(np.arange(9) == 1, np.nan, out[10].position))
    arm = [k for k, name in enumerate(out[20].names) if not name.startswith("panda_finger")]
    s = out[20]
    arrays = (np.asarray(a)[arm] for a in (s.position, s.velocity, s.effort))
    out[20] = State(s.stamp_ns, [s.names[k] for k in arm], *arrays, frame_id="other_frame")  # no fingers: fine
    for k in range(15, 19):  # large q̈: clamped to the effort limits when q̈ comes from the message
        out[k] = replace(out[k], effort=200.0 * np.asarray(out[k].effort))
    s = out[30]
    out[30] = State(s.stamp_ns, s.names[1:], s.position[1:], s.velocity[1:], s.effort[1:])  # a joint missing
    out[40] = replace(out[40], velocity=out[40].velocity[:3], frame_id="")  # wrong length
    out[50] = replace(out[50], effort=out[50].effort[:4], frame_id="")  # wrong length if effort = q̈
    out[60] = replace(out[60], stamp_ns=out[59].stamp_ns - 1_000_000, frame_id="", log_ns=out[60].stamp_ns)  # goes back
    out[70] = replace(out[70], velocity=np.full(9, 1e200), frame_id="")  # overflow
    dup = list(out[80].names)
    dup[-1] = dup[0]
    out[80] = replace(out[80], names=dup, frame_id="")
    out[90] = State(out[90].stamp_ns, [], [], [], [])
    out[95] = State(out[95].stamp_ns, [], [], [], [], raw=b"\x00\x01\x00\x00\x01")  # not a JointState
    return out


def _compare_with_node(tmp_path: Path, storage: str, source: str) -> None:
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from robot_dynamics.cdr import CdrError
    from robot_dynamics.cdr.decode import decode_jointstate
    from robot_dynamics.feedforward.checks import Rejection
    from robot_dynamics.ros.messages import deserialized_values

    joints = list(reversed(PANDA_JOINTS))
    runtime = {
        "acceleration_source": source,
        "differentiation.cutoff_frequency": 30.0,
        "friction.viscous": [0.2],
        "friction.coulomb": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7],
        "wrench.force": [1.0, -2.0, 3.0],
        "wrench.torque": [0.1, 0.0, 0.0],
        "payload.mass": 0.5,
        "payload.com": [0.0, 0.0, 0.05],
    }
    params = tmp_path / "params.yaml"
    lines = [
        "/**:",
        "  ros__parameters:",
        f"    model_file: {panda_urdf()}",
        "    tip_link: panda_hand",
        f"    joints: {joints}",
        "    publish_mass_matrix: true",
    ]
    lines += [f"    {k}: {v!r}" if isinstance(v, str) else f"    {k}: {v}" for k, v in runtime.items()]
    params.write_text("\n".join(lines) + "\n")
    states = _messy_panda_states(120)
    bag = write_bag(tmp_path / "in", states, storage)
    out, report = _process(tmp_path, bag, params=params, batch_size=37)  # batch edges everywhere

    pipeline = _reference_pipeline(str(panda_urdf()), "panda_hand", joints, runtime)
    expected, reasons = [], Counter()
    for log_ns, data in read_topic(bag, "/joint_states"):
        try:
            decode_jointstate(data)
            values = deserialized_values(data)  # rclpy's decoding, not ours
        except CdrError:  # the undecodable message
            reasons["undecodable"] += 1
            continue
        result = pipeline.evaluate_one(values)
        if isinstance(result, Rejection):
            reasons[result.reason.value] += 1
            continue
        expected.append((log_ns, oracle.model_outputs(result, pipeline, with_mass_matrix=True, live=False)))
    assert dict(report_counts(report)) == dict(reasons)
    assert reasons["missing_joint"] == 1 and reasons["non_finite_result"] == 1 and reasons["undecodable"] == 1
    if source == "message":
        assert report.clamped_messages >= 4
    if source == "differentiate":
        assert reasons["stamp_backwards"] == 1
    assert report.processed == len(expected) and report.processed > 100

    topic = {
        "effort_commands": "/effort_commands",
        "torques": "/inverse_dynamics/torques",
        "mass_matrix": "/inverse_dynamics/mass_matrix",
        **{t: f"/inverse_dynamics/{t}" for t in ("inertia", "coriolis", "gravity", "friction", "external")},
    }
    got = {
        name: rclpy_messages(out, t, Float64MultiArray if name in ("effort_commands", "mass_matrix") else JointState)
        for name, t in topic.items()
    }
    for i, (log_ns, ref) in enumerate(expected):
        assert set(ref) == set(topic)
        assert got["effort_commands"][i][0] == log_ns
        for name, msg in ref.items():
            assert got[name][i][1] == msg, (i, name)
    assert all(len(v) == len(expected) for v in got.values())


def report_counts(report) -> Counter:
    counts = Counter()
    for part in filter(None, report.rejected_summary.split("; ")):
        reason, n = part.split(" ")[:2]
        counts[reason] = int(n)
    return counts


@pytest.mark.parametrize("storage,source", [("mcap", "message"), ("sqlite3", "differentiate"), ("mcap", "zero")])
def test_process_gives_the_nodes_messages_and_rejects_what_the_node_rejects(tmp_path, storage, source):
    """Friction, wrench, payload, mass matrix, a `joints` order, clamping, fingers and shuffled names, bad messages."""
    _compare_with_node(tmp_path, storage, source)


# ---------------------------------------------------------------------------------- outputs: CSV, plot, progress
def test_csv_and_plot_of_the_processed_messages(tmp_path):
    states = trajectory_states(TWO_LINK_JOINTS, 200)
    states[5] = State(states[5].stamp_ns, ["joint1"], [0.0], [0.0], [0.0])  # rejected: not a row
    bag = write_bag(tmp_path / "in", states, "mcap")
    out, report = _process(tmp_path, bag, model=str(TWO_LINK), csv=tmp_path / "terms.csv", plot=tmp_path / "terms.png")
    lines = (tmp_path / "terms.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert header[:3] == ["bag_time_ns", "stamp_ns", "t"]
    assert "gravity.joint2" in header and "effort_command.joint1" in header
    assert len(lines) == 1 + 199 == 1 + report.processed
    table = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    gravity = _efforts(out, "/inverse_dynamics/gravity")
    assert np.array_equal(table[:, [header.index("gravity.joint1"), header.index("gravity.joint2")]], gravity)
    assert table[0, 2] == 0.0 and table[-1, 2] == pytest.approx(1.99)
    assert png_size(tmp_path / "terms.png") == (800, 2 * 260)  # plots.PANEL_SIZE (8 x 2.6 in per joint) at 100 dpi
    assert not list(tmp_path.glob(".*incomplete"))


def test_progress_bar_and_report_on_the_command_line(tmp_path, capsys):
    states = trajectory_states(TWO_LINK_JOINTS, 50)
    states[7] = State(states[7].stamp_ns, ["joint1"], [0.0], [0.0], [0.0])
    bag = write_bag(tmp_path / "in", states, "sqlite3")
    args = [
        "process",
        str(bag),
        "--model",
        str(TWO_LINK),
        "-o",
        str(tmp_path / "out"),
        "--progress",
        "--batch-size",
        "20",
    ]
    assert main(args) == 0
    captured = capsys.readouterr()
    assert "\r[" in captured.err and "100.0%" in captured.err and "50/50 messages" in captured.err
    assert "processed 49 of 50 messages on /joint_states" in captured.out
    assert "rejected 1: missing_joint 1 (model joint(s) 'joint2' not in the message (it has 'joint1'))" in captured.out


# ---------------------------------------------------------------------------------------------- bad input
def _error(capsys, *args: str) -> str:
    code = main(list(args))
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and err.startswith("robot-dynamics process: error: ")
    return err


@pytest.fixture
def good_bag(tmp_path) -> Path:
    return write_bag(
        tmp_path / "good",
        trajectory_states(TWO_LINK_JOINTS, 40),
        "mcap",
        other_topics={"/effort": "std_msgs/msg/Float64MultiArray"},
    )


def test_missing_and_broken_bags_are_one_line_errors(tmp_path, capsys, good_bag):
    out = str(tmp_path / "out")
    args = ("--model", str(TWO_LINK), "-o", out)
    assert "no such bag" in _error(capsys, "process", str(tmp_path / "nope"), *args)
    (tmp_path / "empty").mkdir()
    assert "no metadata.yaml" in _error(capsys, "process", str(tmp_path / "empty"), *args)
    truncated = tmp_path / "truncated"
    shutil.copytree(good_bag, truncated)
    (mcap,) = truncated.glob("*.mcap")
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    assert "cannot read bag" in _error(capsys, "process", str(truncated), *args)
    corrupt = write_bag(tmp_path / "corrupt", trajectory_states(TWO_LINK_JOINTS, 40), "sqlite3")
    (db,) = corrupt.glob("*.db3")
    data = bytearray(db.read_bytes())
    data[100:4000] = os.urandom(3900)
    db.write_bytes(bytes(data))
    assert "cannot read bag" in _error(capsys, "process", str(corrupt), *args)
    assert not Path(out).exists() and not list(tmp_path.glob(".*incomplete"))


def test_a_missing_topic_lists_the_topics_there_are(tmp_path, capsys, good_bag):
    args = ("--model", str(TWO_LINK), "-o", str(tmp_path / "o"))
    err = _error(capsys, "process", str(good_bag), "--topic", "/states", *args)
    assert "topic /states is not in" in err and "/effort" in err
    assert "/joint_states (sensor_msgs/msg/JointState, 40 messages)" in err
    err = _error(capsys, "process", str(good_bag), "--topic", "/effort", *args)
    assert "is std_msgs/msg/Float64MultiArray, not sensor_msgs/msg/JointState" in err


def test_joints_that_do_not_match_the_model_everywhere_are_an_error_and_no_output(tmp_path, capsys, good_bag):
    err = _error(
        capsys,
        "process",
        str(good_bag),
        "--model",
        str(panda_urdf()),
        "--tip-link",
        "panda_hand",
        "-o",
        str(tmp_path / "o"),
    )
    assert "none of the 40 messages" in err and "missing_joint 40" in err and "panda_joint1" in err
    assert not (tmp_path / "o").exists() and not list(tmp_path.glob(".*incomplete"))


def test_an_existing_output_or_a_bad_model_is_an_error(tmp_path, capsys, good_bag):
    (tmp_path / "o").mkdir()
    bag = str(good_bag)
    assert "exists already" in _error(capsys, "process", bag, "--model", str(TWO_LINK), "-o", str(tmp_path / "o"))
    missing = str(tmp_path / "x.urdf")
    assert "no such file" in _error(capsys, "process", bag, "--model", missing, "-o", str(tmp_path / "p"))
    assert "no model" in _error(capsys, "process", str(good_bag), "-o", str(tmp_path / "p"))


def test_reader_errors_are_bag_errors_also_halfway(tmp_path):
    bag = write_bag(tmp_path / "b", trajectory_states(TWO_LINK_JOINTS, 3000), "mcap")
    (mcap,) = bag.glob("*.mcap")
    data = bytearray(mcap.read_bytes())
    data[len(data) // 2 : len(data) // 2 + 64] = b"\xff" * 64  # inside a chunk: the index still opens
    mcap.write_bytes(bytes(data))
    with BagReader(bag) as reader, pytest.raises(BagError, match="cannot read bag"):
        for _ in reader.messages(reader.connections("/joint_states")):
            pass


# ---------------------------------------------------------------------------------------------- Ctrl-C
def _wait_for(condition, timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.02)


@pytest.fixture(scope="module")
def long_bag(tmp_path_factory) -> Path:
    from robot_dynamics.bags.bagfile import BagWriter as Writer

    # Made with our encoder for speed; its equality with rosbags' serializer is tested above.
    path = tmp_path_factory.mktemp("long") / "bag"
    n = 40_000
    t = np.arange(n) / 1000.0
    stamps = NS + (t * 1e9).astype(np.int64)
    q = np.column_stack([np.sin(t), np.cos(t)])
    with Writer(path, "mcap") as w:
        c = w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        w.write_block([c], stamps, [jointstates(stamps, TWO_LINK_JOINTS, position=q, velocity=q, effort=q)])
    return path


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_stop_signal_during_process_leaves_a_finished_bag_of_what_was_done(tmp_path, long_bag, sig):
    out = tmp_path / "out"
    command = cli_command("process", str(long_bag), "--model", str(TWO_LINK), "-o", str(out), "--batch-size", "16")
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(lambda: any(tmp_path.glob(".out.*.incomplete/out/*.mcap")) or proc.poll() is not None)
        time.sleep(0.3)  # some batches in
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stdout + stderr
    assert "interrupted: processed" in stdout and "stopping after this batch" in stderr
    counts = {name: n for name, (_, n) in topics_of(out).items()}
    n = counts["/effort_commands"]
    assert 0 < n < 40_000 and set(counts.values()) == {n}
    assert len(read_topic(out, "/inverse_dynamics/gravity")) == n  # every message readable
    assert not list(tmp_path.glob(".*incomplete"))


def test_a_second_ctrl_c_leaves_a_finished_bag_or_none(tmp_path, long_bag):
    out = tmp_path / "out"
    command = cli_command("process", str(long_bag), "--model", str(TWO_LINK), "-o", str(out), "--batch-size", "16")
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(lambda: any(tmp_path.glob(".out.*.incomplete/out/*.mcap")) or proc.poll() is not None)
        proc.send_signal(signal.SIGINT)
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130
    if out.exists():
        counts = {n for _, n in topics_of(out).values()}
        assert len(counts) == 1
    assert not list(tmp_path.glob(".*incomplete"))


def test_output_topics_are_resolved_for_the_node_name(tmp_path, capsys):
    from robot_dynamics.bags.node_setup import resolve_topic

    assert resolve_topic("effort_commands", "/arm/inverse_dynamics") == "/arm/effort_commands"
    assert resolve_topic("~/gravity", "inverse_dynamics") == "/inverse_dynamics/gravity"
    bag = write_bag(tmp_path / "in", trajectory_states(TWO_LINK_JOINTS, 5), "mcap")
    params = tmp_path / "p.yaml"
    params.write_text(
        f"/**:\n  ros__parameters:\n    model_file: {TWO_LINK}\n    publish_mass_matrix: true\n"
        "    gravity: [0.0, 0.0, -9.81]\n"
        "    friction:\n      viscous: [0.1]\n    typo_parameter: 1\n"
    )
    args = ["process", str(bag), "--params", str(params), "--node", "arm/inverse_dynamics", "-o", str(tmp_path / "out")]
    assert main(args) == 0
    assert "unknown parameter(s) ignored: typo_parameter" in capsys.readouterr().err
    node_topics = ("torques", "inertia", "coriolis", "gravity", "friction", "mass_matrix")
    expected = {"/arm/effort_commands", *(f"/arm/inverse_dynamics/{t}" for t in node_topics)}
    assert set(topics_of(tmp_path / "out")) == expected


def test_offline_processing_writes_every_inputs_terms_whatever_terms_decimation_says(tmp_path, capsys):
    bag = write_bag(tmp_path / "in", trajectory_states(TWO_LINK_JOINTS, 7), "mcap")
    params = tmp_path / "p.yaml"
    params.write_text(f"/**:\n  ros__parameters:\n    model_file: {TWO_LINK}\n    terms_decimation: 3\n")
    assert main(["process", str(bag), "--params", str(params), "-o", str(tmp_path / "out")]) == 0
    assert "note: terms_decimation is ignored offline" in capsys.readouterr().err
    assert len(_efforts(tmp_path / "out", "/inverse_dynamics/inertia")) == 7


# ---------------------------------------------------------------------------------------------- drives
def test_process_writes_the_drive_term_and_the_armature_in_the_mass_matrix(tmp_path):
    """The Puma with its drives, and a drive file given by the flag: <node>/drive is the core's drive term, the
    commanded τ includes it, and <node>/mass_matrix is D + diag(armature); --strict-inertia refuses an odd model."""
    puma = ROOT_CONFIG / "puma560.yaml"
    joints = [f"joint{k}" for k in range(1, 7)]
    states = trajectory_states(joints, 40, seed=5)
    bag = write_bag(tmp_path / "in", states)
    drives = tmp_path / "drives.yaml"
    drives.write_text("drives:\n  joint6: {gear_ratio: 20, armature: 0.01, coulomb: [0.02, 0.03]}\n")
    out = tmp_path / "out"
    result = subprocess.run(
        cli_command(
            "process", str(bag), "--model", str(puma), "--drive-file", str(drives), "--mass-matrix", "-o", str(out)
        ),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    model = load_model(puma, drives=drives)
    q, qd, qdd = (np.array([getattr(s, f) for s in states], dtype=float) for f in ("position", "velocity", "effort"))
    terms = model.inverse_dynamics(q, qd, qdd)
    assert "/inverse_dynamics/drive" in topics_of(out)
    assert np.array_equal(_efforts(out, "/inverse_dynamics/drive"), terms.drive) and np.any(terms.drive)
    assert np.array_equal(_efforts(out, "/inverse_dynamics/torques"), terms.total)
    from std_msgs.msg import Float64MultiArray

    D = np.array(
        [
            np.asarray(m.data).reshape(6, 6)
            for _, m in rclpy_messages(out, "/inverse_dynamics/mass_matrix", Float64MultiArray)
        ]
    )
    np.testing.assert_array_equal(D, model.mass_matrix(q, armature=True))
    odd = tmp_path / "odd.yaml"
    odd.write_text(
        "gravity: [0, 0, -9.81]\njoints: [{name: joint1, type: revolute, link: {mass: 1, inertia: "
        "[1, 0, 0, 1, 0, 5]}}]\n"
    )
    lenient = subprocess.run(
        cli_command("process", str(bag), "--model", str(odd), "-o", str(tmp_path / "o1")),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert lenient.returncode == 0 and "warning: " in lenient.stderr and "triangle inequality" in lenient.stderr
    strict = subprocess.run(
        cli_command("process", str(bag), "--model", str(odd), "--strict-inertia", "-o", str(tmp_path / "o2")),
        capture_output=True,
        text=True,
        timeout=120,
    )
    lines = strict.stderr.strip().splitlines()
    assert strict.returncode == 2 and len(lines) == 1 and "inertia not physically valid" in lines[0], strict.stderr
    assert not (tmp_path / "o2").exists()


ROOT_CONFIG = Path(__file__).resolve().parent.parent / "config"
