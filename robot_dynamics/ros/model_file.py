"""Where the node's model comes from: a model_file (a path or package:// URI), the robot_description parameter, or
a robot_description received on the topic — loaded as `robot_dynamics.load_model` loads it, errors in one line."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

from robot_dynamics.errors import ModelError, ModelWarning
from robot_dynamics.model import RobotModel
from robot_dynamics.ros.config import Config
from robot_dynamics.ros.declaration import ConfigError
from robot_dynamics.sources import load_model
from robot_dynamics.sources.checks import short_name

PACKAGE = "robot_dynamics"


def resolve_model_file(uri: str) -> Path:
    """package://<pkg>/<path> through the ament index, file:// and ~ expanded; a relative path stays relative to cwd.

    When the ament index does not know this package itself (an editable pip install puts no share/ directory in
    the prefix), package://robot_dynamics/config/... falls back to the Python package's config/ directory, which
    setup.py installs as share/robot_dynamics/config in a ROS install: the same files.
    """
    if uri.startswith("file://"):
        return Path(uri[len("file://") :]).expanduser()
    if not uri.startswith("package://"):
        return Path(uri).expanduser()
    package, _, relative = uri[len("package://") :].partition("/")
    if not package or not relative:
        raise ConfigError(f"model_file '{short_name(uri)}': expected package://<package>/<path>")
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        return Path(get_package_share_directory(package)) / relative
    except (ImportError, PackageNotFoundError, KeyError, ValueError, OSError) as exc:
        # An unset AMENT_PREFIX_PATH is an OSError (EnvironmentError) in Jazzy's ament_index_python.
        if package == PACKAGE:
            return Path(__file__).resolve().parent.parent / relative
        prefixes = os.environ.get("AMENT_PREFIX_PATH", "")
        raise ConfigError(
            f"model_file '{short_name(uri)}': package '{short_name(package)}' is not in the ament index "
            f"(AMENT_PREFIX_PATH={prefixes or '<unset>'}; source the workspace, or add the prefix that has "
            f"share/{package}): {exc}"
        ) from None


def load_configured_model(config: Config, robot_description: str | None = None) -> RobotModel:
    """The model named by the start-up parameters, or by a robot_description received on the topic, with the
    drive_file's drives. Its `warnings` are the caller's to report (the node logs them, `process` prints them)."""
    text = robot_description if robot_description is not None else config.robot_description
    where = "robot_description topic" if robot_description is not None else "robot_description parameter"
    strict = config.strict_inertia
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ModelWarning)  # reported by the caller, once, in its own way
            if text:
                if not text.lstrip().startswith("<"):
                    raise ConfigError(f"{where}: not URDF XML (starts with {text.lstrip()[:20]!r})")
                model = load_model(
                    text, base_link=config.base_link or None, tip_link=config.tip_link or None, strict_inertia=strict
                )
            else:
                path = resolve_model_file(config.model_file)
                is_urdf = path.suffix.lower() not in (".yaml", ".yml")
                model = load_model(
                    path,
                    base_link=(config.base_link or None) if is_urdf else None,
                    tip_link=(config.tip_link or None) if is_urdf else None,
                    strict_inertia=strict,
                )
    except ConfigError:
        raise
    except ModelError as exc:
        if text:
            raise ConfigError(f"{where}: {exc.detail}") from None
        # The resolved path is worth showing when it is not what the parameter says (a package:// URI).
        resolved = f" ({exc.source})" if exc.source and config.model_file.startswith("package://") else ""
        raise ConfigError(f"model_file '{short_name(config.model_file)}'{resolved}: {exc.detail}") from None
    if not config.drive_file:
        return model
    from robot_dynamics.sources.drives import read_drive_file

    try:
        return read_drive_file(resolve_model_file(config.drive_file), model)
    except ConfigError:
        raise
    except ModelError as exc:
        raise ConfigError(f"drive_file '{short_name(config.drive_file)}': {exc.detail}") from None
