"""`robot-dynamics process` and the ROS conventions: command_terms, a bag's trajectories, residuals against
measured torque (and the warning when measured torque would be read as q̈), the progress bar, and mcap output
that carries the ROS 2 message definitions PlotJuggler and Foxglove decode it with.

Input bags are written with rosbags' own serializer (bagutil); expected numbers come from the core.
"""

from __future__ import annotations

import io
import re
import struct
from pathlib import Path

import numpy as np
import pytest
from bagutil import (
    TWO_LINK,
    TWO_LINK_JOINTS,
    State,
    jointstate_cdr,
    png_size,
    read_topic,
    topics_of,
    trajectory_states,
    typestore,
    write_bag,
)

from robot_dynamics import load_model
from robot_dynamics.bags.bagfile import BagReader
from robot_dynamics.bags.node_setup import NodeOptions
from robot_dynamics.bags.process import ProcessOptions, process
from robot_dynamics.bags.reading import batches
from robot_dynamics.bags.sinks import Progress
from robot_dynamics.cli import main
from robot_dynamics.ros.processes import ament_prefixes

NS = 1_000_000_000
T0 = 1_700_000_000 * NS
TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"


@pytest.fixture(scope="module")
def arm():
    return load_model(TWO_LINK)


def run(tmp_path: Path, bag: Path, **node) -> tuple[object, str, Path]:
    out = tmp_path / "out"
    stream = io.StringIO()
    report = process(ProcessOptions(bag, out), NodeOptions(model=str(TWO_LINK), parameters=node), stream=stream)
    return report, stream.getvalue(), out


def jointstate_messages(bag: Path, topic: str) -> list[object]:
    ts = typestore()
    return [ts.deserialize_cdr(d, "sensor_msgs/msg/JointState") for _, d in read_topic(bag, topic)]


# ---------------------------------------------------------------------------------------------- command_terms
def test_process_sums_the_command_terms_and_writes_every_term(tmp_path, arm):
    states = trajectory_states(TWO_LINK_JOINTS, 40)
    bag = write_bag(tmp_path / "in", states)
    _, _, out = run(tmp_path, bag, command_terms=("gravity", "coriolis"))
    ts = typestore()
    commands = [
        ts.deserialize_cdr(d, "std_msgs/msg/Float64MultiArray").data for _, d in read_topic(out, "/effort_commands")
    ]
    q, qd, qdd = (np.array([getattr(s, f) for s in states]) for f in ("position", "velocity", "effort"))
    ref = arm.inverse_dynamics(q, qd, qdd)
    assert np.allclose(np.array(commands), ref.gravity + ref.coriolis, atol=1e-12, rtol=0)
    inertia = np.array([m.effort for m in jointstate_messages(out, "/inverse_dynamics/inertia")])
    assert np.allclose(inertia, ref.inertia, atol=1e-12, rtol=0) and np.abs(inertia).max() > 0.1


def test_process_takes_command_terms_from_the_params_file_and_refuses_bad_ones(tmp_path, arm, capsys):
    states = trajectory_states(TWO_LINK_JOINTS, 10)
    bag = write_bag(tmp_path / "in", states)
    params = tmp_path / "p.yaml"
    params.write_text(
        f"inverse_dynamics:\n  ros__parameters:\n    model_file: {TWO_LINK}\n    command_terms: [gravity]\n"
    )
    assert main(["process", str(bag), "--params", str(params), "-o", str(tmp_path / "a")]) == 0
    ts = typestore()
    commands = [
        ts.deserialize_cdr(d, "std_msgs/msg/Float64MultiArray").data
        for _, d in read_topic(tmp_path / "a", "/effort_commands")
    ]
    q = np.array([s.position for s in states])
    assert np.allclose(commands, arm.inverse_dynamics(q, q * 0, q * 0).gravity, atol=1e-12, rtol=0)
    capsys.readouterr()
    assert (
        main(
            [
                "process",
                str(bag),
                "--model",
                str(TWO_LINK),
                "--command-terms",
                "gravity,lift",
                "-o",
                str(tmp_path / "b"),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "command_terms" in err and "unknown 'lift'" in err


# ---------------------------------------------------------------------------------------------- residuals
def measured_bag(tmp_path: Path, arm, n: int = 3000, sigma: float = 0.05, seed: int = 4, rate: float = 500.0):
    """A joint_state_broadcaster's bag: q at constant velocity (so differentiated q̈ is exactly 0) and effort =
    the model's τ plus seeded Gaussian noise. Returns the bag and the noise added."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate
    qd = np.array([0.4, -0.25])
    q = np.array([0.2, 0.5]) + t[:, None] * qd
    tau = arm.inverse_dynamics(q, np.tile(qd, (n, 1)), np.zeros((n, 2))).total
    noise = sigma * rng.standard_normal((n, 2)) + np.array([0.0, 0.02])  # joint2 also has a bias
    states = [State(T0 + round(t[i] * NS), TWO_LINK_JOINTS, q[i], qd, tau[i] + noise[i]) for i in range(n)]
    return write_bag(tmp_path / "measured", states), noise


def test_residuals_of_measured_torque_are_the_noise_that_was_added(tmp_path, arm):
    bag, noise = measured_bag(tmp_path, arm)
    report, text, _ = run(tmp_path, bag, acceleration_source="differentiate")
    r = report.residuals
    assert r is not None and list(r.count) == [len(noise)] * 2
    assert np.allclose(r.rms(), np.sqrt(np.mean(noise**2, axis=0)), rtol=1e-9, atol=0)
    assert np.allclose(r.largest, np.abs(noise).max(axis=0), rtol=1e-9, atol=0)
    assert np.allclose(r.mean(), noise.mean(axis=0), rtol=1e-9, atol=1e-12)
    assert abs(r.mean()[1] - 0.02) < 0.005 and abs(r.rms()[0] - 0.05) < 0.005  # what was put in, statistically
    rows = [line.split() for line in text.splitlines() if line.strip().startswith("joint")]
    assert [row[0] for row in rows[-2:]] == TWO_LINK_JOINTS
    assert float(rows[-1][1]) == pytest.approx(r.rms()[1], rel=1e-4)  # the printed table says the same


def test_a_model_that_misses_a_payload_shows_it_in_the_residual(tmp_path, arm):
    bag, _ = measured_bag(tmp_path, arm.with_payload(0.5, [0.0, 0.0, 0.0]), sigma=0.0)
    report, _, _ = run(tmp_path, bag, acceleration_source="differentiate")
    assert report.residuals.rms()[0] > 1.0 and report.residuals.mean()[1] > 0.5  # 0.5 kg, 0.9 m out: ~4 N·m


def test_the_plot_shows_measured_against_model_torque(tmp_path, arm):
    bag, _ = measured_bag(tmp_path, arm, n=400)
    out, plot = tmp_path / "out", tmp_path / "residual.png"
    process(
        ProcessOptions(bag, out, plot=plot),
        NodeOptions(model=str(TWO_LINK), parameters={"acceleration_source": "differentiate"}),
        stream=io.StringIO(),
    )
    width, height = png_size(plot)
    assert width > 500 and height > 400


def test_measured_torque_read_as_acceleration_is_warned_about_and_desired_states_are_not(tmp_path, arm, capsys):
    bag, _ = measured_bag(tmp_path, arm, n=500)
    report, _, _ = run(tmp_path, bag)  # acceleration_source message: effort taken for q̈
    assert report.residuals is None and len(report.warnings) == 1
    assert "does not look like q̈" in report.warnings[0] and "use differentiate" in report.warnings[0]
    assert "warning: the JointStates' effort does not look like q̈" in capsys.readouterr().err
    desired = write_bag(tmp_path / "desired", trajectory_states(TWO_LINK_JOINTS, 500, rate_hz=200.0))
    report = process(ProcessOptions(desired, tmp_path / "o2"), NodeOptions(model=str(TWO_LINK)), stream=io.StringIO())
    assert report.warnings == []
    at_rest = [State(T0 + k * NS // 100, TWO_LINK_JOINTS, [0.3, 0.1], [0.0, 0.0], [0.0, 0.0]) for k in range(50)]
    report = process(
        ProcessOptions(write_bag(tmp_path / "rest", at_rest), tmp_path / "o3"),
        NodeOptions(model=str(TWO_LINK)),
        stream=io.StringIO(),
    )
    assert report.warnings == []


# ---------------------------------------------------------------------------------------------- trajectories
def trajectory_cdr(names, rows, stamp_ns=T0) -> bytes:
    ts = typestore()
    T, P = ts.types[TRAJECTORY], ts.types["trajectory_msgs/msg/JointTrajectoryPoint"]
    H, Time, D = (
        ts.types["std_msgs/msg/Header"],
        ts.types["builtin_interfaces/msg/Time"],
        ts.types["builtin_interfaces/msg/Duration"],
    )
    sec, nanosec = divmod(stamp_ns, NS)
    pts = [
        P(
            positions=np.array(q, float),
            velocities=np.array(qd, float),
            accelerations=np.array(qdd, float),
            effort=np.zeros(0),
            time_from_start=D(sec=k, nanosec=0),
        )
        for k, (q, qd, qdd) in enumerate(rows)
    ]
    msg = T(header=H(stamp=Time(sec=sec, nanosec=nanosec), frame_id="base"), joint_names=list(names), points=pts)
    return bytes(ts.serialize_cdr(msg, TRAJECTORY))


def write_trajectories(path: Path, messages: dict[str, list[bytes]], states=()) -> Path:
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = typestore()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        if states:
            js = writer.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=ts)
            for s in states:
                writer.write(js, s.stamp_ns, jointstate_cdr(ts, s))
        for topic, datas in messages.items():
            c = writer.add_connection(topic, TRAJECTORY, typestore=ts)
            for k, data in enumerate(datas):
                writer.write(c, T0 + k * NS, data)
    return path


def test_process_fills_the_efforts_of_a_bags_trajectories(tmp_path, arm):
    rng = np.random.default_rng(9)
    rows = [(list(rng.uniform(-2, 2, 2)), list(rng.uniform(-1, 1, 2)), list(rng.uniform(-3, 3, 2))) for _ in range(8)]
    swapped = [([q[1], q[0], 0.0], [qd[1], qd[0], 0.0], [a[1], a[0], 0.0]) for q, qd, a in rows]
    no_acc = [(q, qd, []) for q, qd, _ in rows[:2]]
    bag = write_trajectories(
        tmp_path / "traj",
        {
            "/joint_trajectory": [trajectory_cdr(TWO_LINK_JOINTS, rows), trajectory_cdr(TWO_LINK_JOINTS, no_acc)],
            "/arm_controller/joint_trajectory": [trajectory_cdr(["joint2", "joint1", "gripper"], swapped)],
        },
        states=trajectory_states(TWO_LINK_JOINTS, 5),
    )
    _, text, out = run(tmp_path, bag)
    topics = topics_of(out)
    assert topics["/inverse_dynamics/joint_trajectory"] == (TRAJECTORY, 1)  # the one without accelerations: none
    assert topics["/inverse_dynamics/arm_controller/joint_trajectory"] == (TRAJECTORY, 1)
    assert topics["/effort_commands"][1] == 5
    assert "trajectories rejected 1: wrong_length 1 (point 0 has 0 accelerations" in text
    q, qd, qdd = (np.array([r[k] for r in rows]) for k in range(3))
    expected = arm.inverse_dynamics(q, qd, qdd).total
    ts = typestore()
    for topic, cols in (
        ("/inverse_dynamics/joint_trajectory", [0, 1]),
        ("/inverse_dynamics/arm_controller/joint_trajectory", [1, 0]),
    ):
        ((_, data),) = read_topic(out, topic)
        msg = ts.deserialize_cdr(data, TRAJECTORY)
        effort = np.array([p.effort for p in msg.points])
        assert np.allclose(effort[:, cols], expected, atol=1e-12, rtol=0)
        assert msg.header.frame_id == "base" and [p.time_from_start.sec for p in msg.points] == list(range(8))
    assert np.all(effort[:, 2] == 0.0)


def test_a_bag_of_trajectories_only_is_processed(tmp_path, arm):
    rows = [([0.1, 0.2], [0.0, 0.0], [0.0, 0.0])]
    bag = write_trajectories(tmp_path / "only", {"/joint_trajectory": [trajectory_cdr(TWO_LINK_JOINTS, rows)]})
    report, text, out = run(tmp_path, bag)
    assert list(topics_of(out)) == ["/inverse_dynamics/joint_trajectory"] and report.trajectories.annotated == 1
    assert "trajectories: 1 annotated (/joint_trajectory → /inverse_dynamics/joint_trajectory)" in text


# ---------------------------------------------------------------------------------------------- progress
def test_the_progress_bar_shows_a_rate_and_an_eta_and_moves_within_a_batch(tmp_path):
    bag = write_bag(tmp_path / "in", trajectory_states(TWO_LINK_JOINTS, 5000))
    seen: list[int] = []
    with BagReader(bag) as reader:
        sizes = [len(b.datas) for b in batches(reader, reader.connections("/joint_states"), 16384, seen.append)]
    assert sizes == [5000] and len(seen) == 5 and sum(seen) == 5000  # one batch, five updates
    stream = io.StringIO()
    bar = Progress(10_000, True, stream)
    bar.update(2500)
    line = bar.line(bar._t0 + 2.0)
    assert "25.0%" in line and "1,250 msg/s" in line and "ETA 0:06" in line
    bar.finish()
    assert stream.getvalue().endswith("\n") and "msg/s" in stream.getvalue()


# ---------------------------------------------------------------------------------------------- mcap schemas
def mcap_records(path: Path) -> tuple[dict[int, tuple[str, str, str]], dict[int, tuple[int, str, str]]]:
    """Schemas (id → name, encoding, text) and channels (id → schema id, topic, message encoding) of an mcap file,
    read with the format's own layout (the summary section repeats them), not with rosbags."""
    data = path.read_bytes()
    assert data[:8] == b"\x89MCAP0\r\n" and data[-8:] == b"\x89MCAP0\r\n"

    def string(body: bytes, at: int) -> tuple[str, int]:
        n = struct.unpack_from("<I", body, at)[0]
        return body[at + 4 : at + 4 + n].decode(), at + 4 + n

    schemas, channels, at = {}, {}, 8
    while at < len(data) - 8:
        op, length = data[at], struct.unpack_from("<Q", data, at + 1)[0]
        body = data[at + 9 : at + 9 + length]
        if op == 0x03:
            sid = struct.unpack_from("<H", body)[0]
            name, k = string(body, 2)
            encoding, k = string(body, k)
            text, _ = string(body, k)
            schemas[sid] = (name, encoding, text)
        elif op == 0x04:
            cid, sid = struct.unpack_from("<HH", body)
            topic, k = string(body, 4)
            encoding, _ = string(body, k)
            channels[cid] = (sid, topic, encoding)
        at += 9 + length
    return schemas, channels


PRIMITIVES = {
    "bool",
    "byte",
    "char",
    "float32",
    "float64",
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
    "string",
    "wstring",
}


def normalised(text: str, package: str) -> list[str]:
    """A .msg definition's field lines: comments and blank lines out, same-package types qualified."""
    lines = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        kind, rest = line.split(None, 1)
        base = re.split(r"[\[<]", kind, maxsplit=1)[0]
        if base not in PRIMITIVES and "/" not in base:
            kind = f"{package}/{kind}"
        lines.append(f"{kind} {' '.join(rest.split())}")
    return lines


def msg_file(name: str) -> str:
    package, _, base = name.replace("/msg/", "/").partition("/")
    for prefix in ament_prefixes():
        path = Path(prefix) / "share" / package / "msg" / f"{base}.msg"
        if path.is_file():
            return path.read_text()
    raise FileNotFoundError(f"{name}.msg in the ament prefixes")


def test_the_mcap_output_carries_the_ros2_message_definitions_plotjuggler_and_foxglove_read(tmp_path, arm):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    rows = [([0.1, 0.2], [0.3, 0.4], [0.5, 0.6])]
    bag = write_trajectories(
        tmp_path / "in",
        {"/joint_trajectory": [trajectory_cdr(TWO_LINK_JOINTS, rows)]},
        states=trajectory_states(TWO_LINK_JOINTS, 20),
    )
    _, _, out = run(tmp_path, bag, publish_mass_matrix=True)
    (mcap,) = out.glob("*.mcap")
    schemas, channels = mcap_records(mcap)
    by_topic = {topic: (schemas[sid], encoding) for sid, topic, encoding in channels.values()}
    expected = {
        "/effort_commands": "std_msgs/msg/Float64MultiArray",
        "/inverse_dynamics/mass_matrix": "std_msgs/msg/Float64MultiArray",
        "/inverse_dynamics/joint_trajectory": TRAJECTORY,
    }
    expected |= {
        f"/inverse_dynamics/{t}": "sensor_msgs/msg/JointState" for t in ("torques", "inertia", "coriolis", "gravity")
    }
    assert {t: s[0][0] for t, s in by_topic.items()} == expected
    for topic, ((name, encoding, text), message_encoding) in by_topic.items():
        assert encoding == "ros2msg" and message_encoding == "cdr", topic
        sections = text.split("=" * 80 + "\n")
        parts = {name: sections[0]}
        for section in sections[1:]:
            head, _, body = section.partition("\n")
            assert head.startswith("MSG: ")
            parts[head[5:]] = body
        needed = {
            "sensor_msgs/msg/JointState": {"std_msgs/Header", "builtin_interfaces/Time"},
            TRAJECTORY: {
                "std_msgs/Header",
                "builtin_interfaces/Time",
                "trajectory_msgs/JointTrajectoryPoint",
                "builtin_interfaces/Duration",
            },
            "std_msgs/msg/Float64MultiArray": {"std_msgs/MultiArrayLayout", "std_msgs/MultiArrayDimension"},
        }[name]
        assert set(parts) == {name} | needed, topic  # every type it uses, and no other
        for part, body in parts.items():  # each one is the ROS 2 installation's own .msg file
            package = part.split("/")[0]
            assert normalised(body, package) == normalised(msg_file(part), package), (topic, part)
        # and it decodes the messages, as a tool that knows nothing but the file would
        store = get_typestore(Stores.EMPTY)
        for part, body in parts.items():
            full = part if "/msg/" in part else part.replace("/", "/msg/")
            store.register(get_types_from_msg(body, full))
        for _, data in read_topic(out, topic):
            msg = store.deserialize_cdr(data, name)
            assert msg is not None
    # the decoded torques are the core's
    store_msgs = [m for m in jointstate_messages(out, "/inverse_dynamics/gravity")]
    q = np.array([s.position for s in trajectory_states(TWO_LINK_JOINTS, 20)])
    assert np.allclose([m.effort for m in store_msgs], arm.inverse_dynamics(q, q * 0, q * 0).gravity, atol=1e-12)
