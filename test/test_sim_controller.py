"""The simulated controller's feedforward bookkeeping and gains, without ROS or MuJoCo: hold, then zero, said once."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from robot_dynamics.errors import ModelError
from robot_dynamics.sim.controller import Feedforward, Gains, clamp
from robot_dynamics.sim.signals import Stopped, StopSignals, raise_if_stopped

TIMEOUT = 0.25


def feed() -> tuple[Feedforward, list[str]]:
    said: list[str] = []
    return Feedforward(2, TIMEOUT, say=said.append), said


def test_lockstep_holds_one_timed_out_step_then_applies_zero_and_says_so_once() -> None:
    f, said = feed()
    waited = 0.0
    applied = []
    for k in range(6):  # commands for steps 0-2 arrive; 3-5 never do and each waits a whole timeout
        if k < 3:
            f.receive(np.array([k + 1.0, -(k + 1.0)]), stamp=k)
        applied.append(f.command(k, waited, sim_time=k * 1e-3))
        waited += 1e-4 if k < 3 else TIMEOUT
    np.testing.assert_array_equal(applied[2], [3.0, -3.0])
    np.testing.assert_array_equal(applied[3], [3.0, -3.0])  # held: the first step without its own command
    for a in applied[4:]:
        np.testing.assert_array_equal(a, [0.0, 0.0])
    assert (f.counts.on_time, f.counts.held, f.counts.zeroed) == (3, 1, 2)
    assert len(said) == 1 and "applying zero feedforward" in said[0] and "t = 0.004 s" in said[0]


def test_feedforward_that_comes_back_is_applied_and_said() -> None:
    f, said = feed()
    f.receive(np.ones(2), stamp=0)
    f.command(0, 0.0, 0.0)
    f.command(1, 0.0, 0.001)  # held
    f.command(2, TIMEOUT, 0.002)  # zero
    f.command(3, 2 * TIMEOUT, 0.003)  # zero, not said again
    f.receive(np.full(2, 5.0), stamp=4)
    np.testing.assert_array_equal(f.command(4, 3 * TIMEOUT, 0.004), [5.0, 5.0])
    assert len(said) == 2 and said[1].startswith("feedforward back at t = 0.004 s")
    # lost again later: said again, once
    f.command(5, 3 * TIMEOUT, 0.005)
    f.command(6, 4 * TIMEOUT, 0.006)
    f.command(7, 5 * TIMEOUT, 0.007)
    assert len(said) == 3 and (f.counts.held, f.counts.zeroed) == (2, 4)


def test_free_running_holds_for_one_timeout_of_wall_clock_and_applies_late_commands() -> None:
    f, said = feed()
    dt = 1e-3
    f.receive(np.ones(2), stamp=0)
    assert f.command(0, 0.0, 0.0, late_ok=True)[0] == 1.0
    f.receive(np.full(2, 2.0), stamp=0)  # late: stamped for step 0, arrives before step 1
    assert f.command(1, dt, dt, late_ok=True)[0] == 2.0
    assert (f.counts.on_time, f.counts.held) == (1, 1)
    steps = int(1.5 * TIMEOUT / dt)
    values = [f.command(k, k * dt, k * dt, late_ok=True)[0] for k in range(2, 2 + steps)]
    held = sum(v == 2.0 for v in values)
    assert held == round(TIMEOUT / dt)  # steps 2 .. 2 + 249: less than a timeout after step 2's due time
    assert all(v == 0.0 for v in values[held:]) and len(said) == 1


def test_lockstep_drops_answers_for_steps_already_given_up() -> None:
    f, _ = feed()
    f.receive(np.ones(2), stamp=0)
    f.command(0, 0.0, 0.0)
    f.command(1, 0.0, 0.001)  # timed out: held
    f.receive(np.full(2, 7.0), stamp=1)  # its answer, too late
    f.receive(np.full(2, 3.0), stamp=2)
    np.testing.assert_array_equal(f.command(2, TIMEOUT, 0.002), [3.0, 3.0])
    assert f.counts.unmatched == 1 and not f.ready(1)


def test_unstamped_commands_are_the_newest_since_the_previous_step() -> None:
    f, _ = feed()
    f.receive(np.ones(2))
    f.receive(np.full(2, 4.0))
    assert f.command(None, 0.0, 0.0)[0] == 4.0
    assert f.command(None, 1e-3, 1e-3)[0] == 4.0  # nothing new: held
    assert (f.counts.on_time, f.counts.held, f.counts.received) == (1, 1, 2)


def test_wrong_sized_or_non_finite_commands_are_never_applied() -> None:
    f, _ = feed()
    f.receive(np.ones(3), stamp=0)
    f.receive(np.array([1.0, np.nan]), stamp=0)
    assert not f.ready(0) and f.counts.unmatched == 2
    np.testing.assert_array_equal(f.command(0, 0.0, 0.0), [0.0, 0.0])


def test_gains() -> None:
    g = Gains.critically_damped(np.array([2.0, 0.5]), bandwidth=20.0)
    np.testing.assert_allclose(g.kp, [800.0, 200.0])
    np.testing.assert_allclose(g.kd, [80.0, 20.0])
    # each joint alone, D_ii q̈ + K_d q̇ + K_p q = 0: a double root at −ω
    for m, kp, kd in zip([2.0, 0.5], g.kp, g.kd):
        np.testing.assert_allclose(np.roots([m, kd, kp]), [-20.0, -20.0], rtol=1e-6)
    np.testing.assert_array_equal(Gains.explicit([5.0], [1.0, 2.0], 2).kp, [5.0, 5.0])
    with pytest.raises(ModelError, match="--kp needs 1 or 2 values, got 3"):
        Gains.explicit([1, 2, 3], [1], 2)
    with pytest.raises(ModelError, match="--kd values must be finite and ≥ 0"):
        Gains.explicit([1], [-1], 2)
    with pytest.raises(ModelError, match="bandwidth must be a number > 0"):
        Gains.critically_damped(np.ones(2), 0.0)
    tau, clamped = clamp(np.array([3.0, -9.0]), np.array([np.inf, 5.0]))
    np.testing.assert_array_equal(tau, [3.0, -5.0])
    assert clamped


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_stop_signal_that_a_callback_swallowed_is_raised_again_after_the_spin(sig):
    """rclpy's executor swallows an exception raised in a callback it runs: the sim must stop all the same."""
    previous = signal.getsignal(sig)
    with StopSignals():
        raise_if_stopped()  # no signal yet: nothing
        try:
            os.kill(os.getpid(), sig)
            time.sleep(1.0)  # the handler raises in here
            raise AssertionError("the handler did not raise")
        except Stopped:
            pass  # what the executor's C++ code does with it
        with pytest.raises(Stopped):
            raise_if_stopped()
    raise_if_stopped()  # outside the context: forgotten
    assert signal.getsignal(sig) is previous


def test_after_a_stop_signal_an_error_on_the_way_out_is_the_stop():
    """rclpy may pass on what a callback raised as another error: after a stop signal, that is the stop (exit 130)."""
    with pytest.raises(Stopped), StopSignals():
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)  # the handler raises in here
        except Stopped:
            pass  # swallowed, as by the executor
        raise RuntimeError("an error the stop caused")
    with pytest.raises(RuntimeError), StopSignals():  # without a signal, an error stays what it is
        raise RuntimeError("an error of its own")
