"""The simulated joint impedance controller: PD feedback plus the feedforward it receives, held when it stops.

    τ = τ_ff + K_p (q_d − q) + K_d (q̇_d − q̇),   clamped to the effort limits (the drives saturate)

The feedforward arrives over DDS. `Feedforward` keeps what arrived and decides, step by step, what to apply:
the command for this step when it is there; otherwise the last one, for at most one timeout after the first step
that lacked its own; then zero, said once and counted. Nothing here imports ROS or MuJoCo, so it is tested alone.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.errors import ModelError

Vector = NDArray[np.float64]


@dataclass(frozen=True)
class Gains:
    """Per-joint stiffness K_p (N·m/rad or N/m) and damping K_d (N·m·s/rad or N·s/m)."""

    kp: Vector
    kd: Vector

    @classmethod
    def critically_damped(cls, inertia_diagonal: Vector, bandwidth: float, damping_ratio: float = 1.0) -> Gains:
        """K_p = D_ii ω², K_d = 2 ζ D_ii ω: each joint alone a second-order system of natural frequency ω (rad/s)."""
        for name, value in (("bandwidth", bandwidth), ("damping ratio", damping_ratio)):
            if not (np.isfinite(value) and value > 0):
                raise ModelError(f"the {name} must be a number > 0, got {value:g}")
        m = np.asarray(inertia_diagonal, dtype=float)
        return cls(m * bandwidth**2, 2.0 * damping_ratio * m * bandwidth)

    @classmethod
    def explicit(cls, kp: Sequence[float], kd: Sequence[float], dof: int) -> Gains:
        """Given gains: one value for every joint, or one per joint; finite and ≥ 0."""
        return cls(_per_joint(kp, dof, "kp"), _per_joint(kd, dof, "kd"))

    def feedback(self, q_desired: Vector, qd_desired: Vector, q: Vector, qd: Vector) -> Vector:
        return self.kp * (q_desired - q) + self.kd * (qd_desired - qd)

    def describe(self) -> str:
        return f"K_p = [{_short(self.kp)}], K_d = [{_short(self.kd)}]"


def _per_joint(values: Sequence[float], dof: int, name: str) -> Vector:
    v = np.asarray(values, dtype=float).ravel()
    if v.size == 1:
        v = np.full(dof, v[0])
    if v.size != dof:
        raise ModelError(f"--{name} needs 1 or {dof} values, got {v.size}")
    if not np.all(np.isfinite(v)) or np.any(v < 0):
        raise ModelError(f"--{name} values must be finite and ≥ 0, got {_short(v)}")
    return v


def _short(v: Vector) -> str:
    return ", ".join(f"{x:.4g}" for x in v)


def clamp(tau: Vector, limits: Vector) -> tuple[Vector, bool]:
    """τ within ±limits (inf = none), and whether anything was clamped."""
    clamped = np.clip(tau, -limits, limits)
    return clamped, bool(np.any(clamped != tau))


@dataclass
class FeedforwardCounts:
    received: int = 0  # messages taken from the wire
    on_time: int = 0  # steps that applied their own command
    held: int = 0  # steps that applied an earlier step's command (it came late, or theirs is missing)
    zeroed: int = 0  # steps that applied zero feedforward (missing for longer than one timeout)
    timeouts: int = 0  # lockstep waits that ended without the step's command
    unmatched: int = 0  # messages that fit no step (wrong joints, or for a step already gone)


@dataclass
class Feedforward:
    """The received feedforward, by stamp (lockstep, and stamped topics) or newest first (an unstamped command).

    `timeout` (s) bounds the hold: a step without its own command applies the last one while its due time is less
    than `timeout` after the first such step's, and zero from then on. Due times are wall-clock times when free
    running; in lockstep they advance by the time each step waited (a full timeout for a step that timed out), so
    exactly one timed-out step holds. `say` is told once each time the feedforward is lost.
    """

    dof: int
    timeout: float
    say: Callable[[str], None] = print
    counts: FeedforwardCounts = field(default_factory=FeedforwardCounts)
    _pending: dict[int | None, Vector] = field(default_factory=dict)
    _last: Vector | None = None
    _missing_since: float | None = None
    _lost: bool = False

    def receive(self, values: Vector, stamp: int | None = None) -> None:
        """A command arrived (in the controller's joint order); `stamp` (ns) when the message carries one."""
        self.counts.received += 1
        v = np.asarray(values, dtype=float)
        if v.shape != (self.dof,) or not np.all(np.isfinite(v)):
            self.counts.unmatched += 1
            return
        if stamp is None:
            self._pending = {None: v}  # a forward command controller keeps the newest only
        else:
            self._pending[stamp] = v

    def ready(self, stamp: int) -> bool:
        return stamp in self._pending

    def command(self, stamp: int | None, due: float, sim_time: float, *, late_ok: bool = False) -> Vector:
        """The feedforward for the step stamped `stamp` (None: whatever arrived since the previous step), due at
        `due` (s, see the class). `late_ok`: a command stamped for an earlier step that arrived since is applied (and
        counted as held) rather than dropped — free-running; lockstep drops it. `sim_time` names the moment."""
        own, late = self._take(stamp, late_ok)
        if own is not None and not late:
            self.counts.on_time += 1
        if own is not None:
            if self._lost:
                self.say(f"feedforward back at t = {sim_time:.3f} s")
            self._last, self._lost, self._missing_since = own, False, None  # late is not lost: the hold restarts
            if late:
                self.counts.held += 1
            return own
        if self._missing_since is None:
            self._missing_since = due
        if self._last is not None and due - self._missing_since < self.timeout:
            self.counts.held += 1
            return self._last
        if not self._lost:
            held = ", after holding the last command that long" if self._last is not None else ""
            self.say(f"no feedforward for {self.timeout:g} s at t = {sim_time:.3f} s{held}: applying zero feedforward")
            self._lost = True
        self.counts.zeroed += 1
        return np.zeros(self.dof)

    def _take(self, stamp: int | None, late_ok: bool) -> tuple[Vector | None, bool]:
        """(the command to apply or None, whether it was meant for an earlier step)."""
        if stamp is None:
            return self._pending.pop(None, None), False
        own = self._pending.pop(stamp, None)
        stale = sorted(k for k in self._pending if k is not None and k < stamp)
        newest_stale = self._pending[stale[-1]] if stale else None
        for k in stale:  # answers for steps already gone: never applied to their own step
            del self._pending[k]
        if own is not None:
            self.counts.unmatched += len(stale)
            return own, False
        if late_ok and newest_stale is not None:
            self.counts.unmatched += len(stale) - 1
            return newest_stale, True
        self.counts.unmatched += len(stale)
        return None, False
