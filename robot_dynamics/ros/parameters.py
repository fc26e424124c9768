"""The node's parameters: declarations with descriptors, validation, and applying them to a model.

Two groups:
- start-up (read-only): where the model comes from, the output order, QoS, the executor;
- runtime: gravity, payload.*, friction.*, wrench.*, acceleration_source, differentiation.cutoff_frequency,
  clamp_to_effort_limits, max_input_age — validated and applied between two messages, without a restart.

Descriptors carry the types and the scalar ranges (rclpy enforces both); lengths of arrays and the choices of the
string parameters are checked here, because descriptors cannot express them.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, ParameterException, ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from robot_dynamics.errors import ModelError
from robot_dynamics.model import RobotModel
from robot_dynamics.ros.conversions import AccelerationSource, PipelineSettings
from robot_dynamics.sources import load_model

RELIABILITY = {"reliable": ReliabilityPolicy.RELIABLE, "best_effort": ReliabilityPolicy.BEST_EFFORT}
EXECUTORS = ("events", "single_threaded")
WRENCH_FRAMES = ("tip", "base")
PACKAGE = "robot_dynamics"


class ConfigError(ModelError):
    """A start-up problem with the model or a parameter: the node prints it in one line and exits non-zero."""


# ---------------------------------------------------------------------------------------------- declarations
@dataclass(frozen=True)
class Spec:
    """One parameter: default (a value, or a Parameter.Type for 'not set'), description, constraints."""

    name: str
    default: Any
    description: str
    read_only: bool = False
    float_range: tuple[float, float] | None = None
    int_range: tuple[int, int] | None = None
    constraints: str = ""

    def descriptor(self) -> ParameterDescriptor:
        d = ParameterDescriptor(description=self.description, read_only=self.read_only, additional_constraints=self.constraints)
        if self.float_range is not None:
            d.floating_point_range = [FloatingPointRange(from_value=self.float_range[0], to_value=self.float_range[1], step=0.0)]
        if self.int_range is not None:
            d.integer_range = [IntegerRange(from_value=self.int_range[0], to_value=self.int_range[1], step=1)]
        return d


STARTUP_SPECS = (
    Spec("robot_description", "", "URDF XML. Empty: use model_file, or else the robot_description topic (transient local).", True),
    Spec("model_file", "", "URDF or DH (.yaml) file; package://<pkg>/<path> resolves through the ament index; "
         "a relative path is relative to the working directory.", True),
    Spec("base_link", "", "URDF chain start (empty: the root link).", True),
    Spec("tip_link", "", "URDF chain end (empty: the single leaf).", True),
    Spec("joints", Parameter.Type.STRING_ARRAY, "Order of the outputs; must name every model joint once (unset: the chain's order).", True),
    Spec("publish_mass_matrix", False, "Publish D(q) on ~/mass_matrix.", True),
    Spec("qos.input.depth", 10, "History depth of the joint_states subscription.", True, int_range=(1, 10000)),
    Spec("qos.input.reliability", "reliable", "joint_states subscription reliability.", True, constraints="reliable | best_effort"),
    Spec("qos.output.depth", 10, "History depth of every output publisher.", True, int_range=(1, 10000)),
    Spec("qos.output.reliability", "reliable", "Output publishers' reliability.", True, constraints="reliable | best_effort"),
    Spec("executor", "events", "events (rclpy.experimental.EventsExecutor, driven by a spin_once loop: ~40 % less CPU "
         "per message than the default, measured) or single_threaded (rclpy's default executor).", True,
         constraints="events | single_threaded"),
    Spec("diagnostics_period", 1.0, "Seconds between /diagnostics messages.", True, float_range=(0.05, 60.0)),
)

RUNTIME_SPECS = (
    Spec("gravity", Parameter.Type.DOUBLE_ARRAY, "Gravity in the base frame, m/s² (unset: the model file's).", constraints="3 numbers"),
    Spec("payload.mass", 0.0, "Payload at the tip, kg (0: none).", float_range=(0.0, 10000.0)),
    Spec("payload.com", [0.0, 0.0, 0.0], "Payload centre of mass in the tip frame, m.", constraints="3 numbers"),
    Spec("payload.inertia", [0.0] * 6, "Payload inertia about its centre of mass, tip-frame axes, kg·m².",
         constraints="6 numbers: ixx ixy ixz iyy iyz izz (URDF convention)"),
    Spec("friction.viscous", [0.0], "Viscous friction, N·m·s/rad: one value for every joint or one per joint (model order).",
         constraints="1 or n numbers ≥ 0"),
    Spec("friction.coulomb", [0.0], "Coulomb friction, N·m: one value for every joint or one per joint (model order).",
         constraints="1 or n numbers ≥ 0"),
    Spec("friction.smoothing", 1e-3, "Coulomb smoothing: tanh(q̇ / smoothing), rad/s.", float_range=(1e-9, 1000.0)),
    Spec("wrench.force", [0.0, 0.0, 0.0], "Force the robot exerts at the tip, N.", constraints="3 numbers"),
    Spec("wrench.torque", [0.0, 0.0, 0.0], "Torque the robot exerts at the tip, N·m.", constraints="3 numbers"),
    Spec("wrench.frame", "tip", "Frame of wrench.force/torque.", constraints="tip | base"),
    Spec("acceleration_source", "message", "Where q̈ comes from: message (JointState effort = q̈), differentiate, zero.",
         constraints="message | differentiate | zero"),
    Spec("differentiation.cutoff_frequency", 50.0, "Low-pass cut-off for differentiated q̈, Hz.", float_range=(0.01, 100000.0)),
    Spec("clamp_to_effort_limits", True, "Clamp effort_commands to the URDF <limit effort>; clamps are counted."),
    Spec("max_input_age", 0.0, "Drop inputs older than this by the node's clock, s (0: no limit).", float_range=(0.0, 86400.0)),
    Spec("terms_decimation", 1, "Publish ~/torques, the term topics and ~/mass_matrix for every n-th processed input "
         "(effort_commands goes out for every input).", int_range=(1, 100000)),
)

_RUNTIME_FIELDS = {
    "gravity": "gravity",
    "payload.mass": "payload_mass",
    "payload.com": "payload_com",
    "payload.inertia": "payload_inertia",
    "friction.viscous": "friction_viscous",
    "friction.coulomb": "friction_coulomb",
    "friction.smoothing": "friction_smoothing",
    "wrench.force": "wrench_force",
    "wrench.torque": "wrench_torque",
    "wrench.frame": "wrench_frame",
    "acceleration_source": "acceleration_source",
    "differentiation.cutoff_frequency": "cutoff_hz",
    "clamp_to_effort_limits": "clamp_to_effort_limits",
    "max_input_age": "max_input_age",
    "terms_decimation": "terms_decimation",
}
RUNTIME_NAMES = tuple(_RUNTIME_FIELDS)


def declare(node: Node, specs: tuple[Spec, ...]) -> dict[str, Any]:
    """Declare the parameters (overrides from --params-file / -p apply) and return their values; None = not set.

    rclpy's own checks (type, range) raise here with the parameter's name; the caller turns that into ConfigError.
    """
    values = {}
    for spec in specs:
        try:
            node.declare_parameter(spec.name, spec.default, spec.descriptor())
        except InvalidParameterTypeException as exc:
            hint = " (ROS 2 parameters are strictly typed: write 1.0, not 1)" if "'DOUBLE'" in str(exc) else ""
            raise ConfigError(f"parameter {spec.name}: {_reason(exc)}{hint}") from None
        except ParameterException as exc:
            raise ConfigError(f"parameter {spec.name}: {_reason(exc)}") from None
        try:
            values[spec.name] = node.get_parameter(spec.name).value
        except ParameterUninitializedException:
            values[spec.name] = None
    return values


def _reason(exc: Exception) -> str:
    """rclpy's exception text without its repetitions: the part after 'Reason: ', without the trailing ': name'."""
    text = " ".join(str(exc).split())
    text = text.split("Reason: ", 1)[-1]
    return text.rsplit(": ", 1)[0] if ": " in text else text


# ---------------------------------------------------------------------------------------------- start-up config
@dataclass(frozen=True)
class QosConfig:
    depth: int = 10
    reliability: str = "reliable"

    def profile(self) -> QoSProfile:
        """Keep-last, volatile, with this depth and reliability."""
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=self.depth,
            reliability=RELIABILITY[self.reliability],
            durability=DurabilityPolicy.VOLATILE,
        )


@dataclass(frozen=True)
class StartupConfig:
    robot_description: str
    model_file: str
    base_link: str | None
    tip_link: str | None
    joints: tuple[str, ...]
    publish_mass_matrix: bool
    input_qos: QosConfig
    output_qos: QosConfig
    executor: str
    diagnostics_period: float

    @property
    def model_from_topic(self) -> bool:
        return not self.robot_description and not self.model_file


def startup_config(values: dict[str, Any]) -> StartupConfig:
    """Check the start-up parameters' values; ConfigError names the parameter."""
    for key in ("qos.input.reliability", "qos.output.reliability"):
        _choice(key, values[key], tuple(RELIABILITY))
    _choice("executor", values["executor"], EXECUTORS)
    if values["robot_description"] and values["model_file"]:
        raise ConfigError("parameters robot_description and model_file are both set: set one of them")
    return StartupConfig(
        robot_description=values["robot_description"],
        model_file=values["model_file"],
        base_link=values["base_link"] or None,
        tip_link=values["tip_link"] or None,
        joints=tuple(values["joints"] or ()),
        publish_mass_matrix=bool(values["publish_mass_matrix"]),
        input_qos=QosConfig(values["qos.input.depth"], values["qos.input.reliability"]),
        output_qos=QosConfig(values["qos.output.depth"], values["qos.output.reliability"]),
        executor=values["executor"],
        diagnostics_period=float(values["diagnostics_period"]),
    )


def resolve_model_file(uri: str) -> Path:
    """package://<pkg>/<path> through the ament index, file:// and ~ expanded; a relative path stays relative to cwd.

    When the ament index does not know this package itself (an editable pip install puts no share/ directory in
    the prefix), package://robot_dynamics/config/... falls back to the Python package's config/ directory, which
    setup.py installs as share/robot_dynamics/config in a ROS install: the same files.
    """
    if uri.startswith("file://"):
        return Path(uri[len("file://"):]).expanduser()
    if not uri.startswith("package://"):
        return Path(uri).expanduser()
    package, _, relative = uri[len("package://"):].partition("/")
    if not package or not relative:
        raise ConfigError(f"model_file '{uri}': expected package://<package>/<path>")
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        return Path(get_package_share_directory(package)) / relative
    except (ImportError, PackageNotFoundError, KeyError, ValueError, OSError) as exc:
        # An unset AMENT_PREFIX_PATH is an OSError (EnvironmentError) in Jazzy's ament_index_python.
        if package == PACKAGE:
            return Path(__file__).resolve().parent.parent / relative
        prefixes = os.environ.get("AMENT_PREFIX_PATH", "")
        raise ConfigError(
            f"model_file '{uri}': package '{package}' is not in the ament index "
            f"(AMENT_PREFIX_PATH={prefixes or '<unset>'}; source the workspace, or add the prefix that has "
            f"share/{package}): {exc}"
        ) from None


def load_configured_model(config: StartupConfig, robot_description: str | None = None) -> RobotModel:
    """The model named by the start-up parameters, or by a robot_description received on the topic."""
    text = robot_description if robot_description is not None else config.robot_description
    where = "robot_description topic" if robot_description is not None else "robot_description parameter"
    try:
        if text:
            if not text.lstrip().startswith("<"):
                raise ConfigError(f"{where}: not URDF XML (starts with {text.lstrip()[:20]!r})")
            return load_model(text, base_link=config.base_link, tip_link=config.tip_link)
        path = resolve_model_file(config.model_file)
        is_urdf = path.suffix.lower() not in (".yaml", ".yml")
        return load_model(
            path,
            base_link=config.base_link if is_urdf else None,
            tip_link=config.tip_link if is_urdf else None,
        )
    except ConfigError:
        raise
    except ModelError as exc:
        if text:
            raise ConfigError(f"{where}: {exc.detail}") from None
        # The resolved path is worth showing when it is not what the parameter says (a package:// URI).
        resolved = f" ({exc.source})" if exc.source and config.model_file.startswith("package://") else ""
        raise ConfigError(f"model_file '{config.model_file}'{resolved}: {exc.detail}") from None


# ---------------------------------------------------------------------------------------------- runtime config
@dataclass(frozen=True)
class RuntimeConfig:
    """The runtime parameters' values, checked for shape and choice (not yet against a model)."""

    gravity: tuple[float, ...] | None = None  # None: the model file's own
    payload_mass: float = 0.0
    payload_com: tuple[float, ...] = (0.0, 0.0, 0.0)
    payload_inertia: tuple[float, ...] = (0.0,) * 6
    friction_viscous: tuple[float, ...] = (0.0,)
    friction_coulomb: tuple[float, ...] = (0.0,)
    friction_smoothing: float = 1e-3
    wrench_force: tuple[float, ...] = (0.0, 0.0, 0.0)
    wrench_torque: tuple[float, ...] = (0.0, 0.0, 0.0)
    wrench_frame: str = "tip"
    acceleration_source: str = "message"
    cutoff_hz: float = 50.0
    clamp_to_effort_limits: bool = True
    max_input_age: float = 0.0
    terms_decimation: int = 1  # the node's publishing only: the terms of every input are computed either way

    @classmethod
    def from_values(cls, values: dict[str, Any]) -> RuntimeConfig:
        """From {parameter name: value}; raises ConfigError naming the parameter."""
        kwargs = {}
        for name, attr in _RUNTIME_FIELDS.items():
            value = values.get(name)
            if isinstance(value, (list, tuple, np.ndarray)) or hasattr(value, "tolist"):
                value = tuple(float(v) for v in value)
            kwargs[attr] = value
        config = cls(**{k: v for k, v in kwargs.items() if v is not None or k == "gravity"})
        config.check()
        return config

    def with_changes(self, changes: dict[str, Any]) -> RuntimeConfig:
        """A copy with some parameters changed, checked."""
        current = self.values()
        current.update(changes)
        return RuntimeConfig.from_values(current)

    def values(self) -> dict[str, Any]:
        """{parameter name: value}."""
        return {name: getattr(self, attr) for name, attr in _RUNTIME_FIELDS.items()}

    def check(self) -> None:
        """What can be checked without a model: lengths, finiteness, choices."""
        if self.gravity is not None:
            _numbers("gravity", self.gravity, (3,))
        _numbers("payload.com", self.payload_com, (3,))
        _numbers("payload.inertia", self.payload_inertia, (6,))
        _numbers("friction.viscous", self.friction_viscous, None, nonnegative=True)
        _numbers("friction.coulomb", self.friction_coulomb, None, nonnegative=True)
        _numbers("wrench.force", self.wrench_force, (3,))
        _numbers("wrench.torque", self.wrench_torque, (3,))
        _choice("wrench.frame", self.wrench_frame, WRENCH_FRAMES)
        _choice("acceleration_source", self.acceleration_source, tuple(s.value for s in AccelerationSource))
        n = self.terms_decimation
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ConfigError(f"parameter terms_decimation must be an integer ≥ 1; got {n!r}")

    def settings(self) -> PipelineSettings:
        return PipelineSettings(
            acceleration_source=AccelerationSource(self.acceleration_source),
            cutoff_hz=self.cutoff_hz,
            clamp_to_effort_limits=self.clamp_to_effort_limits,
            max_input_age=self.max_input_age,
        )


def parameter_error(exc: Exception) -> ConfigError:
    """A ModelError/ValueError about a parameter's value as one line that starts with 'parameter <name>'."""
    text = str(exc)
    return ConfigError(text if text.startswith(("parameter ", "parameters ")) else f"parameter {text}")


def apply_to_model(model: RobotModel, config: RuntimeConfig) -> RobotModel:
    """The model with the config's gravity, payload, friction and wrench; ModelError (naming the parameter) if not."""
    n = model.dof
    if config.gravity is not None:
        model = model.with_gravity(config.gravity)
    if config.payload_mass > 0.0:
        model = model.with_payload(config.payload_mass, config.payload_com, config.payload_inertia)
    else:
        model = model.with_payload(0.0)  # no payload
    per_joint = {}
    for name, values in (("friction.viscous", config.friction_viscous), ("friction.coulomb", config.friction_coulomb)):
        if len(values) not in (1, n):
            raise ModelError(f"parameter {name} must have 1 value or {n} (one per joint, model order), got {len(values)}")
        per_joint[name] = values[0] if len(values) == 1 else list(values)
    model = model.with_friction(per_joint["friction.viscous"], per_joint["friction.coulomb"], config.friction_smoothing)
    return model.with_wrench(config.wrench_force, config.wrench_torque, config.wrench_frame)  # type: ignore[arg-type]


def _numbers(name: str, values: tuple[float, ...], shape: tuple[int, ...] | None, *, nonnegative: bool = False) -> None:
    v = np.asarray(values, dtype=float)
    if shape is not None and v.shape != shape:
        raise ConfigError(f"parameter {name} must be {shape[0]} numbers, got {len(v)}")
    if shape is None and v.size == 0:
        raise ConfigError(f"parameter {name} must have at least one number")
    if not np.isfinite(v).all():
        raise ConfigError(f"parameter {name} must be finite, got {list(values)}")
    if nonnegative and (v < 0).any():
        raise ConfigError(f"parameter {name} must be ≥ 0, got {list(values)}")


def _choice(name: str, value: Any, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ConfigError(f"parameter {name} must be one of {', '.join(choices)}; got {value!r}")


__all__ = [
    "ConfigError",
    "QosConfig",
    "RUNTIME_NAMES",
    "RUNTIME_SPECS",
    "RuntimeConfig",
    "STARTUP_SPECS",
    "StartupConfig",
    "apply_to_model",
    "declare",
    "load_configured_model",
    "parameter_error",
    "resolve_model_file",
    "startup_config",
]
