"""replay and record over real DDS, and `process` against the running node fed the same bag through replay.

Every process here (replay, record, the node) runs in this pytest run's own ROS_DOMAIN_ID with discovery kept on
this machine (conftest_ros.ros_env). Readiness is waited for on events (record says when it subscribes; replay
waits for its subscribers); the only time measurements are the replay rate checks, with wide tolerances because
the two cores are shared.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import numpy as np
import pytest
from bagutil import (
    PANDA_JOINTS,
    TWO_LINK_JOINTS,
    cli_command,
    panda_urdf,
    rclpy_messages,
    read_topic,
    topics_of,
    trajectory_states,
    write_bag,
)
from conftest_ros import DEADLINE, RosEnv, ros_env  # noqa: F401 (fixture)

from robot_dynamics.ros.processes import ManagedProcess

NS = 1_000_000_000
STOP_WITHIN = 10.0  # s: a stop signal must end a tool well within this (it takes a fraction of a second)


def _tool(ros: RosEnv, name: str, *args: str) -> ManagedProcess:
    return ManagedProcess(cli_command(*args), ros.env, ros.log_dir / f"{name}-{time.monotonic_ns()}.log")


def _wait_for_output(proc: ManagedProcess, text: str, timeout: float = DEADLINE) -> None:
    end = time.monotonic() + timeout
    while text not in proc.output():
        if not proc.running():
            raise AssertionError(f"{proc.args} exited before saying {text!r}:\n{proc.output()}")
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {text!r}:\n{proc.output()}")
        time.sleep(0.05)


def _wait_exit(proc: ManagedProcess, timeout: float = DEADLINE) -> int:
    assert proc.process is not None
    code = proc.process.wait(timeout=timeout)
    return code


def _stop(proc: ManagedProcess, sig: int = signal.SIGINT) -> int:
    code, seconds = proc.signal_and_wait(sig, STOP_WITHIN)
    assert code is not None, f"{proc.args} did not stop within {STOP_WITHIN} s of signal {sig}:\n{proc.output()}"
    return code


def _record(ros: RosEnv, out: Path, *topics: str, storage: str = "mcap") -> ManagedProcess:
    proc = _tool(ros, "record", "record", "-o", str(out), "-s", storage, *topics).start()
    _wait_for_output(proc, "Ctrl-C stops")
    return proc


def _replay(ros: RosEnv, bag: Path, *args: str) -> ManagedProcess:
    return _tool(ros, "replay", "replay", str(bag), "--wait-for-subscribers", str(DEADLINE), *args).start()


def _bag(
    tmp_path: Path, n: int = 60, rate_hz: float = 50.0, storage: str = "sqlite3", name: str = "in"
) -> tuple[Path, list]:
    states = trajectory_states(TWO_LINK_JOINTS, n, rate_hz=rate_hz)
    return write_bag(tmp_path / name, states, storage), states


# ---------------------------------------------------------------------------------------------- record ← replay
@pytest.mark.parametrize("source,target", [("sqlite3", "mcap"), ("mcap", "sqlite3")])
def test_replay_then_record_round_trip_keeps_every_message_byte_for_byte(ros_env, tmp_path, source, target):
    bag, _ = _bag(tmp_path, storage=source)
    recorder = _record(ros_env, tmp_path / "rec", "/joint_states", storage=target)
    try:
        player = _replay(ros_env, bag)
        _wait_for_output(recorder, "recording /joint_states")
        assert _wait_exit(player) == 0, player.output()
        assert "published 60 messages" in player.output()
        time.sleep(0.5)  # the last messages in flight
        assert _stop(recorder) == 0
    finally:
        recorder.stop()
    assert [d for _, d in read_topic(tmp_path / "rec", "/joint_states")] == [
        d for _, d in read_topic(bag, "/joint_states")
    ]
    assert "wrote 60 messages" in recorder.output()


def _span(path: Path, topic: str) -> float:
    times = [t for t, _ in read_topic(path, topic)]
    assert times == sorted(times)
    return (times[-1] - times[0]) / NS


def test_replay_keeps_the_recorded_timing_scaled_by_the_rate(ros_env, tmp_path):
    bag, _ = _bag(tmp_path, n=61, rate_hz=50.0)  # 1.2 s of bag
    spans = {}
    for rate in ("1", "3"):
        out = tmp_path / f"rec{rate}"
        recorder = _record(ros_env, out, "/joint_states")
        try:
            player = _replay(ros_env, bag, "--rate", rate)
            assert _wait_exit(player) == 0, player.output()
            time.sleep(0.5)
            assert _stop(recorder) == 0
        finally:
            recorder.stop()
        assert len(read_topic(out, "/joint_states")) == 61
        spans[rate] = _span(out, "/joint_states")
    assert 0.9 < spans["1"] < 2.0, spans  # 1.2 s recorded; receive times on a shared machine
    assert 0.25 < spans["3"] < 0.9, spans  # 0.4 s
    assert spans["1"] / spans["3"] > 1.8, spans


def test_replay_start_offset_remap_and_clock(ros_env, tmp_path):
    bag, states = _bag(tmp_path, n=60, rate_hz=50.0)
    recorder = _record(ros_env, tmp_path / "rec", "/robot/joint_states", "/clock")
    try:
        player = _replay(
            ros_env, bag, "--start", "0.5", "--remap", "/joint_states:=/robot/joint_states", "--clock", "50"
        )
        assert _wait_exit(player) == 0, player.output()
        time.sleep(0.5)
        assert _stop(recorder) == 0
    finally:
        recorder.stop()
    # The tool's own arguments never reach rcl, which would read FROM:=TO as its deprecated remap syntax.
    assert "[rcl]" not in player.output(), player.output()
    got = read_topic(tmp_path / "rec", "/robot/joint_states")
    assert [d for _, d in got] == [d for _, d in read_topic(bag, "/joint_states")][25:]  # t = i / 50 ≥ 0.5 s
    from rosgraph_msgs.msg import Clock

    clock = [m.clock.sec * NS + m.clock.nanosec for _, m in rclpy_messages(tmp_path / "rec", "/clock", Clock)]
    assert len(clock) >= 5 and clock == sorted(clock)
    assert states[25].stamp_ns - NS // 10 <= clock[0] and clock[-1] <= states[-1].stamp_ns + NS // 2


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_replay_loop_runs_until_a_stop_signal_and_record_stops_cleanly(ros_env, tmp_path, sig):
    bag, _ = _bag(tmp_path, n=20, rate_hz=100.0)
    recorder = _record(ros_env, tmp_path / "rec", "--all")  # every topic but /rosout and /parameter_events
    try:
        player = _replay(ros_env, bag, "--loop", "--rate", "2")
        _wait_for_output(recorder, "recording /joint_states")
        time.sleep(1.5)  # about 15 passes
        assert player.running(), player.output()
        assert _stop(player, sig) == 0
        assert "stopped after" in player.output() and "passes" in player.output()
        time.sleep(0.3)
        assert _stop(recorder, sig) == 0
    finally:
        player.stop()
        recorder.stop()
    published = int(player.output().split("stopped after ")[1].split()[0])
    assert published > 40
    assert set(topics_of(tmp_path / "rec")) == {"/joint_states"}
    assert len(read_topic(tmp_path / "rec", "/joint_states")) == published  # nothing lost that was sent


def test_replay_and_record_refuse_bad_arguments_in_one_line(ros_env, tmp_path):
    bag, _ = _bag(tmp_path)
    for args, text in (
        (("replay", str(bag), "--topic", "/nope"), "topic /nope is not in"),
        (("replay", str(tmp_path / "missing")), "no such bag"),
        (("record", "-o", str(bag)), "nothing to record"),
    ):
        proc = _tool(ros_env, "bad", *args).start()
        assert _wait_exit(proc) == 2
        lines = proc.output().strip().splitlines()
        assert len(lines) == 1 and text in lines[0], lines


# ---------------------------------------------------------------------------------------------- process ≡ the node
OUTPUTS = (
    "/effort_commands",
    "/inverse_dynamics/torques",
    "/inverse_dynamics/inertia",
    "/inverse_dynamics/coriolis",
    "/inverse_dynamics/gravity",
)


def test_process_output_equals_the_running_nodes_fed_the_same_bag_through_replay(ros_env, tmp_path):
    """The Panda, q̈ from the message, clamping on (some commands clamped): every recorded output equals process's."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    states = trajectory_states(PANDA_JOINTS, 150, rate_hz=100.0, seed=9)
    for s in states[40:50]:
        s.effort = 300.0 * np.asarray(s.effort)  # beyond the effort limits: clamped
    bag = write_bag(tmp_path / "in", states, "mcap")
    params = tmp_path / "panda.yaml"
    params.write_text(
        f"/**:\n  ros__parameters:\n    model_file: {panda_urdf()}\n    tip_link: panda_hand\n"
        "    acceleration_source: message\n    clamp_to_effort_limits: true\n"
        "    qos_overrides:\n"  # the whole bag fits every queue: a stall on a loaded machine loses nothing
        "      /joint_states:\n        subscription:\n          depth: 200\n"
        + "".join(f"      {topic}:\n        publisher:\n          depth: 200\n" for topic in OUTPUTS)
    )
    node = ros_env.node("panda", ["--params-file", str(params)]).start()
    recorder = _record(ros_env, tmp_path / "rec", *OUTPUTS)
    try:
        for topic in OUTPUTS:
            _wait_for_output(recorder, f"recording {topic}")
        player = _replay(ros_env, bag)
        assert _wait_exit(player) == 0, player.output()
        time.sleep(1.0)
        assert _stop(recorder) == 0
    finally:
        recorder.stop()
        node.stop()
    offline = tmp_path / "offline"
    proc = _tool(ros_env, "process", "process", str(bag), "--params", str(params), "-o", str(offline)).start()
    assert _wait_exit(proc, timeout=120) == 0, proc.output()
    assert "clamped to the effort limits: 10 messages" in proc.output()
    assert {t: n for t, (_, n) in topics_of(offline).items()} == {t: 150 for t in OUTPUTS}

    def by_stamp(path: Path, topic: str) -> dict[int, JointState]:
        return {m.header.stamp.sec * NS + m.header.stamp.nanosec: m for _, m in rclpy_messages(path, topic, JointState)}

    for topic in OUTPUTS[1:]:
        live, batch = by_stamp(tmp_path / "rec", topic), by_stamp(offline, topic)
        assert len(live) == 150, f"the node published {len(live)} of 150 on {topic}:\n{node.output()[-2000:]}"
        assert live == batch, topic
    live = [m for _, m in rclpy_messages(tmp_path / "rec", "/effort_commands", Float64MultiArray)]
    batch = [m for _, m in rclpy_messages(offline, "/effort_commands", Float64MultiArray)]
    assert live == batch  # in order: Float64MultiArray has no stamp
