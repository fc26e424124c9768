"""The node's input timeout: checks on a steady timer while `input_timeout` > 0, the policy's command on
effort_commands, one log line when the input times out and one when it is back, its lines in /diagnostics, and
the policy applied once at shutdown.

The time without a valid input is measured on the node's clock: with `use_sim_time`, sim time (a paused
simulation does not time out, and the same run times out at the same sim time); otherwise the steady clock, from
the moment the last valid input was processed. The checks themselves run on the steady clock, so a stopped
/clock cannot stop them. Rejected inputs do not count as input: a stream of bad messages times out too.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import numpy as np

from robot_dynamics.feedforward.timeout import TimeoutPolicy, Transition, WatchdogState, check, silence_s
from robot_dynamics.ros.diagnostics import WARN

SHUTDOWN_ACK_TIMEOUT = 0.3  # s: how long the shutdown command may take to be acknowledged (within the 2 s stop)


class CommandTimeout:
    """The watchdog of one node. The node provides `config`, `stats`, `last_evaluation`, `publish_command(τ)`."""

    def __init__(self, node: Any) -> None:
        self._node = node
        self._state = WatchdogState()
        self._timer: Any = None
        self._period: float | None = None
        self._sim_time: bool | None = None  # the clock the state was measured on

    @property
    def state(self) -> WatchdogState:
        return self._state

    # ------------------------------------------------------------------ configuration
    def configure(self, config: Any) -> None:
        """Start, change or stop the checks for this configuration (start-up and every parameter change)."""
        if config.input_timeout <= 0.0:
            self._stop_timer()
            if self._state.timed_out:
                self._node.get_logger().info("input_timeout is off: effort_commands follow the inputs only")
                self._state = replace(self._state, timed_out_since_ns=None)
            return
        if self._timer is None or self._period != config.timeout_period:
            from rclpy.clock import Clock, ClockType

            self._stop_timer()
            self._timer = self._node.create_timer(
                config.timeout_period, self.check, clock=Clock(clock_type=ClockType.STEADY_TIME)
            )
            self._period = config.timeout_period

    def _stop_timer(self) -> None:
        if self._timer is not None:
            self._node.destroy_timer(self._timer)
            self._timer, self._period = None, None

    # ------------------------------------------------------------------ the checks
    def _now(self) -> tuple[int, int | None, bool]:
        """(now, when the last valid input came or None, sim time?) on the clock the silence is measured on."""
        node = self._node
        clock = node.get_clock()
        if getattr(clock, "ros_time_is_active", False):
            return clock.now().nanoseconds, None, True
        return time.monotonic_ns(), node.stats.last_processed_ns, False

    def check(self) -> None:
        """One check: start or end the policy, and publish its command while the input is missing."""
        node = self._node
        config = node.config
        now, came, sim = self._now()
        if sim != self._sim_time:  # a clock of another kind: count from now on it
            self._sim_time = sim
            since = None if self._state.timed_out_since_ns is None else now
            last = None if self._state.last_input_ns is None else now
            self._state = replace(self._state, last_input_ns=last, timed_out_since_ns=since)
        self._state, transition = check(self._state, config.input_timeout, now, node.stats.counts.processed, came)
        policy = TimeoutPolicy(config.timeout_policy)
        if transition is Transition.TIMED_OUT:
            node.get_logger().warn(
                f"no valid joint_states input for {silence_s(self._state, now):.3f} s (input_timeout "
                f"{config.input_timeout:g} s): effort_commands carry {policy.words} (timeout_policy {policy.value}) "
                "until the next valid input"
            )
        elif transition is Transition.RECOVERED:
            node.get_logger().info("joint_states input is back: effort_commands follow the inputs again")
        if self._state.timed_out:
            self._apply(policy)

    def _apply(self, policy: TimeoutPolicy) -> bool:
        """Publish the policy's command once; False when there is nothing to publish (stop, or no input yet)."""
        node = self._node
        last = node.last_evaluation
        if policy is TimeoutPolicy.STOP or last is None or node.pipeline is None:
            return False
        if policy is TimeoutPolicy.HOLD:
            command = last.command
        elif policy is TimeoutPolicy.GRAVITY:
            command = node.pipeline.gravity_command(last.q_model)
        else:
            command = np.zeros_like(last.command)
        node.publish_command(command)
        return True

    # ------------------------------------------------------------------ diagnostics and shutdown
    def report(self, level: int, message: str, pairs: list[tuple[str, str]]) -> tuple[int, str, list[tuple[str, str]]]:
        """The node's status with the timeout's: a warning while timed out, and its key/value pairs."""
        config = self._node.config
        state = self._state
        if config.input_timeout <= 0.0:
            status = "off"
        elif state.timed_out:
            now, _, _ = self._now()
            status = f"timed out: {config.timeout_policy} for {silence_s(state, now) - config.input_timeout:.1f} s"
            level = max(level, WARN)
            message = (
                f"no valid input for {silence_s(state, now):.1f} s (input_timeout {config.input_timeout:g} "
                f"s): timeout_policy {config.timeout_policy}"
            )
        else:
            status = f"ok (input_timeout {config.input_timeout:g} s, timeout_policy {config.timeout_policy})"
        return level, message, [*pairs, ("input timeout", status), ("input timeouts", str(state.timeouts))]

    def at_shutdown(self) -> None:
        """With input_timeout set, the policy once more as the node stops, said once (the controller keeps it)."""
        node = self._node
        config = node.config
        if config.input_timeout <= 0.0 or node.last_evaluation is None:
            return
        policy = TimeoutPolicy(config.timeout_policy)
        node.get_logger().info(f"stopping: effort_commands carry {policy.words} (timeout_policy {policy.value})")
        if self._apply(policy):
            node.wait_for_command_acks(SHUTDOWN_ACK_TIMEOUT)
