"""A comparison in simulation: everything checked first (no process starts for a bad input), then the node started
once, then each case run from the same initial state with the same gains.

The node is the user's executable (`inverse_dynamics_node`), started with a params file and wired to the sim's
topics by remapping (bridge.Topics.node_arguments); nothing of it is imported here. It dies with this process even
on SIGKILL (PR_SET_PDEATHSIG, set by a two-line trampoline before the node's own executable takes over).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from robot_dynamics.errors import ModelError
from robot_dynamics.model import RobotModel
from robot_dynamics.sim.bridge import NS, Bridge, Topics
from robot_dynamics.sim.controller import Gains
from robot_dynamics.sim.loop import Case, CaseResult, Progress, run_case
from robot_dynamics.sim.robot import Mismatch, SimRobot, build_robot
from robot_dynamics.sim.trajectory import Desired, builtin, from_bag
from robot_dynamics.sources import default_model_path, load_model

CASES = {
    "pd": Case("pd", "PD alone", None),
    "gravity": Case("gravity", "PD + gravity", "gravity"),
    "full": Case("full", "PD + feedforward", "torques"),
    "mismatch": Case("mismatch", "PD + ff, mismatch", "torques", mismatch=Mismatch(mass_scale=1.1)),
}
DEFAULT_PARAMS = Path(__file__).resolve().parent.parent / "config" / "two_link_arm_node.yaml"
CLOCK_GAP = 1.0  # s of sim time between cases, so no answer of one case can carry a stamp of the next


def case(name: str, mode: str = "lockstep", mismatch: Mismatch | None = None) -> Case:
    """A named case in a timing mode; free-running takes the full feedforward as a forward controller does.
    `mismatch` replaces the mismatch case's default (every link's mass and inertia × 1.1)."""
    if name not in CASES:
        raise ModelError(f"unknown case {name!r}: choose from {', '.join(CASES)}")
    c = CASES[name]
    if mismatch is not None and c.mismatch is not None:
        if not (np.isfinite(mismatch.mass_scale) and mismatch.mass_scale > 0):
            raise ModelError(f"the mass scale must be > 0, got {mismatch.mass_scale:g}")
        c = replace(c, mismatch=mismatch)
    if mode == "free":
        c = replace(c, mode="free", feedforward="commands" if c.feedforward == "torques" else c.feedforward)
    elif mode != "lockstep":
        raise ModelError(f"unknown mode {mode!r}: use lockstep or free")
    return c


@dataclass(frozen=True)
class GainChoice:
    """Critically damped at `bandwidth` rad/s per joint (from D(q_d(0))), unless kp/kd are given."""

    bandwidth: float = 20.0
    damping_ratio: float = 1.0
    kp: tuple[float, ...] | None = None
    kd: tuple[float, ...] | None = None


@dataclass(frozen=True)
class SimConfig:
    model_path: Path = field(default_factory=default_model_path)
    base_link: str | None = None
    tip_link: str | None = None
    sim_model: str = "auto"  # urdf, mjcf or auto
    node_params: Path = DEFAULT_PARAMS
    cases: tuple[Case, ...] = tuple(CASES.values())
    duration: float = 2.0
    rate: float = 1000.0
    gains: GainChoice = GainChoice()
    trajectory: Path | None = None  # a bag; None: the built-in trajectory
    trajectory_topic: str | None = None
    timeout: float = 0.25
    integrator: str = "euler"
    topics: Topics = Topics()
    start_node: bool = True  # False: a node is already running, wired as Topics.node_arguments says


@dataclass
class Prepared:
    """Everything a run needs that does not involve ROS, built and checked up front."""

    config: SimConfig
    model: RobotModel
    robots: dict[Mismatch | None, SimRobot]  # a case's mismatch → its simulated robot (None: the matched one)
    desired: Desired
    gains: Gains

    def node_arguments(self) -> list[str]:
        c = self.config
        args = ["--params-file", str(Path(c.node_params).resolve()), *c.topics.node_arguments()]
        args += ["-p", f"model_file:={Path(c.model_path).resolve()}"]
        args += ["-p", f"base_link:={c.base_link}"] if c.base_link else []
        args += ["-p", f"tip_link:={c.tip_link}"] if c.tip_link else []
        return args


def prepare(config: SimConfig) -> Prepared:
    """Load the model, build the simulated robot(s), the trajectory and the gains: a ModelError for any bad input."""
    c = config
    for name, value in (("duration", c.duration), ("rate", c.rate), ("timeout", c.timeout)):
        if not (np.isfinite(value) and value > 0):
            raise ModelError(f"--{name} must be a number > 0, got {value:g}")
    if not Path(c.node_params).is_file():
        raise ModelError(f"no such node parameter file: {c.node_params}")
    is_urdf = Path(c.model_path).suffix.lower() not in (".yaml", ".yml")
    model = load_model(
        c.model_path, base_link=c.base_link if is_urdf else None, tip_link=c.tip_link if is_urdf else None
    )
    options = dict(source=c.sim_model, timestep=1.0 / c.rate, integrator=c.integrator)
    robots: dict[Mismatch | None, SimRobot] = {None: build_robot(model, c.model_path, **options)}  # type: ignore[arg-type]
    for k in c.cases:
        if k.mismatch is not None and k.mismatch not in robots:
            robots[k.mismatch] = build_robot(model, c.model_path, mismatch=k.mismatch, **options)  # type: ignore[arg-type]
    if c.trajectory is None:
        desired = builtin(model.dof, c.duration)
    else:
        desired = from_bag(c.trajectory, model.joint_names, c.trajectory_topic, c.duration)
    g = c.gains
    if g.kp is not None or g.kd is not None:
        if g.kp is None or g.kd is None:
            raise ModelError("give both --kp and --kd, or neither (then --bandwidth chooses them)")
        gains = Gains.explicit(g.kp, g.kd, model.dof)
    else:
        q0 = desired.at(np.zeros(1))[0][0]
        gains = Gains.critically_damped(np.diag(model.mass_matrix(q0)), g.bandwidth, g.damping_ratio)
    return Prepared(c, model, robots, desired, gains)


# The node is exec'd by a small Python trampoline that first asks the kernel to SIGTERM it when its parent dies.
_DIE_WITH_PARENT = (
    "import ctypes, os, signal, sys; ctypes.CDLL(None).prctl(1, signal.SIGTERM); "
    "os.getppid() == int(sys.argv[1]) or sys.exit(0); os.execvp(sys.argv[2], sys.argv[2:])"
)


def node_command(arguments: Sequence[str]) -> list[str]:
    """The node's command line, its life tied to this process's."""
    from robot_dynamics.ros.processes import node_executable

    return [sys.executable, "-c", _DIE_WITH_PARENT, str(os.getpid()), *node_executable(), "--ros-args", *arguments]


def run(
    prepared: Prepared,
    env: Mapping[str, str],
    log_dir: Path,
    *,
    progress: Progress | None = None,
    say: Callable[[str], None] = print,
) -> list[CaseResult]:
    """Start the node (unless told it runs already), run every case, stop the node: the results, case by case."""
    from robot_dynamics.ros.processes import ManagedProcess

    c = prepared.config
    needs_node = any(k.feedforward for k in c.cases)
    node = None
    if needs_node and c.start_node:
        node = ManagedProcess(
            node_command(prepared.node_arguments()), env, Path(log_dir) / "sim_inverse_dynamics_node.log"
        )
    bridge = None
    results: list[CaseResult] = []
    try:
        if node is not None:
            node.start()
        bridge = Bridge(c.topics, prepared.model.joint_names)
        alive = (lambda: node.running()) if node is not None else (lambda: True)
        clock = NS  # sim time starts at 1 s: a zero stamp means "unset" to ROS tools
        for k in c.cases:
            result = run_case(
                prepared.robots[k.mismatch],
                bridge,
                prepared.desired,
                prepared.gains,
                k,
                rate=c.rate,
                timeout=c.timeout,
                clock_start_ns=clock,
                node_alive=alive,
                progress=progress,
                say=say,
            )
            results.append(result)
            clock += int(round((prepared.desired.duration + CLOCK_GAP) * NS))
            if node is not None and not node.running() and k.feedforward:
                say(f"  the node exited ({node.process.returncode if node.process else '?'}); its log: {node.log_path}")
        return results
    finally:
        if bridge is not None:
            bridge.close()
        if node is not None:
            node.stop()
