"""Checked parameter values: `configure(values)` checks a complete set against `ros.parameters.DECLARATIONS` and
returns a `Config`, read by path (`config.friction.viscous`, `config.differentiation.cutoff_frequency`), which
makes the pipeline's settings and applies gravity, payload, friction, drives and wrench to a model.

The node calls `declare` (its rclpy declarations) and `configure` at start-up and for every parameter change;
`process` calls `configure` for the params file and its flags, and `ignored_offline` for what it cannot apply.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from robot_dynamics.errors import ModelError
from robot_dynamics.feedforward.choices import TERMS, AccelerationSource
from robot_dynamics.feedforward.settings import PipelineSettings
from robot_dynamics.ros.declaration import ConfigError
from robot_dynamics.ros.parameters import DECLARATIONS

if TYPE_CHECKING:  # imported where used: the configuration (and the node's --help) loads without numpy or numba
    from robot_dynamics.model import RobotModel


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


def ignored_offline(config: Config) -> list[str]:
    """A note for each parameter set away from its default that `process` cannot apply, and why."""
    return [
        f"{d.name} is ignored offline: {d.offline}"
        for d in DECLARATIONS
        if d.offline and config.values[d.name] != d.default
    ]
