"""`robot-dynamics inspect`: a live terminal table of the node's per-joint terms, τ and input rate — rqt without rqt.

    robot-dynamics inspect                       # the node at /inverse_dynamics
    robot-dynamics inspect --namespace /arm/inverse_dynamics --once

It subscribes <namespace>/torques (q, q̇, τ as commanded), <namespace>/inertia, /coriolis, /gravity and, when the
node publishes them, /friction and /external, plus /diagnostics for the node's own status. Each screen shows the
newest message of each topic: per joint q, q̇, every term, their sum (the model's τ) and the commanded τ (which
differs where the node clamped it to an effort limit, marked '*'); the input rate is measured from the arrivals
of <namespace>/torques (one per processed input) over the last RATE_WINDOW seconds. On a terminal the table is
redrawn in place; otherwise (a pipe, a log) a table is printed at each refresh; --once prints the first complete
table and exits.
"""

from __future__ import annotations

import sys
import time
from collections import OrderedDict, deque
from dataclasses import dataclass, field
from typing import IO, Any

import numpy as np

from robot_dynamics.bags.session import tool_node
from robot_dynamics.bags.signals import GracefulStop
from robot_dynamics.errors import ModelError

NODE_NAME = "robot_dynamics_inspect"
TERMS = ("inertia", "coriolis", "gravity", "friction", "external")
REQUIRED = ("torques", "inertia", "coriolis", "gravity")
KEEP = 64  # messages kept per topic to find a stamp that every topic has
RATE_WINDOW = 2.0  # s of arrivals the rate is measured over
SPIN_TIMEOUT = 0.05
CLEAR = "\x1b[H\x1b[2J"  # cursor home, clear screen
EXIT_NOTHING = 1  # nothing arrived within --timeout (the tools' exit codes: robot-dynamics --help)
EXIT_INTERRUPTED = 130
ONCE_ARRIVALS = 10


@dataclass
class Latest:
    """Recent messages of each topic by stamp, the arrival times of torques, and the node's diagnostics.

    At 1 kHz the newest message of each topic is usually from different inputs; a table is drawn from the
    newest stamp that every required topic has (the node stamps all outputs of an input with its stamp).
    """

    recent: dict[str, OrderedDict[int, Any]] = field(default_factory=dict)
    arrivals: deque[float] = field(default_factory=deque)
    diagnostics: dict[str, str] = field(default_factory=dict)
    diagnostics_message: str = ""

    def take(self, topic: str, msg: Any) -> None:
        box = self.recent.setdefault(topic, OrderedDict())
        box[msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = msg
        while len(box) > KEEP:
            box.popitem(last=False)
        if topic == "torques":
            now = time.monotonic()
            self.arrivals.append(now)
            while self.arrivals and self.arrivals[0] < now - RATE_WINDOW:
                self.arrivals.popleft()

    def rate(self) -> float:
        """Messages per second over the window (0 with fewer than two arrivals)."""
        now = time.monotonic()
        while self.arrivals and self.arrivals[0] < now - RATE_WINDOW:
            self.arrivals.popleft()
        if len(self.arrivals) < 2:
            return 0.0
        return (len(self.arrivals) - 1) / max(now - self.arrivals[0], 1e-9)

    def snapshot(self) -> dict[str, Any] | None:
        """topic → message for the newest stamp that every required topic has (None if there is none yet)."""
        if not all(t in self.recent for t in REQUIRED):
            return None
        common = set(self.recent["torques"]).intersection(*(self.recent[t] for t in REQUIRED[1:]))
        if not common:
            return None
        stamp = max(common)
        return {t: box[stamp] for t, box in self.recent.items() if stamp in box}

    @property
    def complete(self) -> bool:
        return self.snapshot() is not None

    def missing(self) -> list[str]:
        return [t for t in REQUIRED if t not in self.recent]


def _per_joint(msg: Any, names: list[str], field_name: str) -> np.ndarray:
    """A JointState field for `names` (NaN for a joint or a field the message does not have)."""
    values = np.asarray(getattr(msg, field_name), dtype=float)
    where = {name: i for i, name in enumerate(msg.name)}
    return np.array([values[where[n]] if n in where and where[n] < len(values) else np.nan for n in names])


def render(latest: Latest, namespace: str) -> str:
    """The table for the newest complete set of messages (call when `latest.complete`)."""
    messages = latest.snapshot()
    assert messages is not None
    torques = messages["torques"]
    names = list(torques.name)
    terms = [t for t in TERMS if t in messages]
    columns = {"q": _per_joint(torques, names, "position"), "q̇": _per_joint(torques, names, "velocity")}
    for t in terms:
        columns[t] = _per_joint(messages[t], names, "effort")
    total = np.sum([columns[t] for t in terms], axis=0)
    command = _per_joint(torques, names, "effort")
    columns["total"] = total
    columns["τ command"] = command
    stamp = torques.header.stamp.sec + torques.header.stamp.nanosec * 1e-9
    status = latest.diagnostics_message
    node_rate = latest.diagnostics.get("input rate (Hz)")
    rejected = latest.diagnostics.get("rejected")
    head = f"{namespace} — input {latest.rate():.1f} Hz (outputs received here)"
    if node_rate is not None:  # the node's own count, from /diagnostics: what it received, not what reached us
        head += f"; node: input {node_rate} Hz, {rejected} rejected, status: {status}"
    width = max(8, *(len(n) for n in names))
    lines = [head, f"stamp {stamp:.3f} s; units N·m (N), rad (m), rad/s (m/s); * = clamped to the effort limit", ""]
    lines.append(f"{'joint':<{width}} " + " ".join(f"{c:>11}" for c in columns))
    for k, name in enumerate(names):
        mark = "*" if np.isfinite(total[k]) and abs(command[k] - total[k]) > 1e-9 * max(1.0, abs(total[k])) else " "
        cells = " ".join(f"{columns[c][k]:>11.4f}" for c in columns)
        lines.append(f"{name:<{width}} {cells}{mark}")
    return "\n".join(lines)


class Inspector:
    """The subscriptions."""

    def __init__(self, node: Any, namespace: str) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        self.namespace = namespace.rstrip("/") or "/"
        self.latest = Latest()
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)  # receives from reliable publishers too
        base = self.namespace.rstrip("/")
        self._subscriptions = [
            node.create_subscription(JointState, f"{base}/{topic}", self._taker(topic), qos)
            for topic in ("torques", *TERMS)
        ]
        self._subscriptions.append(node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10))

    def _taker(self, topic: str) -> Any:
        return lambda msg: self.latest.take(topic, msg)

    def _on_diagnostics(self, msg: Any) -> None:
        for status in msg.status:
            if status.name.startswith(f"{self.namespace}:"):  # the node names its status "<fqn>: inverse dynamics"
                self.latest.diagnostics = {kv.key: kv.value for kv in status.values}
                self.latest.diagnostics_message = status.message


def inspect(
    namespace: str,
    *,
    refresh_hz: float = 4.0,
    once: bool = False,
    timeout: float | None = None,
    stream: IO[str] | None = None,
) -> int:
    """Run the view until Ctrl-C (or the first complete table with `once`); the exit code."""
    stream = sys.stdout if stream is None else stream
    tty = stream.isatty()
    with GracefulStop() as stop, tool_node(NODE_NAME) as (node, executor):
        inspector = Inspector(node, namespace)
        t0 = time.monotonic()
        next_draw = t0
        first_complete: float | None = None
        while not stop.requested:
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
            now = time.monotonic()
            latest = inspector.latest
            complete = now >= next_draw and latest.complete  # the stamp search only when a draw is due
            if complete and first_complete is None:
                first_complete = now
            # --once waits a moment for the rate to mean something (a few arrivals, or a second of none).
            settled = not once or (
                first_complete is not None and (len(latest.arrivals) >= ONCE_ARRIVALS or now - first_complete >= 1.0)
            )
            if complete and settled:
                table = render(latest, inspector.namespace)
                stream.write((CLEAR + table + "\n") if tty else (table + "\n\n"))
                stream.flush()
                next_draw = now + 1.0 / refresh_hz
                if once:
                    return 0
            if timeout is not None and first_complete is None and now - t0 > timeout and not latest.complete:
                missing = [f"{inspector.namespace.rstrip('/')}/{t}" for t in latest.missing()] or [
                    "one stamp on every term topic"
                ]
                print(
                    f"robot-dynamics inspect: warning: nothing on {', '.join(missing)} within {timeout:g} s "
                    "(is the node running, in this ROS_DOMAIN_ID, under that namespace?)",
                    file=sys.stderr,
                )
                return EXIT_NOTHING
        return EXIT_INTERRUPTED if once else 0  # --once stopped before its table; otherwise Ctrl-C is the way out


def run(args: Any) -> int:
    """The `inspect` subcommand."""
    from rclpy.validate_namespace import validate_namespace

    namespace = args.namespace if args.namespace.startswith("/") else f"/{args.namespace}"
    try:
        validate_namespace(namespace.rstrip("/") or "/")
    except Exception as exc:
        raise ModelError(
            f"--namespace {args.namespace!r} is not a ROS namespace: {' '.join(str(exc).split())}"
        ) from None
    return inspect(namespace, refresh_hz=args.refresh, once=args.once, timeout=args.timeout)


__all__ = ["Inspector", "Latest", "inspect", "render", "run"]
