"""MuJoCo is the simulation's dependency only: the library, the node and the command line never import it."""

from __future__ import annotations

import subprocess
import sys

CHECK = """
import sys
import robot_dynamics
import robot_dynamics.ros.node
import robot_dynamics.cli
import robot_dynamics.sim.command
robot_dynamics.cli.build_parser()  # every subcommand registered, `sim` included
robot_dynamics.load_model(robot_dynamics.default_model_path()).inverse_dynamics([0, 0], [0, 0], [0, 0])
print(sorted(m for m in sys.modules if m == "mujoco" or m.startswith("mujoco.")))
"""


def test_mujoco_is_imported_by_the_simulation_only() -> None:
    done = subprocess.run([sys.executable, "-c", CHECK], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"
    # and the simulation does import it: the check above would notice if it came in through the library
    sim = subprocess.run(
        [sys.executable, "-c", "import sys, robot_dynamics.sim.robot; print('mujoco' in sys.modules)"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert sim.stdout.strip() == "True", sim.stderr
