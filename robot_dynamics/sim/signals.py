"""SIGINT and SIGTERM for the sim: both stop it at once, like Ctrl-C, so that every `finally` runs and the node is
stopped (exit code 130).

A handler raises where the main thread is. When that is inside a subscription callback that rclpy's executor runs
from its C++ code, the executor swallows the exception and the sim would run on; so the signal is also recorded,
and `raise_if_stopped`, called by the bridge after every spin, raises it again. Any other error that follows a stop
signal (what the interrupted code broke on its way out) is taken for the stop too.
"""

from __future__ import annotations

from types import FrameType

from robot_dynamics.bags.signals import GracefulStop


class Stopped(KeyboardInterrupt):
    """The sim was asked to stop by a signal."""


class StopSignals(GracefulStop):
    """The bag tools' handlers (installed inside, the previous ones back on exit), but the first signal stops the
    sim now, raising Stopped, and is recorded for raise_if_stopped."""

    received: int | None = None  # one per process, as the handlers are; a plain value, as the handler takes no lock

    def _handle(self, signum: int, _frame: FrameType | None) -> None:
        self.signal = StopSignals.received = signum
        raise Stopped()

    def __enter__(self) -> StopSignals:
        StopSignals.received = None
        super().__enter__()
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None, trace: object) -> None:
        stopped = StopSignals.received is not None
        super().__exit__(kind, error, trace)
        StopSignals.received = None
        if stopped and isinstance(error, Exception):
            raise Stopped() from error  # after a stop signal, what broke on the way out is the stop (exit 130)


def raise_if_stopped() -> None:
    """Stopped, if a signal came since the sim started: one the executor swallowed is raised here again."""
    if StopSignals.received is not None:
        raise Stopped()
