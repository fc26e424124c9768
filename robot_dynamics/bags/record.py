"""`robot-dynamics record`: topics of any type into a new rosbag2 until Ctrl-C, like `ros2 bag record`.

    robot-dynamics record -o run_outputs /effort_commands /inverse_dynamics/torques /inverse_dynamics/gravity

Messages are taken as serialized CDR (no deserialisation) and logged at their receive time. A topic that does not
exist yet is subscribed when it appears, with a QoS that matches its publishers (reliable only if all of them are,
transient local only if all of them are), and their offered profiles go into the bag's metadata. On Ctrl-C or
SIGTERM the recorder stops subscribing new topics, takes every message that has already arrived, and only then
closes the bag: what was received is in it, and the bag is finished (indexes and metadata.yaml written).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from robot_dynamics.bags.bagfile import BagError, BagWriter, qos_from_rclpy
from robot_dynamics.bags.replay import message_class
from robot_dynamics.bags.session import tool_node
from robot_dynamics.bags.signals import GracefulStop

NODE_NAME = "robot_dynamics_record"
DISCOVERY_PERIOD = 0.2  # s between looks at the graph for topics not subscribed yet
SPIN_TIMEOUT = 0.05  # s: how long one spin may block, so that a stop is seen promptly
DRAIN_QUIET_SPINS = 3  # after a stop, spins in a row with nothing taken before the bag is closed
DRAIN_LIMIT = 5.0  # s: the longest a drain may take (a publisher that never stops)
SUBSCRIPTION_DEPTH = 1000
HIDDEN = ("/rosout", "/parameter_events")
EXIT_NOTHING = 1  # finished, but nothing was recorded (the tools' exit codes: robot-dynamics --help)


@dataclass(frozen=True)
class RecordOptions:
    output: Path
    topics: tuple[str, ...] = ()
    all_topics: bool = False
    storage: str = "mcap"
    duration: float | None = None


@dataclass
class Recorded:
    """One subscribed topic."""

    connection: Any
    subscription: Any
    count: int = 0


@dataclass
class RecordReport:
    topics: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def total(self) -> int:
        return sum(self.topics.values())


def subscription_qos(publishers: Sequence[Any]) -> Any:
    """The QoS that receives from every publisher: reliable / transient local only if all of them offer it."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    profiles = [p.qos_profile for p in publishers]
    reliable = bool(profiles) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
    latched = bool(profiles) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=SUBSCRIPTION_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


class Recorder:
    """Subscribes the wanted topics as they appear and writes every message it takes."""

    def __init__(self, node: Any, writer: BagWriter, options: RecordOptions, log: Any = sys.stderr) -> None:
        self.node = node
        self.writer = writer
        self.options = options
        self.log = log
        self.recorded: dict[str, Recorded] = {}
        self.taken = 0
        self._refused: set[str] = set()

    def wanted(self, topic: str) -> bool:
        if self.options.all_topics:
            return topic not in HIDDEN
        return topic in self.options.topics

    def discover(self) -> None:
        """Subscribe every wanted topic that has publishers now and is not subscribed yet."""
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self.recorded or topic in self._refused or not self.wanted(topic):
                continue
            publishers = self.node.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            self._subscribe(topic, types[0], publishers)
            if len(types) > 1:
                print(f"record: {topic} has several types {types}; recording {types[0]}", file=self.log, flush=True)

    def _subscribe(self, topic: str, msgtype: str, publishers: Sequence[Any]) -> None:
        try:
            cls = message_class(msgtype)
            offered = [qos_from_rclpy(p.qos_profile) for p in publishers]
            connection = self.writer.add_topic(topic, msgtype, qos=offered)
        except BagError as exc:
            self._refused.add(topic)
            print(f"record: not recording {topic}: {exc}", file=self.log, flush=True)
            return

        def taken(data: bytes, info: Any) -> None:
            self._write(topic, data, info)

        subscription = self.node.create_subscription(cls, topic, taken, subscription_qos(publishers), raw=True)
        self.recorded[topic] = Recorded(connection, subscription)
        print(f"record: recording {topic} ({msgtype})", file=self.log, flush=True)

    def _write(self, topic: str, data: bytes, info: Any) -> None:
        received = info.get("received_timestamp", 0) if isinstance(info, dict) else 0
        entry = self.recorded[topic]
        self.writer.write(entry.connection, received if received > 0 else time.time_ns(), data)
        entry.count += 1
        self.taken += 1


def _drain(executor: Any, recorder: Recorder) -> None:
    """Take what has arrived already: spin until a few spins in a row take nothing (or DRAIN_LIMIT)."""
    deadline = time.monotonic() + DRAIN_LIMIT
    quiet = 0
    while quiet < DRAIN_QUIET_SPINS and time.monotonic() < deadline:
        before = recorder.taken
        executor.spin_once(timeout_sec=SPIN_TIMEOUT)
        quiet = quiet + 1 if recorder.taken == before else 0


def record(options: RecordOptions, stream: Any = None) -> RecordReport:
    """Record until a stop signal (or --duration); the bag is closed before this returns."""
    stream = sys.stdout if stream is None else stream
    if not options.topics and not options.all_topics:
        raise BagError("nothing to record: name the topics, or give --all")
    report = RecordReport()
    with (
        GracefulStop() as stop,
        tool_node(NODE_NAME) as (node, executor),
        BagWriter(options.output, options.storage, bulk=False) as writer,
    ):
        recorder = Recorder(node, writer, options)
        t0 = time.monotonic()
        end = t0 + options.duration if options.duration else float("inf")
        next_look = t0
        print(f"record: writing {options.output} ({options.storage}); Ctrl-C stops", file=sys.stderr, flush=True)
        while not stop.requested and time.monotonic() < end:
            if time.monotonic() >= next_look:
                recorder.discover()
                next_look = time.monotonic() + DISCOVERY_PERIOD
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
        _drain(executor, recorder)
        for entry in recorder.recorded.values():
            node.destroy_subscription(entry.subscription)
        report.topics = {topic: entry.count for topic, entry in recorder.recorded.items()}
        report.seconds = time.monotonic() - t0
    counts = ", ".join(f"{topic} {n}" for topic, n in sorted(report.topics.items())) or "no topics"
    print(
        f"record: wrote {report.total} messages to {options.output} in {report.seconds:.1f} s ({counts})",
        file=stream,
        flush=True,
    )
    for warning in record_warnings(options, report):
        print(f"record: warning: {warning}", file=sys.stderr, flush=True)
    return report


def record_warnings(options: RecordOptions, report: RecordReport) -> list[str]:
    """What the user should hear about a recording that missed something (a silent empty bag helps no one)."""
    never = [t for t in options.topics if t not in report.topics]
    quiet = [t for t, n in sorted(report.topics.items()) if n == 0]
    out = [f"{t} never appeared: nothing was recorded from it" for t in never]
    out += [f"{t} appeared but published nothing while recording" for t in quiet]
    if report.total == 0:
        out.append("nothing was recorded" + ("" if options.topics else " (no topic appeared)"))
    return out


def run(args: Any) -> int:
    """The `record` subcommand."""
    topics = tuple(t if t.startswith("/") else f"/{t}" for t in args.topics)  # the graph lists absolute names
    options = RecordOptions(
        output=Path(args.output), topics=topics, all_topics=args.all, storage=args.storage, duration=args.duration
    )
    report = record(options)
    return EXIT_NOTHING if report.total == 0 else 0


__all__ = ["RecordOptions", "RecordReport", "Recorder", "record", "run", "subscription_qos"]
