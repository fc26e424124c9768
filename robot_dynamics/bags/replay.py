"""`robot-dynamics replay`: a bag's messages published over ROS 2 with their recorded timing, like `ros2 bag play`.

    robot-dynamics replay run.mcap --rate 0.5 --clock --remap /joint_states:=/robot/joint_states

The messages go out as recorded, byte for byte (rclpy publishes the bag's CDR as it is), at
    wall time = start + (log time − first log time) / rate,
on publishers with the recorded QoS (reliable and volatile when none is recorded). With --clock, /clock carries
the bag time that corresponds to now, at a fixed rate, so that nodes with use_sim_time follow the bag.
Ctrl-C or SIGTERM stops within one sleep, whatever the bag's timing.
"""

from __future__ import annotations

import importlib
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from robot_dynamics.bags.bagfile import BagError, BagReader
from robot_dynamics.bags.session import tool_node
from robot_dynamics.bags.signals import GracefulStop

DEFAULT_TOPIC = "/joint_states"
NODE_NAME = "robot_dynamics_replay"
MIN_DEPTH = 100  # publisher history: enough for a reliable subscriber that falls behind for a moment
WAIT_POLL = 0.05  # s between checks for subscribers
# A publisher sees a subscriber before that subscriber has matched the publisher back; a reliable message written in
# between is lost. Wait this long after the last subscriber appeared (seen here: the first message lost otherwise).
MATCH_SETTLE = 0.3  # s
ACK_TIMEOUT = 2.0  # s: how long the last messages may take to be acknowledged before the player gives up
EXIT_NOTHING = 1  # finished, but nothing was published (the tools' exit codes: robot-dynamics --help)
EXIT_INTERRUPTED = 130
_NS = 1_000_000_000


@dataclass(frozen=True)
class ReplayOptions:
    bag: Path
    topics: tuple[str, ...] = (DEFAULT_TOPIC,)
    rate: float = 1.0
    loop: bool = False
    start: float = 0.0  # s of the bag to skip
    clock_hz: float | None = None
    remaps: dict[str, str] = field(default_factory=dict)
    wait_for_subscribers: float = 0.0
    delay: float = 0.0


@dataclass
class ReplayReport:
    published: int = 0
    loops: int = 0
    seconds: float = 0.0
    stopped: bool = False
    silent: list[str] = field(default_factory=list)  # topics of which nothing was published


def message_class(msgtype: str) -> Any:
    """The rclpy message class of 'pkg/msg/Name'; BagError if its Python package is not installed."""
    package, _, name = msgtype.rpartition("/")
    module = package.replace("/", ".")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError):
        raise BagError(f"cannot publish {msgtype}: its Python message module {module} is not installed") from None


def rclpy_qos(recorded: Sequence[Any]) -> Any:
    """A publisher QoS from the bag's recorded offered profiles (rosbags' Qos): their reliability and durability."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliability, durability, depth = ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE, MIN_DEPTH
    if recorded:
        qos = recorded[0]
        if qos.reliability.value in (ReliabilityPolicy.RELIABLE.value, ReliabilityPolicy.BEST_EFFORT.value):
            reliability = ReliabilityPolicy(qos.reliability.value)
        if qos.durability.value in (DurabilityPolicy.VOLATILE.value, DurabilityPolicy.TRANSIENT_LOCAL.value):
            durability = DurabilityPolicy(qos.durability.value)
        depth = max(int(qos.depth), MIN_DEPTH)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=reliability, durability=durability)


class Timeline:
    """Bag time ↔ wall time for one pass through the bag: wall = wall0 + (bag − bag0) / rate."""

    def __init__(self, bag0_ns: int, rate: float) -> None:
        self.bag0_ns = bag0_ns
        self.rate = rate
        self.wall0 = time.monotonic()

    def wall(self, bag_ns: int) -> float:
        return self.wall0 + (bag_ns - self.bag0_ns) / _NS / self.rate

    def bag_now(self) -> int:
        return self.bag0_ns + int((time.monotonic() - self.wall0) * self.rate * _NS)


class ClockPublisher:
    """/clock at a fixed wall rate, carrying the timeline's bag time (never going back within a pass)."""

    def __init__(self, node: Any, hz: float) -> None:
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock

        self._msg = Clock()
        self._publisher = node.create_publisher(
            Clock, "/clock", QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        )
        self.period = 1.0 / hz
        self.next = time.monotonic()

    def tick(self, timeline: Timeline) -> None:
        now = time.monotonic()
        if now < self.next:
            return
        ns = timeline.bag_now()
        self._msg.clock.sec, self._msg.clock.nanosec = divmod(ns, _NS)
        self._publisher.publish(self._msg)
        self.next = max(self.next + self.period, now)


class Player:
    """Publishes one bag's topics; `play` makes one pass through it."""

    def __init__(self, node: Any, reader: BagReader, options: ReplayOptions) -> None:
        self.node = node
        self.reader = reader
        self.options = options
        self.connections = [c for topic in options.topics for c in reader.connections(topic)]
        self.publishers: dict[int, Any] = {}
        by_topic: dict[str, Any] = {}
        for c in self.connections:
            if c.topic not in by_topic:
                name = options.remaps.get(c.topic, c.topic)
                by_topic[c.topic] = node.create_publisher(
                    message_class(c.msgtype), name, rclpy_qos(c.ext.offered_qos_profiles)
                )
            self.publishers[c.id] = by_topic[c.topic]
        self.by_topic = by_topic
        self.clock = ClockPublisher(node, options.clock_hz) if options.clock_hz else None
        self.start_ns = reader.start_ns + int(round(options.start * _NS))
        self.published_on: set[str] = set()

    def wait_for_subscribers(self, stop: GracefulStop) -> bool:
        """Until every topic has a subscriber, or the timeout; False if some had none."""
        deadline = time.monotonic() + self.options.wait_for_subscribers
        while not stop.requested:
            if all(p.get_subscription_count() > 0 for p in self.by_topic.values()):
                stop.wait(MATCH_SETTLE)
                return True
            if time.monotonic() >= deadline:
                return False
            stop.wait(WAIT_POLL)
        return False

    def wait_for_acks(self) -> None:
        """Until reliable subscribers have acknowledged everything published (at most ACK_TIMEOUT per topic).

        Without this the last messages are lost now and then: the process ends while they are still in flight.
        """
        from rclpy.duration import Duration

        for publisher in self.by_topic.values():
            publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))

    def play(self, stop: GracefulStop, report: ReplayReport) -> None:
        timeline = Timeline(self.start_ns, self.options.rate)
        for connection, log_ns, data in self.reader.messages(self.connections, self.start_ns):
            if not self._sleep_until(timeline.wall(log_ns), timeline, stop):
                return
            self.publishers[connection.id].publish(bytes(data))
            report.published += 1
            self.published_on.add(connection.topic)

    def _sleep_until(self, target: float, timeline: Timeline, stop: GracefulStop) -> bool:
        """Sleep (publishing /clock meanwhile) until the monotonic time `target`; False on a stop request."""
        while True:
            if self.clock is not None:
                self.clock.tick(timeline)
            now = time.monotonic()
            if now >= target:
                return not stop.requested
            wake = target if self.clock is None else min(target, self.clock.next)
            if stop.wait(max(wake - now, 0.0)):
                return False


def replay(options: ReplayOptions, stream: Any = None) -> ReplayReport:
    """Run `replay` until the end of the bag (or forever with loop), or a stop signal."""
    stream = sys.stdout if stream is None else stream
    report = ReplayReport()
    with BagReader(options.bag) as reader, GracefulStop() as stop, tool_node(NODE_NAME, spin=False) as (node, _):
        player = Player(node, reader, options)
        if options.wait_for_subscribers > 0 and not player.wait_for_subscribers(stop) and not stop.requested:
            missing = [t for t, p in player.by_topic.items() if p.get_subscription_count() == 0]
            print(
                f"replay: no subscriber on {', '.join(missing)} after {options.wait_for_subscribers:g} s; "
                "starting anyway",
                file=sys.stderr,
            )
        if options.delay > 0:
            stop.wait(options.delay)
        t0 = time.monotonic()
        while not stop.requested:
            before = report.published
            player.play(stop, report)
            report.loops += 1
            if not options.loop or report.published == before:  # an empty pass would loop without end
                break
        player.wait_for_acks()
        report.seconds = time.monotonic() - t0
        report.stopped = stop.requested
        report.silent = [] if report.stopped else [t for t in player.by_topic if t not in player.published_on]
    topics = ", ".join(options.remaps.get(t, t) for t in options.topics)
    how = "stopped after" if report.stopped else "published"
    print(
        f"replay: {how} {report.published} messages on {topics} in {report.seconds:.2f} s"
        + (f" ({report.loops} passes)" if options.loop else ""),
        file=stream,
        flush=True,
    )
    for topic in report.silent:
        print(
            f"replay: warning: {topic} had no message to publish"
            + (f" after --start {options.start:g} s" if options.start else ""),
            file=sys.stderr,
            flush=True,
        )
    if report.published == 0 and not report.stopped:
        print("replay: warning: nothing was published", file=sys.stderr, flush=True)
    return report


def run(args: Any) -> int:
    """The `replay` subcommand."""
    options = ReplayOptions(
        bag=Path(args.bag),
        topics=tuple(args.topic or (DEFAULT_TOPIC,)),
        rate=args.rate,
        loop=args.loop,
        start=args.start,
        clock_hz=args.clock,
        remaps=dict(args.remap),
        wait_for_subscribers=args.wait_for_subscribers,
        delay=args.delay,
    )
    report = replay(options)
    if report.stopped and not options.loop:
        return EXIT_INTERRUPTED  # stopped before the end of the bag
    return EXIT_NOTHING if report.published == 0 else 0


__all__ = ["ReplayOptions", "ReplayReport", "message_class", "replay", "run"]
