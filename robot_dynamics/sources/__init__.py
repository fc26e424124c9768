"""Where models come from: URDF (files or XML strings) and DH tables (YAML). `load_model` picks the reader."""

from __future__ import annotations

import warnings
from pathlib import Path

from numpy.typing import ArrayLike

from robot_dynamics.errors import ModelError, ModelWarning
from robot_dynamics.model import RobotModel
from robot_dynamics.sources.checks import short_name, usable

_CONFIG = Path(__file__).resolve().parent.parent / "config"  # package data; the top-level config/ links here


def default_model_path() -> Path:
    """The built-in default model: the lecture's two-link arm."""
    return _CONFIG / "two_link_arm.yaml"


def load_model(
    source: str | Path,
    *,
    base_link: str | None = None,
    tip_link: str | None = None,
    gravity: ArrayLike | None = None,
    strict_inertia: bool = False,
    drives: str | Path | None = None,
) -> RobotModel:
    """Load a model from a URDF file path, a URDF XML string, or a DH file (.yaml/.yml).

    `base_link`/`tip_link` choose a URDF chain (defaults: the root, and the single leaf if there is one);
    `gravity` (m/s², base frame) overrides the file's (URDF default (0, 0, −9.81)). A malformed file, or one whose
    model cannot give a finite τ, is a ModelError with one line naming the file, the field and the problem. A
    physically invalid inertia loads with a ModelWarning naming the link, or is refused with `strict_inertia`.
    `drives`: a drive file (sources/drives.py) whose joints' drives replace the model file's.
    """
    text = str(source)
    if text.lstrip("\ufeff \t\r\n").startswith("<"):
        from robot_dynamics.sources import urdf

        model = urdf.load_urdf_string(
            text, base_link=base_link, tip_link=tip_link, source="<robot_description>", strict_inertia=strict_inertia
        )
    else:
        path = Path(text)
        try:
            found = path.is_file()
        except OSError as exc:  # a name too long for the file system
            raise ModelError(f"cannot open the model file {short_name(text)}: {exc.strerror or exc}") from None
        if not found:
            raise ModelError(f"no such file: {short_name(text)}")
        if path.suffix.lower() in (".yaml", ".yml"):
            if base_link is not None or tip_link is not None:
                message = "base_link/tip_link apply to URDF models only; a DH file is one chain"
                raise ModelError(message, source=str(path))
            from robot_dynamics.sources import dh

            model = dh.load_dh(path, strict_inertia=strict_inertia)
        else:
            from robot_dynamics.sources import urdf

            model = urdf.load_urdf_file(path, base_link=base_link, tip_link=tip_link, strict_inertia=strict_inertia)
    for text in model.warnings:
        warnings.warn(text, ModelWarning, stacklevel=2)
    if gravity is not None:
        model = usable(model.with_gravity(gravity))  # a gravity of 1e308 could make τ overflow
    if drives is not None:
        from robot_dynamics.sources.drives import read_drive_file

        model = usable(read_drive_file(drives, model))
    return model
