"""One rclpy node for a bag tool, in a context of its own, torn down in order however the tool ends."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

EXECUTOR_SHUTDOWN_TIMEOUT = 1.0  # s: a stop must end the tool within the 2 s a launch system waits


@contextmanager
def tool_node(name: str, *, spin: bool = True) -> Iterator[tuple[Any, Any]]:
    """(node, executor): a node in a fresh rclpy context, with a SingleThreadedExecutor when `spin`, else None.

    rclpy's own signal handlers stay off (SignalHandlerOptions.NO): the tools' GracefulStop handles Ctrl-C and
    SIGTERM, since an rclpy process was seen ignoring SIGTERM here.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from robot_dynamics.ros.context import own_context

    context = own_context()
    node = executor = None
    try:
        node = rclpy.create_node(name, context=context)
        if spin:
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
        yield node, executor
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=EXECUTOR_SHUTDOWN_TIMEOUT)
        if node is not None:
            node.destroy_node()
        context.try_shutdown()
