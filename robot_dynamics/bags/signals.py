"""Ctrl-C and SIGTERM for the bag tools: the first asks the work to stop at a safe point, the second stops it now.

rclpy's own handlers are not used (the tools call rclpy.init with SignalHandlerOptions.NO): an rclpy process was
seen ignoring SIGTERM on the target machine, and a plain Python handler runs in the main thread as soon as the
interpreter gets there, whatever rclpy is doing.
"""

from __future__ import annotations

import signal
import sys
import threading
from types import FrameType
from typing import Any

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class GracefulStop:
    """A context manager: inside it, SIGINT/SIGTERM set `requested`; a second one raises KeyboardInterrupt.

    The previous handlers come back on exit (the tools also run inside tests and other programs).
    """

    def __init__(self, message: str = "") -> None:
        self.event = threading.Event()
        self.signal: int | None = None
        self._message = message
        self._previous: dict[int, Any] = {}

    @property
    def requested(self) -> bool:
        return self.event.is_set()

    def wait(self, seconds: float) -> bool:
        """Sleep up to `seconds`, waking at once on a stop request; True if one came."""
        return self.event.wait(seconds)

    def _handle(self, signum: int, _frame: FrameType | None) -> None:
        if self.event.is_set():
            raise KeyboardInterrupt
        self.signal = signum
        self.event.set()
        if self._message:
            print(self._message, file=sys.stderr, flush=True)

    def __enter__(self) -> GracefulStop:
        if threading.current_thread() is threading.main_thread():  # handlers can only be set from the main thread
            for sig in STOP_SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *_exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()
