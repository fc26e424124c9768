"""`robot-dynamics inspect`: the table it draws, and the live tool fed the node's topics from a replayed bag.

The live tests replay a bag of the node's outputs made by `process` from one constant state, so the table's
numbers are known: they must be the model's terms for that state.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from bagutil import TWO_LINK, TWO_LINK_JOINTS, State, cli_command, write_bag
from conftest_ros import DEADLINE, RosEnv, ros_env  # noqa: F401 (fixture)

from robot_dynamics import load_model
from robot_dynamics.bags.inspect import Latest, render
from robot_dynamics.ros.processes import ManagedProcess

Q, QD, QDD = [0.3, -0.7], [1.0, 2.0], [0.5, -0.5]
OUTPUT_TOPICS = [
    "/inverse_dynamics/torques",
    "/inverse_dynamics/inertia",
    "/inverse_dynamics/coriolis",
    "/inverse_dynamics/gravity",
]


def _joint_state(names, position=(), velocity=(), effort=(), sec=12, nanosec=500_000_000):
    stamp = SimpleNamespace(sec=sec, nanosec=nanosec)
    return SimpleNamespace(
        header=SimpleNamespace(stamp=stamp),
        name=list(names),
        position=list(position),
        velocity=list(velocity),
        effort=list(effort),
    )


def test_the_table_shows_each_term_their_sum_the_command_and_marks_clamps():
    latest = Latest()
    latest.take("torques", _joint_state(["a", "b"], [0.1, 0.2], [1.0, 2.0], [6.0, 5.0]))
    latest.take("inertia", _joint_state(["b", "a"], effort=[1.0, 2.0]))  # another order: matched by name
    latest.take("coriolis", _joint_state(["a", "b"], effort=[0.5, 0.5]))
    latest.take("gravity", _joint_state(["a", "b"], effort=[3.5, 10.0]))
    latest.diagnostics = {"input rate (Hz)": "999.5", "rejected": "3"}
    latest.diagnostics_message = "3 input(s) rejected in the last 1.0 s"
    lines = render(latest, "/inverse_dynamics").splitlines()
    assert "node: input 999.5 Hz, 3 rejected" in lines[0] and "stamp 12.500 s" in lines[1]
    header = lines[3].split()
    assert header == ["joint", "q", "q̇", "inertia", "coriolis", "gravity", "total", "τ", "command"]
    a, b = lines[4].split(), lines[5].split()
    assert a == ["a", "0.1000", "1.0000", "2.0000", "0.5000", "3.5000", "6.0000", "6.0000"]
    assert b[:7] == ["b", "0.2000", "2.0000", "1.0000", "0.5000", "10.0000", "11.5000"] and b[7] == "5.0000*"


def _tool(ros: RosEnv, name: str, *args: str) -> ManagedProcess:
    return ManagedProcess(cli_command(*args), ros.env, ros.log_dir / f"{name}-{time.monotonic_ns()}.log")


@pytest.fixture
def outputs_bag(tmp_path: Path) -> Path:
    """The node's outputs for 50 copies of one state, made by `process`."""
    states = [State(1_000_000_000 + i * 10_000_000, TWO_LINK_JOINTS, Q, QD, QDD) for i in range(50)]
    bag = write_bag(tmp_path / "in", states, "mcap")
    from robot_dynamics.cli import main

    assert main(["process", str(bag), "--model", str(TWO_LINK), "-o", str(tmp_path / "outputs")]) == 0
    return tmp_path / "outputs"


def _replay_loop(ros: RosEnv, bag: Path) -> ManagedProcess:
    args = ["replay", str(bag), "--loop"] + [x for t in OUTPUT_TOPICS for x in ("--topic", t)]
    return _tool(ros, "replay", *args).start()


def test_inspect_once_prints_the_nodes_terms(ros_env, outputs_bag):
    terms = load_model(TWO_LINK).inverse_dynamics(np.array(Q), np.array(QD), np.array(QDD))
    player = _replay_loop(ros_env, outputs_bag)
    try:
        inspect = _tool(ros_env, "inspect", "inspect", "--once", "--timeout", str(DEADLINE)).start()
        assert inspect.process is not None
        assert inspect.process.wait(timeout=DEADLINE + 10) == 0, inspect.output()
    finally:
        player.stop()
    lines = inspect.output().strip().splitlines()
    assert lines[0].startswith("/inverse_dynamics — input ")
    rate = float(lines[0].split("input ")[1].split()[0])
    assert rate > 10.0  # replayed at 100 Hz; anything near that is right on a busy machine
    rows = {line.split()[0]: line.split() for line in lines[4:6]}
    for k, name in enumerate(TWO_LINK_JOINTS):
        cells = [float(x.rstrip("*")) for x in rows[name][1:]]
        expected = [Q[k], QD[k], terms.inertia[k], terms.coriolis[k], terms.gravity[k], terms.total[k], terms.total[k]]
        assert cells == pytest.approx(expected, abs=6e-5), name


def test_inspect_gives_up_after_its_timeout_in_one_line(ros_env):
    inspect = _tool(ros_env, "inspect", "inspect", "--namespace", "/nobody", "--timeout", "1").start()
    assert inspect.process is not None
    assert inspect.process.wait(timeout=DEADLINE) == 1
    lines = inspect.output().strip().splitlines()
    assert len(lines) == 1 and "nothing on /nobody/torques" in lines[0]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_inspect_stops_on_a_signal(ros_env, outputs_bag, sig):
    player = _replay_loop(ros_env, outputs_bag)
    try:
        inspect = _tool(ros_env, "inspect", "inspect", "--refresh", "10").start()
        end = time.monotonic() + DEADLINE
        while "gravity" not in inspect.output():  # a table has been printed: it is running
            assert time.monotonic() < end and inspect.running(), inspect.output()
            time.sleep(0.05)
        code, _ = inspect.signal_and_wait(sig, 10.0)
        assert code == 0, inspect.output()
    finally:
        player.stop()
