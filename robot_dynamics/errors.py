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


def one_line(problem: BaseException | str, *, limit: int | None = None, last: bool = False) -> str:
    """A problem's text as one line of an error message: its whitespace collapsed, an exception without text named
    by its type, cut to `limit` characters; with `last`, only its last line with text (a compiler's output ends
    with its error)."""
    text = str(problem)
    if last:
        lines = [line for line in text.splitlines() if line.strip()]
        text = lines[-1] if lines else text
    words = " ".join(text.split())
    if not words and isinstance(problem, BaseException):
        words = type(problem).__name__
    return words if limit is None or len(words) <= limit else words[: limit - 1] + "…"
