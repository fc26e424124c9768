"""Running an rclpy node as a process: signals, the executor, the spin loop, a shutdown that cannot hang.

Two departures from ros2/examples' minimal nodes, both for reasons seen on the target machine: the process installs
its own SIGINT/SIGTERM handlers (an rclpy process was seen ignoring SIGTERM), and it spins with a `spin_once` loop
(rclpy.experimental.EventsExecutor's `spin()` does not dispatch in these wheels; the loop also lets the node do its
periodic work between callbacks, so no timer is needed with either executor).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from typing import Any

import rclpy
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node

SPIN_TIMEOUT = 0.1  # s: how long one spin_once may block, so signals and periodic work are seen within it
SHUTDOWN_DEADLINE = 1.5  # s after a signal: if cleanup has not finished by then, leave anyway (the 2 s promise)
EXIT_CONFIG_ERROR = 2


class StopRequest:
    """SIGINT and SIGTERM set a flag that the spin loop checks at least every SPIN_TIMEOUT seconds.

    rclpy's own handlers are not installed (SignalHandlerOptions.NO): ours are plain Python handlers, which run in
    the main thread as soon as spin_once returns, whatever the executor. The handler only assigns: a second signal
    runs the handler again inside the first, and one that took a lock (threading.Event.set does) would wait forever
    for the lock its own thread holds — seen in CI as a node left running after two signals.
    """

    def __init__(self) -> None:
        self.signal: int | None = None

    def install(self) -> StopRequest:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, _frame: object) -> None:
        self.signal = signum

    def is_set(self) -> bool:
        return self.signal is not None


def make_executor(kind: str, context: Any = None) -> Executor:
    """rclpy's SingleThreadedExecutor, or the experimental EventsExecutor (only ever driven by spin_once)."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def spin_until_stopped(node: Any, executor: Executor, stop: StopRequest, executable: str) -> int:
    """spin_once until a signal, a fatal model error or an external shutdown; the exit code."""
    context = node.context
    while not stop.is_set() and context.ok():
        executor.spin_once(timeout_sec=SPIN_TIMEOUT)
        if node.fatal_error is not None:
            print(f"{executable}: error: {node.fatal_error}", file=sys.stderr, flush=True)
            return EXIT_CONFIG_ERROR
        node.tick()
    return 0


def shut_down(node: Node | None, executor: Executor | None) -> None:
    """Destroy the node, stop the executor, shut rclpy down; a watchdog leaves if any of it hangs."""
    watchdog = threading.Timer(SHUTDOWN_DEADLINE, _leave_now)
    watchdog.daemon = True
    watchdog.start()
    try:
        if executor is not None:
            executor.shutdown(timeout_sec=0.5)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    finally:
        watchdog.cancel()


def _leave_now() -> None:
    # The EventsExecutor's shutdown was seen to hang in these wheels: never let that keep a stopped node alive.
    sys.stderr.flush()
    sys.stdout.flush()
    os._exit(0)
