"""The node's parameters, each declared once: name, type, default, range or choices, description, check.

From `DECLARATIONS` come the node's declarations and descriptors, the `--help` text, the README's table, and
`process`'s reading of a params file. `configure(values)` checks a complete set of values and returns a `Config`,
read by path (`config.friction.viscous`, `config.differentiation.cutoff_frequency`); the node calls it at start-up
and for every parameter change, `process` for the params file and its flags. QoS is the ROS 2 way: rclpy's
`qos_overrides./<topic>.<publisher|subscription>.<policy>` parameters for the input and every output.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from robot_dynamics.errors import ModelError
from robot_dynamics.feedforward.choices import TERMS, AccelerationSource
from robot_dynamics.feedforward.timeout import TimeoutPolicy

if TYPE_CHECKING:  # imported where used: the declarations (and the node's --help) load without numpy or numba
    from robot_dynamics.feedforward.pipeline import PipelineSettings
    from robot_dynamics.model import RobotModel

ROS_OWN = ("use_sim_time", "start_type_description_service")  # rclpy declares these itself
QOS_PREFIX = "qos_overrides."
WRENCH_FRAMES = ("tip", "base")
EXECUTORS = ("events", "single_threaded")
_TYPE_WORDS = {
    "string": "a string",
    "bool": "a bool",
    "integer": "an integer",
    "double": "a double (e.g. 1.0)",
    "double_array": "a list of numbers",
    "string_array": "a list of strings",
}


class ConfigError(ModelError):
    """A start-up problem with the model or a parameter: one line, and exit code 2."""


@dataclass(frozen=True)
class Declaration:
    """One parameter. `default` None: not set (the node declares it uninitialised)."""

    name: str
    type: str  # string | bool | integer | double | double_array | string_array
    default: Any
    description: str
    runtime: bool = False  # changeable while the node runs; otherwise read-only
    range: tuple[float, float] | None = None
    choices: tuple[str, ...] = ()
    length: int | None = None  # exact number of values of a double_array
    per_joint: bool = False  # 1 value for every joint, or one per joint (model order)
    nonnegative: bool = False
    members: tuple[str, ...] = ()  # a string_array's allowed items: at least one, each at most once
    offline: str = ""  # why `process` cannot apply it (it says so when the parameter is set); "" = it applies
    nonzero: bool = False

    @property
    def constraints(self) -> str:
        """The constraints in words, for the descriptor and the README."""
        parts = []
        if self.choices:
            parts.append(" | ".join(self.choices))
        if self.members:
            parts.append(f"one or more of {', '.join(self.members)}")
        if self.length is not None:
            parts.append(f"{self.length} numbers")
        if self.per_joint:
            parts.append("1 or n numbers (model order)")
        if self.nonnegative:
            parts.append("≥ 0")
        if self.nonzero:
            parts.append("≠ 0")
        if self.range is not None:
            parts.append(f"{self.range[0]:g} … {self.range[1]:g}")
        return ", ".join(parts)

    def check(self, value: Any) -> Any:
        """The value, normalised (arrays as tuples); ConfigError naming the parameter if it does not fit."""
        if value is None:
            if self.default is None:
                return None
            raise ConfigError(f"parameter {self.name} must be set")
        value = _typed(self, value)
        if self.choices and value not in self.choices:
            raise ConfigError(f"parameter {self.name} must be one of {', '.join(self.choices)}; got {value!r}")
        if self.range is not None and not self.range[0] <= value <= self.range[1]:
            raise ConfigError(
                f"parameter {self.name} must be within {self.range[0]:g} … {self.range[1]:g}; got {value!r}"
            )
        if self.members:
            _check_members(self, value)
        if self.type == "double_array":
            import numpy as np

            v = np.asarray(value, dtype=float)
            if self.length is not None and len(v) != self.length:
                raise ConfigError(f"parameter {self.name} must be {self.length} numbers, got {len(v)}")
            if self.per_joint and len(v) == 0:
                raise ConfigError(f"parameter {self.name} must have at least one number")
            if not np.isfinite(v).all():
                raise ConfigError(f"parameter {self.name} must be finite, got {list(value)}")
            if self.nonnegative and (v < 0).any():
                raise ConfigError(f"parameter {self.name} must be ≥ 0, got {list(value)}")
            if self.nonzero and (v == 0).any():
                raise ConfigError(f"parameter {self.name} must not be 0, got {list(value)}")
        return value


def _check_members(d: Declaration, value: tuple[str, ...]) -> None:
    unknown_items = [v for v in value if v not in d.members]
    if unknown_items or not value or len(set(value)) != len(value):
        what = (
            f"unknown {', '.join(map(repr, unknown_items))}"
            if unknown_items
            else ("none given" if not value else "a name repeated")
        )
        raise ConfigError(
            f"parameter {d.name} must list one or more of {', '.join(d.members)}, each once; got {list(value)} ({what})"
        )


def _typed(d: Declaration, value: Any) -> Any:
    hint = " (ROS 2 parameters are strictly typed: write 1.0, not 1)" if d.type in ("double", "double_array") else ""
    wrong = ConfigError(f"parameter {d.name} must be {_TYPE_WORDS[d.type]}, got {value!r}{hint}")
    if d.type == "bool":
        if not isinstance(value, bool):
            raise wrong
        return value
    if d.type == "integer":
        if isinstance(value, bool) or not isinstance(value, int):
            raise wrong
        return value
    if d.type == "double":
        if not isinstance(value, float):
            raise wrong
        return value
    if d.type == "string":
        if not isinstance(value, str):
            raise wrong
        return value
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise wrong
    items = list(value)
    if d.type == "string_array":
        if not all(isinstance(x, str) for x in items):
            raise wrong
        return tuple(items)
    if not all(isinstance(x, float) for x in items):  # rclpy's double arrays hold floats only
        raise wrong
    return tuple(float(x) for x in items)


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
    Declaration("base_link", "string", "", "URDF chain start (empty: the root link)."),
    Declaration("tip_link", "string", "", "URDF chain end (empty: the single leaf)."),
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
    ),
    Declaration(
        "drive_file",
        "string",
        "",
        "Drive file (YAML: each joint's gear ratio, rotor inertia, armature, motor "
        "friction; see the README) whose joints' drives replace the model file's; package:// like model_file.",
    ),
    Declaration("publish_mass_matrix", "bool", False, "Publish D(q) (+ the drives' armature) on ~/mass_matrix."),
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
    ),
    Declaration(
        "differentiation.cutoff_frequency",
        "double",
        50.0,
        "Low-pass cut-off for differentiated q̈, Hz.",
        runtime=True,
        range=(0.01, 1e5),
    ),
    Declaration(
        "clamp_to_effort_limits",
        "bool",
        True,
        "Clamp effort_commands to the URDF <limit effort>; clamps are counted.",
        runtime=True,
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


class Config:
    """Checked parameter values, read by path: `config.payload.mass` is the parameter payload.mass."""

    __slots__ = ("values", "_prefix")

    def __init__(self, values: Mapping[str, Any], prefix: str = "") -> None:
        self.values = values
        self._prefix = prefix

    def __getattr__(self, attr: str) -> Any:
        name = self._prefix + attr
        if name in self.values:
            return self.values[name]
        if any(key.startswith(name + ".") for key in self.values):
            return Config(self.values, name + ".")
        raise AttributeError(f"no parameter {name}")

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Config) and other.values == self.values and other._prefix == self._prefix

    __hash__ = None  # type: ignore[assignment]

    def with_changes(self, changes: Mapping[str, Any]) -> Config:
        """A new Config with some values changed, checked as a whole."""
        return configure({**self.values, **changes})

    @property
    def model_from_topic(self) -> bool:
        return not self.robot_description and not self.model_file

    def settings(self) -> PipelineSettings:
        from robot_dynamics.feedforward.pipeline import PipelineSettings

        return PipelineSettings(
            acceleration_source=AccelerationSource(self.acceleration_source),
            cutoff_hz=self.differentiation.cutoff_frequency,
            clamp_to_effort_limits=self.clamp_to_effort_limits,
            max_input_age=self.max_input_age,
            max_input_delay=self.max_input_delay,
            command_terms=tuple(t for t in TERMS if t in self.command_terms),
        )

    def applied_to(self, model: RobotModel) -> RobotModel:
        """The model with this gravity, payload, friction, drives and wrench; ConfigError (naming the parameter)
        otherwise."""
        try:
            if self.gravity is not None:
                model = model.with_gravity(self.gravity)
            p, f, w = self.payload, self.friction, self.wrench
            model = model.with_payload(p.mass, p.com, p.inertia)
            per_joint = {
                name: _per_joint(self.values[name], name, model.dof)
                for name in ("friction.viscous", "friction.coulomb")
            }
            if f.from_urdf:
                given = [name for name in per_joint if any(self.values[name])]
                if given:
                    raise ConfigError(
                        f"parameter {given[0]} is set and so is friction.from_urdf: the URDF's "
                        "<dynamics> is the friction then (leave friction.viscous and friction.coulomb "
                        "at 0)"
                    )
                model = model.with_urdf_friction(f.smoothing)
            else:
                model = model.with_friction(*per_joint.values(), f.smoothing)
            model = _with_drive_parameters(model, self.values)
            return model.with_wrench(w.force, w.torque, w.frame)
        except ConfigError:
            raise
        except (ModelError, ValueError) as exc:
            text = str(exc)
            raise ConfigError(text if text.startswith("parameter") else f"parameter {text}") from None


def _per_joint(values: tuple[float, ...], name: str, dof: int) -> float | list[float]:
    """A per-joint parameter's value for the model: one number for every joint, or one per joint."""
    if len(values) not in (1, dof):
        raise ConfigError(
            f"parameter {name} must have 1 value or {dof} (one per joint, model order), got {len(values)}"
        )
    return values[0] if len(values) == 1 else list(values)


def _with_drive_parameters(model: RobotModel, values: Mapping[str, Any]) -> RobotModel:
    """The model with the drive.* parameters that are set replacing those fields of its drives (the file's)."""
    from robot_dynamics.drives import Drives, checked_drives

    given = {key: values[f"drive.{key}"] for key in Drives.FIELDS if values.get(f"drive.{key}") is not None}
    if not given:
        return model
    fields = {key: getattr(model.drives, key) for key in Drives.FIELDS}
    fields.update({key: _per_joint(value, f"drive.{key}", model.dof) for key, value in given.items()})
    return model.with_drives(
        checked_drives(model.dof, *(fields[key] for key in Drives.FIELDS), joint_names=model.joint_names)
    )


def configure(values: Mapping[str, Any]) -> Config:
    """Every declared parameter's value (a missing one takes its default), checked; ConfigError names the first
    that does not fit. Names that are not declared are left out (see `unknown`)."""
    checked = {d.name: d.check(values.get(d.name, d.default)) for d in DECLARATIONS}
    if checked["robot_description"] and checked["model_file"]:
        raise ConfigError("parameters robot_description and model_file are both set: set one of them")
    return Config(checked)


def declare(node: Any) -> dict[str, Any]:
    """Declare every parameter on an rclpy node (overrides from --params-file / -p apply) and return the values
    (None: not set). rclpy checks types and ranges here; its refusal becomes the same ConfigError `configure` gives."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
    from rclpy.exceptions import ParameterException, ParameterUninitializedException
    from rclpy.parameter import Parameter

    values = {}
    overrides = getattr(node, "_parameter_overrides", {})
    for d in DECLARATIONS:
        descriptor = ParameterDescriptor(
            description=d.description, read_only=not d.runtime, additional_constraints=d.constraints
        )
        if d.range is not None and d.type == "double":
            descriptor.floating_point_range = [FloatingPointRange(from_value=d.range[0], to_value=d.range[1], step=0.0)]
        if d.range is not None and d.type == "integer":
            descriptor.integer_range = [IntegerRange(from_value=d.range[0], to_value=d.range[1], step=1)]
        default = getattr(Parameter.Type, d.type.upper()) if d.default is None else d.default
        try:
            node.declare_parameter(d.name, list(default) if isinstance(default, tuple) else default, descriptor)
        except ParameterException as exc:
            given = overrides[d.name].value if d.name in overrides else None
            d.check(given)  # raises our ConfigError for the value rclpy refused
            raise ConfigError(f"parameter {d.name}: {' '.join(str(exc).split())}") from None
        try:
            values[d.name] = node.get_parameter(d.name).value
        except ParameterUninitializedException:
            values[d.name] = None
    return values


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


def ignored_offline(config: Config) -> list[str]:
    """A note for each parameter set away from its default that `process` cannot apply, and why."""
    return [
        f"{d.name} is ignored offline: {d.offline}"
        for d in DECLARATIONS
        if d.offline and config.values[d.name] != d.default
    ]


def unknown(names: Any) -> list[str]:
    """Given names that no declaration, rclpy itself or a QoS override accounts for (a typo in a params file)."""
    return sorted(n for n in names if n not in BY_NAME and n not in ROS_OWN and not n.startswith(QOS_PREFIX))


DEFAULT_DEPTH = 10  # every input and output: reliable, keep-last 10, volatile, unless qos_overrides say otherwise
