"""What every model source shares: bounded quoting of what a file says, and the checks a loaded model must pass.

A file may hold anything — a 70 000-character name, a list that contains itself, a billion-laughs alias tree — so
an error quotes it with `shown` (bounded length and depth), never with a plain repr. A model that loads must be
usable: `usable` computes τ at q = 0 and at a random state and refuses the model unless every term is finite
(finite numbers can still overflow once multiplied: a mass of 1e300 at 1e10 m). `numbers_checked` keeps numpy's
overflow warnings off stderr while a model is built (the results are checked instead) and turns its arithmetic
errors into the model's one-line ModelError.
"""

from __future__ import annotations

import reprlib
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

import numpy as np

from robot_dynamics.errors import ModelError

if TYPE_CHECKING:
    from robot_dynamics.model import RobotModel

_REPR = reprlib.Repr()
_REPR.maxlevel = 3
_REPR.maxstring = 80
_REPR.maxother = 80
_REPR.maxlist = _REPR.maxtuple = _REPR.maxset = _REPR.maxdict = 6
MAX_NAME = 80  # characters of a name quoted in an error


def shown(value: object) -> str:
    """`value` as an error quotes it: a repr cut to a sane length and depth (reprlib: '...' marks the cuts)."""
    return _REPR.repr(value)


def short_name(name: str) -> str:
    """A name as an error or a warning quotes it: long names keep their start and end around an ellipsis."""
    if len(name) <= MAX_NAME:
        return name
    return f"{name[: MAX_NAME - 20]}…{name[-12:]} ({len(name)} characters)"


MAX_MESSAGE = 400  # characters of an error's text after the file name: one readable line


def sourced(exc: ModelError, source: str) -> ModelError:
    """`exc` as an error that names `source` once (some core messages start with it already), cut to one line."""
    text = exc.detail if exc.source is not None else str(exc)
    if exc.source is None and text.startswith(f"{source}: "):
        text = text[len(source) + 2 :]
    text = " ".join(text.split())
    if len(text) > MAX_MESSAGE:
        text = f"{text[: MAX_MESSAGE - 40]} … {text[-30:]}"
    return ModelError(text, source=exc.source or source)


@contextmanager
def numbers_checked(source: str) -> Iterator[None]:
    """numpy's floating-point warnings off (results are checked for finiteness instead); its errors as ModelError."""
    with np.errstate(all="ignore"):
        try:
            yield
        except (ArithmeticError, np.linalg.LinAlgError) as exc:
            raise ModelError(f"its numbers cannot be computed with ({exc})", source=source) from None


TERMS = ("inertia", "coriolis", "gravity", "friction", "external")


def usable(model: RobotModel) -> RobotModel:
    """The model, after checking that every term of τ is finite at q = q̇ = q̈ = 0 and at a random state."""
    n = model.dof
    rng = np.random.default_rng(0)
    zero = np.zeros(n)
    states = {"q = q̇ = q̈ = 0": (zero, zero, zero), "a random state": tuple(rng.uniform(-1.0, 1.0, (3, n)))}
    with numbers_checked(model.source):
        for what, state in states.items():
            terms = model.inverse_dynamics(*state)
            for term in TERMS:
                bad = np.flatnonzero(~np.isfinite(getattr(terms, term)))
                if len(bad):
                    joint = short_name(model.joint_names[bad[0]])
                    raise ModelError(
                        f"the {term} term of τ is not finite at {what} (joint '{joint}'): the model's masses, "
                        "lengths or inertias are too large to compute with",
                        source=model.source,
                    )
    return model


__all__ = ["MAX_NAME", "numbers_checked", "short_name", "shown", "sourced", "usable"]
