"""Ctrl-C and SIGTERM for the bag tools: the first asks the work to stop at a safe point, the second stops it now.

rclpy's own handlers are not used (the tools call rclpy.init with SignalHandlerOptions.NO): an rclpy process was
seen ignoring SIGTERM on the target machine, and a plain Python handler runs in the main thread as soon as the
interpreter gets there, whatever rclpy is doing.

A handler only assigns and raises, and `wait` sleeps in short steps instead of waiting on a threading.Event: a
second signal runs the handler inside the first, and a handler that took a lock (Event.set does, and so does
Event.wait around its sleep) would wait forever for the lock its own thread holds. The node's stop handler
(`ros/running.py`) deadlocked that way.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from types import FrameType
from typing import Any

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
WAIT_STEP = 0.02  # s: the longest `wait` sleeps before looking at the flag again, so a stop is seen within it


class GracefulStop:
    """A context manager: inside it, SIGINT/SIGTERM set `requested`; a second one raises KeyboardInterrupt.

    The previous handlers come back on exit (the tools also run inside tests and other programs).
    """

    def __init__(self, message: str = "") -> None:
        self.signal: int | None = None
        self._message = message
        self._previous: dict[int, Any] = {}

    @property
    def requested(self) -> bool:
        return self.signal is not None

    def wait(self, seconds: float) -> bool:
        """Sleep up to `seconds`, waking within WAIT_STEP of a stop request; True if one came."""
        end = time.monotonic() + seconds
        while self.signal is None:
            left = end - time.monotonic()
            if left <= 0:
                return False
            time.sleep(min(left, WAIT_STEP))
        return True

    def _handle(self, signum: int, _frame: FrameType | None) -> None:
        if self.signal is not None:
            raise KeyboardInterrupt
        self.signal = signum
        if self._message:
            _say(self._message)

    def __enter__(self) -> GracefulStop:
        if threading.current_thread() is threading.main_thread():  # handlers can only be set from the main thread
            for sig in STOP_SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *_exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()


def _say(message: str) -> None:
    """`message` on stderr, written past the stream's buffer: print takes the buffer's lock, which the main thread
    may hold where the signal interrupted it."""
    try:
        os.write(sys.stderr.fileno(), f"{message}\n".encode())
    except (AttributeError, OSError, ValueError):  # a stream without a file (a test's capture): its lock, if the
        print(message, file=sys.stderr, flush=True)  # main thread holds it, is a RuntimeError here, not a hang
