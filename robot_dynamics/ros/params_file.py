"""ROS 2 params files as `robot-dynamics process` reads them for the node it stands in for: the sections rcl would
apply, flattened to dotted names, each value checked as rcl would check it (one line naming the file otherwise)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from robot_dynamics.errors import ModelError
from robot_dynamics.ros.declaration import ConfigError
from robot_dynamics.ros.parameters import BY_NAME, DEFAULT_DEPTH, QOS_PREFIX


def read_params_file(path: Path, node: str) -> dict[str, Any]:
    """The parameters a ROS 2 params file gives the node `node` (fully qualified), nested keys joined with '.'.

    Sections apply as rcl applies them, later ones winning: /**, /**/<name>, <name>, the fully qualified name.
    Refused with one ConfigError naming the file, as the node refuses the same file: anything that is not YAML
    (sources.yaml_file), a value that is not a value or a list of values, a declared parameter's value that does
    not fit its declaration (type, range, finiteness), and a qos_overrides depth or reliability that rclpy would
    not take. Names the node does not declare are returned as they are (`unknown` finds them).
    """
    from robot_dynamics.sources.checks import shown
    from robot_dynamics.sources.yaml_file import load_yaml

    try:
        data = load_yaml(path)
    except ModelError as exc:
        raise ConfigError(f"cannot read the parameters file {path}: {exc.detail}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path} is not a ROS 2 parameters file (no '<node>: ros__parameters:' section)")
    name = node.rsplit("/", 1)[-1]
    sections = ("/**", f"/**/{name}", name, node.lstrip("/"), node)
    values: dict[str, Any] = {}
    found = False
    for key in dict.fromkeys(sections):
        section = data.get(key)
        if isinstance(section, dict) and isinstance(section.get("ros__parameters"), dict):
            values.update(_flatten(section["ros__parameters"], path))
            found = True
    if not found:
        listing = shown(", ".join(map(str, data)))
        raise ConfigError(f"{path} has no parameters for node {node} (sections: {listing.strip(chr(39))})")
    for key, value in values.items():
        problem = _params_file_problem(key, value)
        if problem:
            raise ConfigError(f"{path}: parameter {key}: {_cut(problem)}")
        if key in BY_NAME:
            try:
                BY_NAME[key].check(value)
            except ConfigError as exc:
                raise ConfigError(f"{path}: {_cut(str(exc))}") from None
    return values


_SCALARS = (bool, int, float, str)
_RELIABILITIES = ("reliable", "best_effort", "system_default", "best_available")
_MAX_PROBLEM = 300  # characters of a problem quoted after the file's name


def _params_file_problem(key: str, value: Any) -> str | None:
    """What is wrong with one value of a params file, in words (None: nothing that rcl would refuse)."""
    from robot_dynamics.sources.checks import shown

    if isinstance(value, list):
        if not all(isinstance(x, _SCALARS) for x in value):
            return f"a list of values must hold numbers, strings or booleans only, got {shown(value)}"
    elif value is not None and not isinstance(value, _SCALARS):
        return f"must be a number, a string, a boolean or a list of them, got {type(value).__name__} {shown(value)}"
    numbers = value if isinstance(value, list) else [value]
    if any(isinstance(x, float) and not math.isfinite(x) for x in numbers):
        return f"must be finite, got {shown(value)}"
    if key.startswith(QOS_PREFIX) and key.endswith(".depth"):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            return f"a QoS depth must be an integer ≥ 0, got {shown(value)}"
    if key.startswith(QOS_PREFIX) and key.endswith(".reliability") and value not in _RELIABILITIES:
        return f"a QoS reliability must be one of {', '.join(_RELIABILITIES)}, got {shown(value)}"
    return None


def _cut(text: str) -> str:
    text = " ".join(text.split())
    return text if len(text) <= _MAX_PROBLEM else f"{text[: _MAX_PROBLEM - 30]} … {text[-20:]}"


_MAX_DEPTH = 64  # nesting of a params file's keys (a.b.c...): rcl's own files use a few levels
_MAX_VALUES = 100_000  # values in one section: an alias tree (a billion laughs) must not be expanded


def _flatten(tree: dict[Any, Any], path: Path) -> dict[str, Any]:
    """Nested keys joined with '.', depth first in file order: a loop with limits, because YAML aliases can make a
    mapping contain itself or expand to billions of entries."""
    out: dict[str, Any] = {}
    stack: list[tuple[str, Any]] = [("", iter(tree.items()))]
    while stack:
        prefix, items = stack[-1]
        for key, value in items:
            name = f"{prefix}{key}"
            if isinstance(value, dict):
                if len(stack) >= _MAX_DEPTH:
                    raise ConfigError(f"{path}: parameter names nested more than {_MAX_DEPTH} levels deep")
                stack.append((f"{name}.", iter(value.items())))
                break
            out[name] = value
            if len(out) > _MAX_VALUES:
                raise ConfigError(f"{path}: more than {_MAX_VALUES} parameters in one section")
        else:
            stack.pop()
    return out


def offered_qos(values: Mapping[str, Any], topic: str) -> tuple[int, str]:
    """(depth, reliability) of the node's publisher on `topic` (resolved): its qos_overrides, else the default."""
    key = f"{QOS_PREFIX}{topic}.publisher."
    return int(values.get(key + "depth", DEFAULT_DEPTH)), str(values.get(key + "reliability", "reliable"))
