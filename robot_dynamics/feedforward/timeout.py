"""What the node commands when its input stops: the timeout policies, and the watchdog that decides when.

A forward command controller holds the last command it received for ever. With `input_timeout` set, the node
checks every `timeout_period` whether a valid input has arrived; once none has for `input_timeout`, it applies
`timeout_policy` until the next valid input, which is processed as usual. Nothing here imports ROS: times are
arguments, in nanoseconds of whichever clock the caller measures with.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

NS = 1_000_000_000


class TimeoutPolicy(str, Enum):
    """What effort_commands carries while the input is missing (and once at shutdown)."""

    HOLD = "hold"  # the last command, published again every timeout_period (for controllers that time out)
    GRAVITY = "gravity"  # C(q) at the last valid input's position: holds a well-modelled arm where it stopped
    ZERO = "zero"  # zero effort on every joint
    STOP = "stop"  # nothing: the controller does whatever it does with a stale command

    @property
    def words(self) -> str:
        return {
            TimeoutPolicy.HOLD: "the last command, held",
            TimeoutPolicy.GRAVITY: "gravity at the last position",
            TimeoutPolicy.ZERO: "zero effort",
            TimeoutPolicy.STOP: "nothing (publishing stopped)",
        }[self]


class Transition(Enum):
    """What a check found, compared with the check before."""

    NONE = "none"  # as before: inputs flowing, or still timed out
    TIMED_OUT = "timed_out"  # no valid input for input_timeout: the policy starts now
    RECOVERED = "recovered"  # a valid input after a timeout: the inputs' commands again


@dataclass(frozen=True)
class WatchdogState:
    """The watchdog between checks: how many inputs it has seen, when the last one came, whether it timed out."""

    processed: int = 0
    last_input_ns: int | None = None  # None: no valid input yet (nothing to time out)
    timed_out_since_ns: int | None = None
    timeouts: int = 0  # how many times the input timed out

    @property
    def timed_out(self) -> bool:
        return self.timed_out_since_ns is not None


def check(
    state: WatchdogState, timeout_s: float, now_ns: int, processed: int, input_ns: int | None = None
) -> tuple[WatchdogState, Transition]:
    """The state after a check at `now_ns`, given the count of valid inputs so far.

    `input_ns`: when the last valid input came, on the same clock as `now_ns`, if the caller knows it; otherwise
    the check that first sees an input takes its own time for it (exact when the clock stands still between
    them, as sim time does between /clock messages). So the policy never starts early, and starts at the first
    check at least `timeout_s` after the last valid input.
    """
    if processed != state.processed:
        came = now_ns if input_ns is None else min(input_ns, now_ns)
        recovered = state.timed_out
        new = WatchdogState(processed, came, None, state.timeouts)
        return new, Transition.RECOVERED if recovered else Transition.NONE
    if state.last_input_ns is None or state.timed_out or timeout_s <= 0.0:
        return state, Transition.NONE
    if now_ns < state.last_input_ns:  # the clock went back (a simulation reset): count from now
        return WatchdogState(processed, now_ns, None, state.timeouts), Transition.NONE
    if now_ns - state.last_input_ns >= round(timeout_s * NS):
        return WatchdogState(processed, state.last_input_ns, now_ns, state.timeouts + 1), Transition.TIMED_OUT
    return state, Transition.NONE


def silence_s(state: WatchdogState, now_ns: int) -> float:
    """Seconds since the last valid input (0 before the first)."""
    return 0.0 if state.last_input_ns is None else max(now_ns - state.last_input_ns, 0) / NS
