"""An rclpy context of a tool's own (the bag tools, the sim, the demo's client): initialised without the command
line and without rclpy's signal handlers.

- `args=[]`: rclpy would read sys.argv, and rcl would take a tool's own arguments for ROS ones (replay's
  `--remap FROM:=TO` for rcl's deprecated remap syntax, with a warning);
- SignalHandlerOptions.NO: Ctrl-C and SIGTERM stay the tool's (an rclpy process was seen ignoring SIGTERM here).
"""

from __future__ import annotations

from typing import Any


def own_context() -> Any:
    """A new, initialised rclpy Context; the caller shuts it down (`context.try_shutdown()`)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    context = rclpy.Context()
    rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
    return context
