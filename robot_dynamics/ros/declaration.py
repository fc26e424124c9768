"""One parameter's declaration — name, type, default, range or choices, description — and the check of a value
against it; `ConfigError`, the one-line refusal of a parameter or a model at start-up.

The table of the node's parameters is `ros.parameters.DECLARATIONS`; no numpy until a value is checked, so the
declarations (and the node's --help) load at once.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from robot_dynamics.errors import ModelError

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
class Flag:
    """The command-line flag that sets a parameter in the tools standing in for the node offline (`process`, and
    `annotate` when `trajectories`: the parameter matters for trajectory points, whose q̈ is given)."""

    option: str  # e.g. "--acceleration-source"
    help: str
    metavar: str | None = None
    switch: Any = None  # a flag without an argument: the value it sets
    trajectories: bool = True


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
    flag: Flag | None = None  # its flag in `process` (and `annotate`), if it has one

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
