"""robot_dynamics: feedforward joint torques from the Lagrange–Euler model, term by term.

    >>> import robot_dynamics
    >>> arm = robot_dynamics.load_model("config/two_link_arm.yaml")
    >>> terms = arm.inverse_dynamics(q, qd, qdd)      # terms.inertia, .coriolis, .gravity, ..., .total

The names below are imported when first used, so that `import robot_dynamics.<module>` — the command line's
`--help` above all — does not pay for numba's start-up.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_WHERE = {
    "ModelError": "robot_dynamics.errors",
    "ModelWarning": "robot_dynamics.errors",
    "StateError": "robot_dynamics.errors",
    "Branch": "robot_dynamics.model",
    "Drives": "robot_dynamics.model",
    "Mimic": "robot_dynamics.model",
    "Friction": "robot_dynamics.model",
    "Joint": "robot_dynamics.model",
    "RigidBody": "robot_dynamics.model",
    "RobotModel": "robot_dynamics.model",
    "Terms": "robot_dynamics.terms",
    "Wrench": "robot_dynamics.model",
    "default_model_path": "robot_dynamics.sources",
    "load_model": "robot_dynamics.sources",
}

__all__ = sorted(_WHERE)

if TYPE_CHECKING:
    # `import X as X`: re-exports for type checkers; at run time __getattr__ imports them on first use
    from robot_dynamics.errors import ModelError as ModelError
    from robot_dynamics.errors import ModelWarning as ModelWarning
    from robot_dynamics.errors import StateError as StateError
    from robot_dynamics.model import Branch as Branch
    from robot_dynamics.model import Drives as Drives
    from robot_dynamics.model import Friction as Friction
    from robot_dynamics.model import Joint as Joint
    from robot_dynamics.model import Mimic as Mimic
    from robot_dynamics.model import RigidBody as RigidBody
    from robot_dynamics.model import RobotModel as RobotModel
    from robot_dynamics.model import Wrench as Wrench
    from robot_dynamics.sources import default_model_path as default_model_path
    from robot_dynamics.sources import load_model as load_model
    from robot_dynamics.terms import Terms as Terms


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'robot_dynamics' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # the next lookup is a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_WHERE])
