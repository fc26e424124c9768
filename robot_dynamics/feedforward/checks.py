"""What makes an input usable: names matched to the model's joints, array lengths, finite numbers, age.

A message that fails a check is *rejected*: it gets a `Rejection` (the reason, counted in /diagnostics and by
`process`, and a one-line detail for the warning), and nothing is computed or published for it.
Checks that depend only on a message's layout — its names and array lengths — are made once per layout
(`JointMatcher.layout`), so a stream or a bag of one layout pays for them once.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
from numpy.typing import NDArray

Vector = NDArray[np.float64]
Index = NDArray[np.intp]

NS = 1_000_000_000
MAX_NAME = 40  # characters of a name quoted in a warning or an error
MAX_NAMES = 8  # names quoted before "… (n in all)": a warning line stays well under 500 characters


class Reason(str, Enum):
    """Why an input was rejected. The values are the keys counted in /diagnostics and in `process`'s report."""

    EMPTY = "empty"
    WRONG_LENGTH = "wrong_length"
    NON_FINITE = "non_finite"
    MISSING_JOINT = "missing_joint"
    DUPLICATE_NAME = "duplicate_name"
    STAMP_BACKWARDS = "stamp_backwards"
    TOO_OLD = "too_old"
    NON_FINITE_RESULT = "non_finite_result"
    UNDECODABLE = "undecodable"  # bytes that are not a JointState (a raw publisher's, or a bag's)
    LATE = "late"  # reached the node later than max_input_delay behind the quickest inputs (an overload's backlog)
    INTERNAL_ERROR = "internal_error"


# Verdicts that depend on the names and array lengths only, never on the numbers.
LAYOUT_REASONS = frozenset({Reason.EMPTY, Reason.WRONG_LENGTH, Reason.MISSING_JOINT, Reason.DUPLICATE_NAME})


@dataclass(frozen=True)
class Rejection:
    """A rejected input: the reason (for counting) and a detail for the warning."""

    reason: Reason
    detail: str

    def __str__(self) -> str:
        return f"{self.reason.value}: {self.detail}"


@dataclass
class Tally:
    """Rejections counted by reason, with the first detail seen for each: what `process` reports at the end."""

    counts: Counter[str] = field(default_factory=Counter)
    examples: dict[str, str] = field(default_factory=dict)

    def add(self, rejection: Rejection, count: int = 1) -> None:
        self.counts[rejection.reason.value] += count
        self.examples.setdefault(rejection.reason.value, rejection.detail)

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def summary(self) -> str:
        """'missing_joint 3 (model joint(s) … not in the message …); non_finite 1 (…)'."""
        return "; ".join(f"{reason} {n} ({self.examples[reason]})" for reason, n in self.counts.most_common())


def quoted(names: Sequence[str], limit: int = MAX_NAMES) -> str:
    """'a', 'b', … for a message: each name cut to MAX_NAME characters, at most `limit` names."""
    shown = ", ".join(f"'{shortened(n)}'" for n in list(names)[:limit])
    return shown + (f", … ({len(names)} in all)" if len(names) > limit else "")


def shortened(text: str, limit: int = MAX_NAME) -> str:
    """`text` cut to `limit` characters, with the length it had: no warning line grows with its input."""
    return text if len(text) <= limit else f"{text[:limit]}…({len(text)} characters)"


def undecodable(size: int, why: str) -> Rejection:
    return Rejection(Reason.UNDECODABLE, f"{size} bytes that are not a sensor_msgs/JointState in CDR ({why})")


# ---------------------------------------------------------------------------------------------- names and lengths
@dataclass(frozen=True)
class Layout:
    """What the layout checks found for one name list and array lengths: the model's joints' indices, or why not."""

    index: Index | None
    rejection: Rejection | None


class JointMatcher:
    """Finds the model's joints in a message's names; the verdict for a layout is cached.

    Publishers send the same names in every message, so the lookup (and its checks for duplicates and missing
    joints) runs once per distinct layout, not once per message.
    """

    _CACHE_SIZE = 16

    def __init__(self, model_joints: Sequence[str]) -> None:
        self.model_joints = tuple(model_joints)
        self._cache: dict[tuple, Layout] = {}

    def layout(self, names: Sequence[str], lengths: tuple[int, int, int], reads_effort: bool) -> Layout:
        """The verdict for names with (position, velocity, effort) lengths; effort counts only when it holds q̈."""
        key = (tuple(names), lengths, reads_effort)
        found = self._cache.get(key)
        if found is None:
            found = self._check(key[0], lengths, reads_effort)
            if len(self._cache) >= self._CACHE_SIZE:
                self._cache.clear()
            self._cache[key] = found
        return found

    def _check(self, names: tuple[str, ...], lengths: tuple[int, int, int], reads_effort: bool) -> Layout:
        n = len(names)
        if n == 0:
            extra = "" if lengths[0] == 0 else f" but {lengths[0]} positions"
            return Layout(None, Rejection(Reason.EMPTY, "no joint names" + extra))
        fields = ("position", "velocity", "effort") if reads_effort else ("position", "velocity")
        for field_name, length in zip(fields, lengths):
            if length != n:
                hint = (
                    (
                        " (acceleration_source 'message' reads q̈ from effort; use 'differentiate' or 'zero' for"
                        " measured states)"
                    )
                    if field_name == "effort"
                    else ""
                )
                return Layout(
                    None, Rejection(Reason.WRONG_LENGTH, f"{field_name} has {length} values for {n} names{hint}")
                )
        where: dict[str, int] = {}
        duplicates = set()
        for i, name in enumerate(names):
            if name in where:
                duplicates.add(name)
            where[name] = i
        if duplicates:
            detail = f"joint name(s) {quoted(sorted(duplicates))} appear more than once"
            return Layout(None, Rejection(Reason.DUPLICATE_NAME, detail))
        missing = [j for j in self.model_joints if j not in where]
        if missing:
            detail = f"model joint(s) {quoted(missing)} not in the message (it has {quoted(names, limit=4)})"
            return Layout(None, Rejection(Reason.MISSING_JOINT, detail))
        return Layout(np.array([where[j] for j in self.model_joints], dtype=np.intp), None)


def output_order(model_joints: Sequence[str], joints: Sequence[str]) -> Index:
    """Index of each output joint in the model's order; `joints` must name every model joint exactly once.

    Raises ValueError with the unknown, missing or repeated names.
    """
    if not joints:
        return np.arange(len(model_joints), dtype=np.intp)
    known = {name: k for k, name in enumerate(model_joints)}
    unknown = [j for j in joints if j not in known]
    missing = [j for j in model_joints if j not in joints]
    repeated = sorted({j for j in joints if list(joints).count(j) > 1})
    problems = []
    if unknown:
        problems.append(f"unknown joint(s) {quoted(unknown)}")
    if missing:
        problems.append(f"missing model joint(s) {quoted(missing)}")
    if repeated:
        problems.append(f"repeated joint(s) {quoted(repeated)}")
    if problems:
        raise ValueError(f"joints must list every model joint once ({quoted(model_joints)}): {'; '.join(problems)}")
    return np.array([known[j] for j in joints], dtype=np.intp)


# ---------------------------------------------------------------------------------------------- numbers
def non_finite(
    model_joints: Sequence[str],
    q: Vector,
    qd: Vector,
    qdd: Vector | None,
    labels: tuple[str, str, str] = ("position", "velocity", "effort (q̈)"),
) -> Rejection | None:
    """A Rejection naming the joints whose q, q̇ or q̈ (the model's joints only) is NaN or Inf; None if all finite.
    `labels` name the three fields as the input calls them."""
    # One sum is finite only if every value is (NaN and Inf propagate): the common case costs one check, not three.
    # A finite sum of huge values can still overflow, so a non-finite sum only means "look closer".
    total = q.sum() + qd.sum() + (qdd.sum() if qdd is not None else 0.0)
    if math.isfinite(total):
        return None
    for field_name, values in zip(labels, (q, qd, qdd)):
        if values is not None and not np.isfinite(values).all():
            bad = [model_joints[k] for k in np.flatnonzero(~np.isfinite(values))]
            return Rejection(Reason.NON_FINITE, f"{field_name} of {quoted(bad)} is NaN or Inf")
    return None


def finite_rows(*arrays: NDArray[np.float64]) -> NDArray[np.bool_]:
    """For (N, n) arrays: which rows are finite in all of them (the batch form of `non_finite`'s screen)."""
    from robot_dynamics.rowwise import and_finite_rows  # here: importing this module needs no numba

    finite = np.ones(arrays[0].shape[0], dtype=bool)
    for a in arrays:
        and_finite_rows(np.ascontiguousarray(a, dtype=np.float64), finite)
    return finite


def too_old(stamp_ns: int, now_ns: int, max_age: float) -> Rejection | None:
    """A message older than max_age seconds (0 = no limit) by the node's clock (sim time when use_sim_time)."""
    if max_age <= 0.0:
        return None
    age = (now_ns - stamp_ns) / NS
    if age > max_age:
        return Rejection(Reason.TOO_OLD, f"stamp is {age:.3f} s old, more than max_input_age = {max_age:g} s")
    return None


class Lateness:
    """How much later than usual an input reaches the node: (now − stamp) less the smallest (now − stamp) of the
    last second or two, on the node's clock.

    No clock needs to agree with the stamps: a bag replayed with its old stamps, a publisher with an offset clock,
    sim time all give a steady (now − stamp), and only what comes on top of it — an input that waited in a backlog
    after an overload or a stall — counts. After a jump of the stamps the reference follows within WINDOW_NS.
    """

    WINDOW_NS = 1_000_000_000  # the smallest delay is kept over two such windows

    def __init__(self) -> None:
        self._best = [math.inf, math.inf]  # the smallest (now − stamp) of the previous window and of this one
        self._window_end = -math.inf

    def of(self, stamp_ns: int, now_ns: int) -> float:
        """The input's lateness in seconds (0 for the quickest input of the window)."""
        delay = now_ns - stamp_ns
        if now_ns >= self._window_end:
            self._best = [self._best[1], math.inf]
            self._window_end = now_ns + self.WINDOW_NS
        if delay < self._best[1]:
            self._best[1] = delay
        return (delay - min(self._best)) / NS


def late(lateness: float, max_delay: float) -> Rejection | None:
    """An input that reached the node more than max_delay seconds later than the quickest (0 = no limit)."""
    if max_delay <= 0.0 or lateness <= max_delay:
        return None
    return Rejection(
        Reason.LATE,
        f"reached the node {lateness * 1e3:.1f} ms later than the quickest inputs, more "
        f"than max_input_delay = {max_delay * 1e3:g} ms (a backlog after an overload)",
    )


NON_FINITE_RESULT = Rejection(Reason.NON_FINITE_RESULT, "the model's τ is not finite for this state (overflow?)")
