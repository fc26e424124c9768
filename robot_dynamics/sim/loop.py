"""One closed-loop run: the simulated robot stepped at its rate, its controller fed by the node, in one of two timings.

Lockstep (deterministic): step k publishes the sim time t_k on the clock, the desired state for t_k to the node
and the measured state, then waits for the node's answer stamped t_k (at most one timeout, counted) before it
computes τ and steps. The result depends on the numbers only, never on the machine's load.

Free-running (wall clock): step k starts at start + k·dt, applies the newest feedforward, steps, and sends the
desired state for t_{k+1} — one step ahead, as a planner streams ahead of a controller — so its answer is due at
the next step. Steps without their own command apply an earlier one (counted as held), then zero.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.sim.bridge import NS, Bridge
from robot_dynamics.sim.controller import Feedforward, FeedforwardCounts, Gains, clamp
from robot_dynamics.sim.robot import Mismatch, SimRobot
from robot_dynamics.sim.trajectory import Desired

Array = NDArray[np.float64]
MODES = ("lockstep", "free")
CONNECT_TIMEOUT = 30.0  # s: the node's start and DDS discovery on a loaded machine (a hang check, not a timing)
PROGRESS_EVERY = 50  # steps between progress reports
HANDSHAKE_RETRY = 0.25  # s: a message sent while the two sides are still matching is lost: send it again


@dataclass(frozen=True)
class Case:
    """One run of the comparison: where the feedforward comes from, the timing, and whether the robot differs."""

    name: str
    label: str
    feedforward: str | None  # None (PD alone), "gravity", "torques" or "commands" (bridge.SOURCES)
    mode: str = "lockstep"
    mismatch: Mismatch | None = None  # what the simulated robot has that the node's model has not


@dataclass
class CaseResult:
    case: Case
    robot: str  # what was simulated (SimRobot.describe)
    t: Array  # (N,) sim time from 0
    q_desired: Array  # (N, n), at t
    q: Array  # (N, n) measured at t, before step k
    feedforward: Array  # (N, n) applied over step k
    torque: Array  # (N, n) applied over step k (feedback + feedforward, clamped)
    counts: FeedforwardCounts = field(default_factory=FeedforwardCounts)
    clamped_steps: int = 0
    overruns: int = 0  # free-running: steps that started more than one period late
    wall_time: float = 0.0
    messages: list[str] = field(default_factory=list)

    @property
    def error(self) -> Array:
        return self.q_desired - self.q

    def rms(self) -> Array:
        return np.sqrt(np.mean(self.error**2, axis=0))

    def max_abs(self) -> Array:
        return np.max(np.abs(self.error), axis=0)

    def rms_all(self) -> float:
        return float(np.sqrt(np.mean(self.error**2)))


Progress = Callable[[Case, int, int, FeedforwardCounts], None]


def run_case(
    robot: SimRobot,
    bridge: Bridge,
    desired: Desired,
    gains: Gains,
    case: Case,
    *,
    rate: float,
    timeout: float,
    clock_start_ns: int,
    node_alive: Callable[[], bool] = lambda: True,
    progress: Progress | None = None,
    say: Callable[[str], None] = print,
) -> CaseResult:
    """Run `case` for the trajectory's duration from its initial state; the sim clock starts at `clock_start_ns`."""
    dt = 1.0 / rate
    n_steps = int(round(desired.duration * rate))
    t = np.arange(n_steps + 1) * dt  # one more: free-running sends the last step's successor
    q_d, qd_d, qdd_d = desired.at(t)
    stamps = clock_start_ns + np.round(t * NS).astype(np.int64)
    messages: list[str] = []

    def tell(text: str) -> None:
        messages.append(text)
        say(f"  [{case.name}] {text}")

    feed = Feedforward(robot.mj.nv, timeout, say=tell) if case.feedforward else None
    topic = bridge.listen(case.feedforward, feed)
    robot.reset(q_d[0], qd_d[0])
    stamped = case.feedforward in ("torques", "gravity")
    if feed is not None:
        _handshake(bridge, feed, topic, int(stamps[0]), stamped, (q_d[0], qd_d[0], qdd_d[0]), node_alive)
    n = len(robot.joint_names)
    q_log, ff_log, tau_log = np.zeros((n_steps, n)), np.zeros((n_steps, n)), np.zeros((n_steps, n))
    result = CaseResult(case, robot.describe(), t[:n_steps], q_d[:n_steps], q_log, ff_log, tau_log, messages=messages)
    tau = np.zeros(n)
    free = case.mode == "free"
    if free:
        gc.collect()
        gc.freeze()  # no full collection pauses inside the wall-clock loop
    start = time.monotonic()
    waited = 0.0  # lockstep: the time steps spent waiting, the clock the hold is measured on
    for k in range(n_steps):
        stamp = int(stamps[k])
        if free:
            due = start + k * dt
            while (left := due - time.monotonic()) > 0:
                bridge.spin_once(left)
            if time.monotonic() - due > dt:
                result.overruns += 1
        q, qd = robot.state()
        if feed is not None and not free:
            bridge.publish_desired(stamp, q_d[k], qd_d[k], qdd_d[k])  # first: the node's round trip starts now
        bridge.publish_measured(stamp, q, qd, tau)  # effort: the τ applied over the step that ended at t_k
        if feed is None:
            ff = np.zeros(n)
        elif free:
            ff = feed.command(stamp if stamped else None, due, float(t[k]), late_ok=True)
        else:
            waiting_since, alive = time.monotonic(), node_alive()
            if not bridge.spin_until(lambda: feed.ready(stamp), timeout if alive else 0.0, slice_s=timeout):  # noqa: B023 - called in this step
                feed.counts.timeouts += 1
            ff = feed.command(stamp, waited, float(t[k]))
            waited += time.monotonic() - waiting_since if alive else timeout  # a dead node's step: a whole timeout
        tau, clamped = clamp(ff + gains.feedback(q_d[k], qd_d[k], q, qd), robot.effort_limits)
        result.clamped_steps += clamped
        robot.step(tau)
        q_log[k], ff_log[k], tau_log[k] = q, ff, tau
        if free and feed is not None:  # one step ahead: its answer is due at the next step
            bridge.publish_desired(int(stamps[k + 1]), q_d[k + 1], qd_d[k + 1], qdd_d[k + 1])
        if progress is not None and (k % PROGRESS_EVERY == 0 or k + 1 == n_steps):
            progress(case, k + 1, n_steps, feed.counts if feed else result.counts)
    result.wall_time = time.monotonic() - start
    if free:
        gc.unfreeze()
    if feed is not None:
        bridge.spin_until(lambda: False, 0.05)  # answers still on the wire are counted, not applied
        result.counts = feed.counts
    bridge.listen(None, None)
    return result


def _handshake(
    bridge: Bridge,
    feed: Feedforward,
    topic: str,
    stamp: int,
    stamped: bool,
    first: tuple[Array, Array, Array],
    node_alive: Callable[[], bool],
) -> None:
    """Send the first desired state until its answer is back: the node is up, matched both ways, and computing."""
    key = stamp if stamped else None
    end = time.monotonic() + CONNECT_TIMEOUT
    while not feed.ready(key):  # type: ignore[arg-type]
        if not node_alive():
            raise RuntimeError("the node exited before it answered")
        if time.monotonic() > end:
            raise RuntimeError(f"no feedforward on {topic} after {CONNECT_TIMEOUT:g} s")
        if bridge.matched():
            bridge.publish_desired(stamp, *first)
        bridge.spin_until(lambda: feed.ready(key), HANDSHAKE_RETRY)  # type: ignore[arg-type]
    feed.counts = FeedforwardCounts()  # the handshake's answers are not the run's: the run counts from here
