"""The closed loop over real DDS: the node's feedforward beside a simulated controller, and stopping any part of it.

Each run leases its own ROS_DOMAIN_ID (conftest_ros) and its own namespace; lockstep runs on sim time, so the
errors compared here are the same on a loaded machine. Waits are for events, with deadlines that only catch hangs.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("mujoco")

from conftest_ros import DEADLINE, probe, ros_context, ros_env  # noqa: F401

from robot_dynamics.sim.bridge import Topics
from robot_dynamics.sim.session import SimConfig, case, prepare, run


def namespace(tag: str) -> str:
    return f"/sim_test_{tag}_{os.getpid()}"


def test_the_nodes_feedforward_cuts_the_tracking_error_at_least_5x(ros_env) -> None:
    config = SimConfig(
        cases=(case("pd"), case("full")), duration=1.0, timeout=DEADLINE, topics=Topics(namespace=namespace("ff"))
    )
    pd, full = run(prepare(config), ros_env.env, ros_env.log_dir)
    assert full.counts.on_time == len(full.t) == 1000 and full.counts.timeouts == 0  # every step had its own
    assert pd.rms_all() > 1e-2  # PD alone really lags on this trajectory
    assert full.rms_all() <= pd.rms_all() / 5, (full.rms_all(), pd.rms_all())
    assert (full.rms() <= pd.rms() / 5).all()


# ---------------------------------------------------------------------------------------------- stopping
def node_pids(ns: str) -> list[int]:
    """Processes whose command line carries the node's namespace remap (the node exec's into its own executable)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmdline = (entry / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if f"__ns:={ns}".encode() in cmdline:
                found.append(int(entry.name))
    return found


def start_sim(ros_env, ns: str, *extra: str) -> subprocess.Popen[str]:
    args = [sys.executable, "-m", "robot_dynamics", "sim", "--cases", "full", "--no-files", "--namespace", ns, *extra]
    return subprocess.Popen(args, env=ros_env.env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def wait_until_stepping(probe, ns: str, sim: subprocess.Popen[str]) -> None:
    """The case has started: the simulated robot publishes its measured state."""
    from sensor_msgs.msg import JointState

    box = probe.collect(JointState, f"{ns}/joint_states")

    def stepping() -> bool:
        if sim.poll() is not None:
            raise AssertionError(f"the sim exited early:\n{sim.stdout.read() if sim.stdout else ''}")
        return len(box) > 0

    probe.spin_until(stepping, what="the simulated robot's first measured state")


def assert_no_process_left(ns: str) -> None:
    end = time.monotonic() + DEADLINE
    while node_pids(ns):
        assert time.monotonic() < end, f"processes left behind: {node_pids(ns)}"
        time.sleep(0.05)


def test_a_node_that_dies_is_held_for_one_timeout_then_zero_said_once(ros_env, probe) -> None:
    ns = namespace("node_dies")
    sim = start_sim(ros_env, ns, "--duration", "3", "--timeout", "0.2")
    try:
        wait_until_stepping(probe, ns, sim)
        (pid,) = node_pids(ns)
        os.kill(pid, signal.SIGKILL)
        out, _ = sim.communicate(timeout=DEADLINE)
    finally:
        if sim.poll() is None:
            sim.kill()
            sim.wait()
    assert sim.returncode == 1, out
    assert out.count("applying zero feedforward") == 1, out
    assert re.search(r"feedforward steps\s+\d+/1/\d+", out), out  # exactly one step held, the rest zero
    assert "steps ran with zero feedforward: the comparison is not valid" in out
    assert_no_process_left(ns)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGKILL], ids=["SIGTERM", "SIGINT", "SIGKILL"])
def test_stopping_the_sim_leaves_no_process_behind(ros_env, probe, sig: int) -> None:
    ns = namespace(f"stop_{int(sig)}")
    sim = start_sim(ros_env, ns, "--duration", "60")
    out = ""
    try:
        wait_until_stepping(probe, ns, sim)
        assert len(node_pids(ns)) == 1
        sim.send_signal(sig)
        out, _ = sim.communicate(timeout=DEADLINE)
    finally:
        if sim.poll() is None:
            sim.kill()
            sim.wait()
    expected = {signal.SIGTERM: 130, signal.SIGINT: 130, signal.SIGKILL: -signal.SIGKILL}[sig]
    assert sim.returncode == expected, f"exit {sim.returncode}, output:\n{out[-3000:]}"
    assert_no_process_left(ns)  # SIGKILL: the kernel ends the node (PR_SET_PDEATHSIG), nobody else can
