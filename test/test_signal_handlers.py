"""The stop handlers of the node, the bag tools and the sim: they only assign (and raise), and take no lock.

A second signal runs a handler inside the first. A handler that took a lock (threading.Event.set does) would then
wait forever for the lock its own thread holds; the node once hung that way. Which lock a handler takes is seen
here with a profile hook, which hears every call into C, a lock's `acquire` and `__enter__` among them.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

import pytest

from robot_dynamics.bags.signals import WAIT_STEP, GracefulStop
from robot_dynamics.ros.running import StopRequest
from robot_dynamics.sim.signals import Stopped, StopSignals, raise_if_stopped


def _lock_calls(call) -> list[str]:
    """The lock methods `call` runs, by name, as a profile hook hears them."""
    seen: list[str] = []
    lock_types = (type(threading.Lock()), type(threading.RLock()))

    def hook(_frame, event, arg):
        if event == "c_call" and isinstance(getattr(arg, "__self__", None), lock_types):
            seen.append(arg.__name__)

    sys.setprofile(hook)
    try:
        call()
    except (KeyboardInterrupt, Stopped):
        pass
    finally:
        sys.setprofile(None)
    return seen


def test_the_profile_hook_sees_a_lock_that_a_handler_would_take():
    """The check below can fail: setting a threading.Event, as the handlers once did, takes its lock."""
    assert _lock_calls(threading.Event().set)


def test_no_stop_handler_takes_a_lock():
    graceful = GracefulStop("stopping")
    assert _lock_calls(lambda: graceful._handle(signal.SIGINT, None)) == []
    assert graceful.requested
    assert _lock_calls(lambda: graceful._handle(signal.SIGTERM, None)) == []  # the second: KeyboardInterrupt
    sim = StopSignals()
    with sim:
        assert _lock_calls(lambda: sim._handle(signal.SIGTERM, None)) == []
        with pytest.raises(Stopped):
            raise_if_stopped()
    node = StopRequest()
    assert _lock_calls(lambda: node._handle(signal.SIGINT, None)) == []
    assert node.is_set()


def test_a_second_signal_stops_the_bag_tools_at_once_and_the_handlers_come_back():
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    with GracefulStop() as stop:
        os.kill(os.getpid(), signal.SIGINT)
        assert stop.wait(1.0) and stop.requested and stop.signal == signal.SIGINT
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1.0)  # the handler raises in here
    assert {sig: signal.getsignal(sig) for sig in previous} == previous


def test_wait_sleeps_its_time_and_wakes_within_a_step_of_a_signal():
    """Each bound applies to the best of three tries, so that one stall of a loaded machine (~0.1 s seen here) cannot
    fail it; a wait that missed the signal would sleep its whole 10 s every time."""
    slept, woke = [], []
    for _ in range(3):
        with GracefulStop() as stop:
            t0 = time.monotonic()
            assert not stop.wait(0.05)  # no signal: the whole time
            slept.append(time.monotonic() - t0)
            timer = threading.Timer(0.1, os.kill, (os.getpid(), signal.SIGTERM))
            timer.start()
            t0 = time.monotonic()
            assert stop.wait(10.0)
            woke.append(time.monotonic() - t0)
            timer.join()
    assert min(slept) >= 0.05 and min(slept) < 0.05 + WAIT_STEP + 0.05, slept  # no longer than a step past it
    assert min(woke) < 0.1 + WAIT_STEP + 0.4, woke
