"""The errors of robot_dynamics, in one place.

Every problem a user can fix (a bad file, a bad value, a bad state) is a `ModelError` or a subclass, with a
message that names what and where. Nothing else is raised on purpose.
"""

from __future__ import annotations


class ModelError(ValueError):
    """A robot model, or a value given to one, is not usable; the message says what and where."""

    def __init__(self, message: str, *, source: str | None = None) -> None:
        self.source = source
        self.detail = message  # without the source, for a caller that names the source its own way
        super().__init__(f"{source}: {message}" if source else message)


class StateError(ModelError):
    """A joint state (q, q̇, q̈) does not fit the model: wrong shape, or not finite."""


class ModelWarning(UserWarning):
    """A model loads, but something in it is suspect (e.g. an inertia that is not physically valid); the message
    says what and where. `RobotModel.warnings` keeps the texts; the loaders issue each once."""
