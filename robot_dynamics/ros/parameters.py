"""The node's parameters, each declared once (`DECLARATIONS`), and what comes straight from the table: the names
(`BY_NAME`, `RUNTIME`, `unknown`), the `--help` text, and the QoS defaults.

From `DECLARATIONS` come the node's declarations and descriptors (`ros.config.declare`), the `--help` text, the
README's table, and `process`'s reading of a params file; `ros.config.configure` checks a set of values against it.
QoS is the ROS 2 way: rclpy's `qos_overrides./<topic>.<publisher|subscription>.<policy>` parameters for the input
and every output.
"""

from __future__ import annotations

from typing import Any

from robot_dynamics.feedforward.choices import TERMS, AccelerationSource
from robot_dynamics.feedforward.timeout import TimeoutPolicy
from robot_dynamics.ros.declaration import Declaration, Flag

ROS_OWN = ("use_sim_time", "start_type_description_service")  # rclpy declares these itself
QOS_PREFIX = "qos_overrides."
DEFAULT_DEPTH = 10  # every input and output: reliable, keep-last 10, volatile, unless qos_overrides say otherwise
WRENCH_FRAMES = ("tip", "base")
EXECUTORS = ("events", "single_threaded")

DECLARATIONS = (
    # where the model comes from, and the outputs' order (read-only)
    Declaration(
        "robot_description",
        "string",
        "",
        "URDF XML. Empty: use model_file, or else the robot_description topic (transient local).",
    ),
    Declaration(
        "model_file",
        "string",
        "",
        "URDF or DH (.yaml) file; package://<pkg>/<path> resolves through the "
        "ament index; a relative path is relative to the working directory.",
    ),
    Declaration(
        "base_link",
        "string",
        "",
        "URDF chain start (empty: the root link).",
        flag=Flag("--base-link", "URDF chain start (default: the root link)", "LINK"),
    ),
    Declaration(
        "tip_link",
        "string",
        "",
        "URDF chain end (empty: the single leaf).",
        flag=Flag("--tip-link", "URDF chain end (default: the single leaf)", "LINK"),
    ),
    Declaration(
        "joints",
        "string_array",
        None,
        "Order of the outputs; must name every model joint once (unset: the chain's order).",
    ),
    Declaration(
        "strict_inertia",
        "bool",
        False,
        "Refuse a model with a physically invalid inertia (otherwise it loads with a warning naming the link).",
        flag=Flag(
            "--strict-inertia",
            "refuse a model with a physically invalid inertia (default: load it with a warning)",
            switch=True,
        ),
    ),
    Declaration(
        "drive_file",
        "string",
        "",
        "Drive file (YAML: each joint's gear ratio, rotor inertia, armature, motor "
        "friction; see the README) whose joints' drives replace the model file's; package:// like model_file.",
        flag=Flag(
            "--drive-file",
            "drive file (YAML) whose joints' drives replace the model file's (else drive_file from --params)",
            "FILE",
        ),
    ),
    Declaration(
        "publish_mass_matrix",
        "bool",
        False,
        "Publish D(q) (+ the drives' armature) on ~/mass_matrix.",
        flag=Flag("--mass-matrix", "also write D(q) on <node>/mass_matrix", switch=True, trajectories=False),
    ),
    Declaration(
        "executor",
        "string",
        "events",
        "events (rclpy.experimental.EventsExecutor driven by a spin_once "
        "loop) or single_threaded (rclpy's default executor).",
        choices=EXECUTORS,
    ),
    Declaration("diagnostics_period", "double", 1.0, "Seconds between /diagnostics messages.", range=(0.05, 60.0)),
    # runtime
    Declaration(
        "gravity",
        "double_array",
        None,
        "Gravity in the base frame, m/s² (unset: the model file's).",
        runtime=True,
        length=3,
    ),
    Declaration("payload.mass", "double", 0.0, "Payload at the tip, kg (0: none).", runtime=True, range=(0.0, 1e4)),
    Declaration(
        "payload.com",
        "double_array",
        (0.0, 0.0, 0.0),
        "Payload centre of mass in the tip frame, m.",
        runtime=True,
        length=3,
    ),
    Declaration(
        "payload.inertia",
        "double_array",
        (0.0,) * 6,
        "Payload inertia about its centre of mass, tip-frame axes, kg·m²: ixx ixy ixz iyy iyz izz (URDF convention).",
        runtime=True,
        length=6,
    ),
    Declaration(
        "friction.viscous",
        "double_array",
        (0.0,),
        "Viscous friction, N·m·s/rad: one value for every joint or one per joint.",
        runtime=True,
        per_joint=True,
        nonnegative=True,
    ),
    Declaration(
        "friction.coulomb",
        "double_array",
        (0.0,),
        "Coulomb friction, N·m: one value for every joint or one per joint.",
        runtime=True,
        per_joint=True,
        nonnegative=True,
    ),
    Declaration(
        "friction.smoothing",
        "double",
        1e-3,
        "Coulomb smoothing: tanh(q̇ / smoothing), rad/s (the drives' Coulomb friction too).",
        runtime=True,
        range=(1e-9, 1000.0),
    ),
    Declaration(
        "friction.from_urdf",
        "bool",
        False,
        "Use the URDF's <dynamics damping friction> as viscous and "
        "Coulomb friction (friction.viscous and friction.coulomb must then be left at 0).",
        runtime=True,
    ),
    Declaration(
        "drive.gear_ratio",
        "double_array",
        None,
        "Gear ratio per joint, motor turns per joint turn (unset: the model or drive file's, else 1).",
        runtime=True,
        per_joint=True,
        nonzero=True,
    ),
    Declaration(
        "drive.armature",
        "double_array",
        None,
        "Armature per joint, kg·m² on the joint side, added to "
        "gear_ratio² · rotor_inertia (unset: the file's, else 0).",
        runtime=True,
        per_joint=True,
        nonnegative=True,
    ),
    Declaration(
        "drive.rotor_inertia",
        "double_array",
        None,
        "Rotor inertia per joint, kg·m², motor side (unset: the file's, else 0).",
        runtime=True,
        per_joint=True,
        nonnegative=True,
    ),
    Declaration(
        "drive.viscous",
        "double_array",
        None,
        "Motor viscous friction per joint, N·m·s/rad, motor side (unset: the file's, else 0).",
        runtime=True,
        per_joint=True,
        nonnegative=True,
    ),
    Declaration(
        "drive.coulomb_positive",
        "double_array",
        None,
        "Motor Coulomb friction moving in +, N·m, motor side (unset: the file's, else 0).",
        runtime=True,
        per_joint=True,
        nonnegative=True,
    ),
    Declaration(
        "drive.coulomb_negative",
        "double_array",
        None,
        "Motor Coulomb friction moving in −, N·m, a magnitude, motor side (unset: the file's, else 0).",
        runtime=True,
        per_joint=True,
        nonnegative=True,
    ),
    Declaration(
        "wrench.force", "double_array", (0.0, 0.0, 0.0), "Force the robot exerts at the tip, N.", runtime=True, length=3
    ),
    Declaration(
        "wrench.torque",
        "double_array",
        (0.0, 0.0, 0.0),
        "Torque the robot exerts at the tip, N·m.",
        runtime=True,
        length=3,
    ),
    Declaration(
        "wrench.frame", "string", "tip", "Frame of wrench.force and wrench.torque.", runtime=True, choices=WRENCH_FRAMES
    ),
    Declaration(
        "acceleration_source",
        "string",
        "message",
        "Where q̈ comes from: message (JointState effort = q̈), differentiate, zero.",
        runtime=True,
        choices=tuple(s.value for s in AccelerationSource),
        flag=Flag(
            "--acceleration-source",
            "q̈ from the JointState effort (message), from differentiated velocities, or zero (default: message)",
            trajectories=False,
        ),
    ),
    Declaration(
        "differentiation.cutoff_frequency",
        "double",
        50.0,
        "Low-pass cut-off for differentiated q̈, Hz.",
        runtime=True,
        range=(0.01, 1e5),
        flag=Flag("--cutoff", "low-pass cut-off for differentiate (default 50)", "HZ", trajectories=False),
    ),
    Declaration(
        "clamp_to_effort_limits",
        "bool",
        True,
        "Clamp effort_commands to the URDF <limit effort>; clamps are counted.",
        runtime=True,
        flag=Flag("--no-clamp", "do not clamp effort_commands to the effort limits", switch=False),
    ),
    Declaration(
        "max_input_age",
        "double",
        0.0,
        "Reject inputs older than this by the node's clock, s (0: no limit).",
        runtime=True,
        range=(0.0, 86400.0),
        offline="it compares stamps with the node's clock",
    ),
    Declaration(
        "max_input_delay",
        "double",
        0.0,
        "Reject inputs that reach the node more than this later than "
        "the quickest ones (now − stamp on the node's clock, less its smallest value of the last second or "
        "two), s (0: no limit): after an overload, no command for a stale state. Needs stamps that advance "
        "with the node's clock.",
        runtime=True,
        range=(0.0, 3600.0),
        offline="it compares stamps with the node's clock",
    ),
    Declaration(
        "command_terms",
        "string_array",
        TERMS,
        "The terms summed into effort_commands (and ~/torques' "
        "effort), e.g. [gravity] for gravity compensation; the term topics carry every term.",
        runtime=True,
        members=TERMS,
        flag=Flag("--command-terms", "the terms summed into effort_commands, e.g. gravity (default: all)", "T1,T2"),
    ),
    Declaration(
        "input_timeout",
        "double",
        0.0,
        "Seconds without a valid joint_states input after which timeout_policy applies, and at shutdown (0: off).",
        runtime=True,
        range=(0.0, 3600.0),
        offline="a bag's inputs do not stop",
    ),
    Declaration(
        "timeout_policy",
        "string",
        "gravity",
        "What effort_commands carries after input_timeout: hold "
        "(the last command), gravity (C(q) at the last position), zero, or stop (nothing is published).",
        runtime=True,
        choices=tuple(p.value for p in TimeoutPolicy),
    ),
    Declaration(
        "timeout_period",
        "double",
        0.01,
        "Seconds between timeout checks, and between the policy's commands while the input is missing.",
        runtime=True,
        range=(0.001, 1.0),
    ),
    Declaration(
        "terms_decimation",
        "integer",
        1,
        "Publish ~/torques, the term topics and ~/mass_matrix for every "
        "n-th processed input (effort_commands goes out for every input).",
        runtime=True,
        range=(1, 100000),
        offline="every input's terms are written",
    ),
)
BY_NAME = {d.name: d for d in DECLARATIONS}
RUNTIME = frozenset(d.name for d in DECLARATIONS if d.runtime)


def help_text() -> str:
    """Every parameter with its default and constraints, for `inverse_dynamics_node --help`."""
    lines = []
    for d in DECLARATIONS:
        value = list(d.default) if isinstance(d.default, tuple) else d.default
        default = "(unset)" if d.default is None else repr(value)
        kind = "runtime" if d.runtime else "read-only"
        extra = f"; {d.constraints}" if d.constraints else ""
        lines.append(f"  {d.name} = {default}  [{d.type}, {kind}{extra}]\n      {d.description}")
    return "\n".join(lines)


def unknown(names: Any) -> list[str]:
    """Given names that no declaration, rclpy itself or a QoS override accounts for (a typo in a params file)."""
    return sorted(n for n in names if n not in BY_NAME and n not in ROS_OWN and not n.startswith(QOS_PREFIX))
