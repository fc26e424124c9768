"""Command-line habits: --version, a --help that loads nothing heavy, `annotate` for trajectory files, `derive`
with package://, the tools' exit codes, and warnings instead of silence when record or replay did nothing."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from bagutil import TWO_LINK, TWO_LINK_JOINTS, cli, cli_command, trajectory_states, write_bag
from conftest_ros import ros_env  # noqa: F401 (fixture)

import robot_dynamics
from robot_dynamics import load_model
from robot_dynamics.cli import SUBCOMMAND_MODULES, main
from robot_dynamics.demo import default_plot

SUBCOMMANDS = ["demo", "replay", "record", "process", "inspect", "derive", "annotate", "sim"]
HEAVY = ("numpy", "numba", "rclpy", "sympy", "matplotlib", "rosbags")


# ---------------------------------------------------------------------------------------------- --version, --help
def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0 and capsys.readouterr().out.strip() == f"robot-dynamics {robot_dynamics.__version__}"


@pytest.mark.parametrize("args", [[], *[[c] for c in SUBCOMMANDS], ["--version"]])
def test_help_and_version_load_none_of_the_heavy_modules(args):
    """What makes --help slow is importing numba (and numpy, rclpy) first: none of them may be loaded by it."""
    code = textwrap.dedent(f"""
        import sys
        from robot_dynamics.cli import main
        try:
            main({[*args, "--help"] if args != ["--version"] else args!r})
        except SystemExit as exc:
            assert exc.code == 0, exc.code
        print(sorted(m for m in {HEAVY!r} if m in sys.modules))
    """)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == "[]", args


def test_the_nodes_help_lists_parameters_with_defaults_and_topics_and_loads_nothing_heavy():
    code = (
        "import sys\nfrom robot_dynamics.ros.executable import main\nassert main(['inverse_dynamics_node', "
        f"'--help']) == 0\nprint(sorted(m for m in {HEAVY!r} if m in sys.modules))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert out.strip().splitlines()[-1] == "[]"
    for needle in (
        "command_terms = ['inertia', 'coriolis', 'gravity', 'friction', 'external', 'drive']",
        "input_timeout = 0.0",
        "timeout_policy = 'gravity'  [string, runtime; hold | gravity | zero | stop]",
        "joint_trajectory (input)",
        "~/joint_trajectory  [trajectory_msgs/msg/JointTrajectory",
        "effort_commands  [std_msgs/msg/Float64MultiArray",
    ):
        assert needle in out, needle


def test_every_subcommand_module_is_registered():
    assert "robot_dynamics.annotate" in SUBCOMMAND_MODULES


def test_the_demos_default_plot_follows_the_model():
    assert default_plot(None) == "two_link_terms.png"
    assert default_plot("/robots/panda.urdf") == "panda_terms.png"


# ---------------------------------------------------------------------------------------------- annotate
ECHOED = """\
header:
  stamp:
    sec: 12
    nanosec: 5
  frame_id: base
joint_names:
- joint2
- joint1
points:
- positions:
  - 0.3
  - -0.7
  velocities:
  - 0.1
  - 0.2
  accelerations:
  - 1.0
  - -2.0
  effort: []
  time_from_start:
    sec: 0
    nanosec: 0
- positions: [0.5, 0.1]
  velocities: [0.0, 0.0]
  accelerations: [0.0, 0.0]
  effort: []
  time_from_start: {sec: 1, nanosec: 500000000}
---
"""


def test_annotate_fills_the_effort_of_a_trajectory_echoed_as_yaml(tmp_path, capsys):
    import yaml

    source, out = tmp_path / "plan.yaml", tmp_path / "plan_effort.yaml"
    source.write_text(ECHOED)
    assert main(["annotate", str(source), "--model", str(TWO_LINK), "-o", str(out)]) == 0
    doc = yaml.safe_load(out.read_text())
    arm = load_model(TWO_LINK)
    assert doc["header"]["frame_id"] == "base" and doc["joint_names"] == ["joint2", "joint1"]
    for point in doc["points"]:
        q, qd, qdd = (point[k][::-1] for k in ("positions", "velocities", "accelerations"))
        assert np.allclose(point["effort"][::-1], arm.inverse_dynamics(q, qd, qdd).total, atol=1e-12, rtol=0)
    assert doc["points"][1]["time_from_start"] == {"sec": 1, "nanosec": 500000000}
    assert main(["annotate", str(source), "--model", str(TWO_LINK), "--command-terms", "gravity"]) == 0
    gravity = yaml.safe_load(capsys.readouterr().out)["points"][0]["effort"]
    assert np.allclose(gravity[::-1], arm.inverse_dynamics([-0.7, 0.3], [0, 0], [0, 0]).gravity, atol=1e-12)


def test_annotate_takes_the_csv_process_writes(tmp_path):
    bag = write_bag(tmp_path / "in", trajectory_states(TWO_LINK_JOINTS, 30))
    table = tmp_path / "run.csv"
    assert main(["process", str(bag), "--model", str(TWO_LINK), "-o", str(tmp_path / "o"), "--csv", str(table)]) == 0
    out = tmp_path / "annotated.csv"
    assert main(["annotate", str(table), "--model", str(TWO_LINK), "-o", str(out)]) == 0
    import csv

    rows = list(csv.DictReader(out.open()))
    original = list(csv.DictReader(table.open()))
    assert len(rows) == 30 and all(r["stamp_ns"] == o["stamp_ns"] for r, o in zip(rows, original))
    for r in rows:  # the node's command for that row: what `process` wrote as effort_command
        for j in TWO_LINK_JOINTS:
            assert float(r[f"effort.{j}"]) == pytest.approx(float(r[f"effort_command.{j}"]), abs=1e-12)


@pytest.mark.parametrize(
    ("text", "suffix", "needle"),
    [
        (
            "joint_names: [joint1, joint2]\npoints:\n- {positions: [0, 0], velocities: [0, 0]}\n",
            ".yaml",
            "point 0 has 0 accelerations for 2 joint names",
        ),
        (
            "position.joint1,position.joint2,velocity.joint1,velocity.joint2\n0,0,0,0\n",
            ".csv",
            "no acceleration.joint1 column",
        ),
        (
            "joint_names: [joint1]\npoints:\n- {positions: [0], velocities: [0], accelerations: [0]}\n",
            ".yaml",
            "'joint2' not in the message",
        ),
        ("joint_names: [joint1, joint2]\npoints: []\n", ".yaml", "a trajectory with no points"),
        ("points: 3\n", ".yaml", "expected a JointTrajectory with joint_names and points"),
        ("[1, 2", ".yaml", "not YAML"),
        ("a,b\n1,2\n", ".csv", "no position.<joint> columns"),
    ],
)
def test_annotate_refuses_what_it_cannot_annotate_in_one_line(tmp_path, capsys, text, suffix, needle):
    source = tmp_path / f"t{suffix}"
    source.write_text(text)
    assert main(["annotate", str(source), "--model", str(TWO_LINK), "-o", str(tmp_path / f"out{suffix}")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and needle in err, err
    assert not (tmp_path / f"out{suffix}").exists()


# ---------------------------------------------------------------------------------------------- derive, inspect
def test_derive_takes_package_uris(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("AMENT_PREFIX_PATH", "/nonexistent")  # robot_dynamics' own config/ is found regardless
    assert main(["derive", "package://robot_dynamics/config/two_link_arm.yaml", "--symbolic"]) == 0
    assert "L1*L2*m2*sin(q2)" in capsys.readouterr().out
    assert main(["derive", "package://no_such_package/robot.urdf"]) == 2
    assert "package 'no_such_package' is not in the ament index" in capsys.readouterr().err


def test_inspect_refuses_a_namespace_that_is_not_one(capsys):
    assert main(["inspect", "--namespace", "/not a/name", "--timeout", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "is not a ROS namespace" in err


def test_inspect_once_stopped_before_its_table_is_an_interruption(ros_env):
    process = subprocess.Popen(
        cli_command("inspect", "--namespace", "/nobody_here", "--once"),
        env=ros_env.env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        time.sleep(3.0)  # let it start (no timing is measured: it waits for a table that never comes)
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=30) == 130
    finally:
        if process.poll() is None:
            process.kill()


# ---------------------------------------------------------------------------------------------- record, replay
def test_record_warns_about_a_topic_that_never_appeared_and_exits_1_when_nothing_was_recorded(ros_env, tmp_path):
    result = cli("record", "-o", str(tmp_path / "rec"), "/never_published_here", "--duration", "1.5", env=ros_env.env)
    assert result.returncode == 1, result.stderr
    assert "record: warning: /never_published_here never appeared: nothing was recorded from it" in result.stderr
    assert "record: warning: nothing was recorded" in result.stderr


def test_replay_warns_and_exits_1_when_nothing_was_published(ros_env, tmp_path):
    bag = write_bag(tmp_path / "in", trajectory_states(TWO_LINK_JOINTS, 10))  # 0.09 s of messages
    result = cli("replay", str(bag), "--start", "5", env=ros_env.env)
    assert result.returncode == 1, result.stderr
    assert "replay: warning: /joint_states had no message to publish after --start 5 s" in result.stderr
    assert "replay: warning: nothing was published" in result.stderr
    assert cli("replay", str(bag), env=ros_env.env).returncode == 0
