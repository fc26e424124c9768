"""Drive files: each joint's motor and gearbox in a small YAML beside a URDF (which has no field for them).

    # robot_dynamics drive file
    drives:
      joint1:                      # a joint of the model (an independent one: not a mimic joint)
        gear_ratio: -62.6111       # motor turns per joint turn; the sign is the motor's direction (default 1)
        rotor_inertia: 2.0e-4      # kg·m², the rotor (motor side); reflected as gear_ratio² · rotor_inertia
        armature: 0.0              # kg·m² (kg for a prismatic joint) on the joint side, added to the above
        viscous: 1.48e-3           # N·m·s/rad, motor side; reflected as gear_ratio² · viscous
        coulomb: [0.395, 0.435]    # N·m, motor side, moving in + and in −: magnitudes; one number for both
      joint2: {gear_ratio: 107.815, rotor_inertia: 2.0e-4}

Every field is optional; a joint that is not listed keeps the drive its model file gives it (none for a URDF).
The same fields make a joint's `drive:` in a DH file (there any number may be an expression of the parameters).
Coulomb friction is smoothed like the joint friction: tanh(q̇ / friction smoothing).
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from robot_dynamics.drives import Drives, checked_drives
from robot_dynamics.errors import ModelError
from robot_dynamics.model import RobotModel
from robot_dynamics.sources.yaml_file import load_yaml

FIELDS = ("gear_ratio", "rotor_inertia", "armature", "viscous", "coulomb")
_TOP = ("drives",)


def plain_number(value: Any, where: str) -> float:
    """A number as written in YAML: an int, a float, or a string YAML 1.1 left unread ("2e-4")."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ModelError(f"{where} must be a number, got {value!r}")
    try:
        x = float(value)
    except ValueError:
        raise ModelError(f"{where} must be a number, got {value!r}") from None
    if not np.isfinite(x):
        raise ModelError(f"{where} must be finite, got {value!r}")
    return x


def parse_drive(data: Any, where: str, number: Callable[[Any, str], float] = plain_number) -> dict[str, float]:
    """One joint's drive mapping → the Drives fields it sets (gear_ratio, armature, rotor_inertia, viscous,
    coulomb_positive, coulomb_negative); `number` reads each value (a DH file evaluates expressions)."""
    if not isinstance(data, Mapping):
        raise ModelError(f"{where} must be a mapping of {', '.join(FIELDS)}, got {type(data).__name__}")
    unknown = sorted(set(map(str, data)) - set(FIELDS))
    if unknown:
        raise ModelError(f"{where}: unknown field {unknown[0]!r} (allowed: {', '.join(FIELDS)})")
    out = {key: number(data[key], f"{where}.{key}") for key in FIELDS[:4] if key in data}
    if "coulomb" in data:
        value = data["coulomb"]
        if isinstance(value, list):
            if len(value) != 2:
                raise ModelError(f"{where}.coulomb must be one number or two [moving +, moving −], got {len(value)}")
            out["coulomb_positive"], out["coulomb_negative"] = (number(v, f"{where}.coulomb") for v in value)
        else:
            out["coulomb_positive"] = out["coulomb_negative"] = number(value, f"{where}.coulomb")
    return out


def with_joint_drives(model: RobotModel, given: Mapping[str, Mapping[str, float]], source: str) -> RobotModel:
    """The model with these joints' drive fields replaced (joint name → fields), each checked."""
    fields = {key: np.array(getattr(model.drives, key), dtype=float) for key in Drives.FIELDS}
    names = model.joint_names
    for joint, values in given.items():
        if joint not in names:
            if joint in model.mimic_joints:
                raise ModelError(
                    f"drives.{joint}: it is a mimic joint: give the drive of the joint it follows", source=source
                )
            close = difflib.get_close_matches(joint, names, n=3, cutoff=0.5)
            joints = ", ".join(names)
            hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else f" (joints: {joints})"
            raise ModelError(f"drives.{joint}: the model has no joint '{joint}'{hint}", source=source)
        k = names.index(joint)
        for key, value in values.items():
            fields[key][k] = value
    try:
        drives = checked_drives(model.dof, *(fields[key] for key in Drives.FIELDS), joint_names=names)
    except ModelError as exc:
        raise ModelError(str(exc), source=source) from None
    return model.with_drives(drives)


def read_drive_file(path: str | Path, model: RobotModel) -> RobotModel:
    """The model with the drives a drive file gives (joints it does not list keep theirs)."""
    source = str(path)
    data = load_yaml(path, "drive file")
    if not isinstance(data, dict) or set(map(str, data)) != set(_TOP) or not isinstance(data["drives"], dict):
        raise ModelError(
            "a drive file is one mapping 'drives:' of joint name → its drive (see the README)", source=source
        )
    try:
        given = {str(joint): parse_drive(spec, f"drives.{joint}") for joint, spec in data["drives"].items()}
    except ModelError as exc:
        raise ModelError(str(exc), source=source) from None
    return with_joint_drives(model, given, source)


__all__ = ["FIELDS", "parse_drive", "plain_number", "read_drive_file", "with_joint_drives"]
