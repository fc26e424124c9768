"""`robot-dynamics process`: every JointState of a bag through the node's pipeline, offline and in batches.

    robot-dynamics process run.mcap --model panda.urdf --tip-link panda_hand -o run_torques --csv run.csv --plot run.png

The output bag has the topics and types the node publishes (effort_commands, <node>/torques, <node>/inertia,
<node>/coriolis, <node>/gravity, and friction, external, mass_matrix when configured), each message stamped with
its input's stamp and logged at its input's log time, so that a tool that reads a recording of the node reads
this too. The node's configuration is given the way the node takes it — `--params` with the node's parameters
file — and/or by the flags, which win (`ros.parameters.configure`, as the node); the model, the checks, q̈ and the
clamping are the node's own pipeline (`FeedforwardPipeline.evaluate_batch`), so the numbers and the reasons for
rejecting a message are the node's.

Messages are read, decoded, evaluated and written a batch at a time, so memory stays flat on long bags and a
Ctrl-C stops at a batch boundary: the output is then finished and holds what was done. A second Ctrl-C, an error,
or a run in which no message could be processed leaves no output at all. The output is written next to its final
place and moved there only when it is complete, so a bag at OUT is never a broken one.
"""

from __future__ import annotations

import math
import queue
import sys
import threading
import time
from contextlib import closing
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.bags.bagfile import BagError, BagReader, BagWriter, qos_profile
from robot_dynamics.cdr.decode import decode_jointstates
from robot_dynamics.cdr.encode import stamp_column
from robot_dynamics.feedforward.checks import Tally
from robot_dynamics.feedforward.outputs import JOINT_STATE, Encoder, Output
from robot_dynamics.feedforward.pipeline import BatchEvaluation, FeedforwardPipeline
from robot_dynamics.bags.signals import GracefulStop
from robot_dynamics.bags.sinks import CsvSink, PlotData, Progress, StagedPath
from robot_dynamics.files import writable_path
from robot_dynamics.errors import ModelError

DEFAULT_TOPIC = "/joint_states"
DEFAULT_NODE = "/inverse_dynamics"
BATCH_SIZE = 16384  # messages per batch: large enough for the bulk paths, small enough for a prompt Ctrl-C
READ_AHEAD = 2  # batches read ahead of the one being processed
EXIT_INTERRUPTED = 130

Rows = NDArray[np.uint8]


# ---------------------------------------------------------------------------------------------- the node's configuration
@dataclass(frozen=True)
class NodeOptions:
    """How the node would be configured: its parameters file, and flags that override it (None: not given)."""

    model: str | None = None
    params: Path | None = None
    base_link: str | None = None
    tip_link: str | None = None
    acceleration_source: str | None = None
    cutoff_hz: float | None = None
    mass_matrix: bool | None = None
    clamp: bool | None = None
    node: str = DEFAULT_NODE
    strict_inertia: bool | None = None
    drive_file: str | None = None

    def overrides(self) -> dict[str, Any]:
        """Parameter name → value for the flags that were given."""
        out: dict[str, Any] = {}
        if self.model is not None:
            out.update(model_file=self.model, robot_description="")
        for name, value in (
            ("base_link", self.base_link),
            ("tip_link", self.tip_link),
            ("acceleration_source", self.acceleration_source),
            ("differentiation.cutoff_frequency", self.cutoff_hz),
            ("publish_mass_matrix", self.mass_matrix),
            ("clamp_to_effort_limits", self.clamp),
            ("strict_inertia", self.strict_inertia),
            ("drive_file", self.drive_file),
        ):
            if value is not None:
                out[name] = value
        return out


@dataclass(frozen=True)
class OutputTopic:
    """One of the node's outputs as the node `node` would publish it: the resolved name and its offered QoS."""

    name: str
    output: Output
    depth: int
    reliability: str


@dataclass(frozen=True)
class NodeSetup:
    """The node's pipeline as the parameters make it, its output topics, and notes for the user."""

    pipeline: FeedforwardPipeline
    topics: tuple[OutputTopic, ...]
    publish_mass_matrix: bool
    notes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()  # the model's, as the node logs them at start-up


def node_setup(options: NodeOptions) -> NodeSetup:
    """The model, the pipeline and the outputs exactly as the node makes them at start-up (ros.parameters)."""
    from robot_dynamics.ros.model_file import load_configured_model
    from robot_dynamics.ros.parameters import configure, offered_qos, read_params_file, unknown

    given: dict[str, Any] = {}
    notes = []
    if options.params is not None:
        given = read_params_file(options.params, options.node)
        strays = unknown(given)  # as the node says: a typo in a params file would otherwise be silently ignored
        if strays:
            notes.append(f"unknown parameter(s) ignored: {', '.join(strays)}")
    given.update(options.overrides())
    config = configure(given)
    if config.model_from_topic:
        raise ModelError("no model: give --model FILE, or model_file / robot_description in the --params file")
    loaded = load_configured_model(config)
    model = config.applied_to(loaded)
    try:
        pipeline = FeedforwardPipeline(model, config.joints or (), config.settings())
    except ValueError as exc:
        raise ModelError(f"parameter {exc}") from None
    if config.max_input_age > 0:
        notes.append("max_input_age is ignored offline: it compares stamps with the node's clock")
    if config.terms_decimation > 1:
        notes.append("terms_decimation is ignored offline: every input's terms are written")
    topics = []
    for output in pipeline.outputs(config.publish_mass_matrix, live=False):
        name = resolve_topic(output.topic, options.node)
        topics.append(OutputTopic(name, output, *offered_qos(given, name)))
    return NodeSetup(pipeline, tuple(topics), config.publish_mass_matrix, tuple(notes), loaded.warnings)


def fully_qualified(node: str) -> str:
    """'/inverse_dynamics' for 'inverse_dynamics' (a node in the root namespace), '/ns/name' as it is."""
    return "/" + node.strip("/")


def resolve_topic(name: str, node: str) -> str:
    """A node-relative topic name as rcl resolves it for the node `node` (fully qualified): rclpy's expansion."""
    from rclpy.expand_topic_name import expand_topic_name

    namespace, _, node_name = fully_qualified(node).rpartition("/")
    return expand_topic_name(name, node_name, namespace or "/")


# ---------------------------------------------------------------------------------------------- reading in batches
@dataclass(frozen=True)
class Batch:
    """Raw messages read from the bag: log times and CDR."""

    log_ns: NDArray[np.int64]
    datas: list[bytes]


def batches(reader: BagReader, connections: Sequence[Any], size: int = BATCH_SIZE) -> Iterator[Batch]:
    """The topic's messages, `size` at a time, in log-time order, read ahead in a thread (see `read_ahead`)."""
    def read() -> Iterator[Batch]:
        for chunk in reader.batches(connections, size):
            _, log_ns, datas = zip(*chunk)
            yield Batch(np.fromiter(log_ns, dtype=np.int64, count=len(chunk)), list(datas))

    return read_ahead(read())


class _Failed:
    def __init__(self, error: BaseException) -> None:
        self.error = error


_END = object()


def read_ahead(items: Iterator[Any], depth: int = READ_AHEAD) -> Iterator[Any]:
    """`items`, produced by a thread up to `depth` ahead of the consumer.

    Reading a bag is Python (rosbags parses every record) and holds the GIL, but much of the rest of a batch
    — numpy copies, file writes — does not: with the next batch read meanwhile, the two overlap on two cores.
    An error in the thread is raised here; closing this generator stops the thread before it returns.
    """
    out: queue.Queue[Any] = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def put(item: Any) -> bool:
        while not stop.is_set():
            try:
                out.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def work() -> None:
        try:
            for item in items:
                if not put(item):
                    return
            put(_END)
        except BaseException as exc:  # noqa: BLE001 - handed to the consumer, which raises it
            put(_Failed(exc))

    thread = threading.Thread(target=work, name="bag-read-ahead", daemon=True)
    thread.start()
    try:
        while True:
            item = out.get()
            if item is _END:
                return
            if isinstance(item, _Failed):
                raise item.error
            yield item
    finally:
        stop.set()
        thread.join()


def read_and_decode(bag: Path, topic: str = DEFAULT_TOPIC, size: int = BATCH_SIZE) -> int:
    """Only read and decode the topic (the benchmark's baseline: the same code as `process` up to the model)."""
    count = 0
    with BagReader(bag) as reader:
        with closing(batches(reader, reader.connections(topic, JOINT_STATE), size)) as stream:
            for batch in stream:
                count += decode_jointstates(batch.datas).count
    return count


# ---------------------------------------------------------------------------------------------- the command
@dataclass(frozen=True)
class ProcessOptions:
    bag: Path
    output: Path
    topic: str = DEFAULT_TOPIC
    storage: str = "mcap"  # Jazzy's default, and the faster one to write (README, benchmarks)
    csv: Path | None = None
    plot: Path | None = None
    progress: bool | None = None  # None: when stderr is a terminal
    batch_size: int = BATCH_SIZE


@dataclass
class Report:
    """What a run did."""

    read: int = 0
    processed: int = 0
    written: int = 0
    rejected_summary: str = ""
    rejected: int = 0
    clamped_messages: int = 0
    interrupted: bool = False
    seconds: float = 0.0
    storage: str = ""
    write_mode: str = ""
    topics: list[str] = field(default_factory=list)


@dataclass
class Outputs:
    """Where a run's results go: the output bag's connections, and the optional CSV and plot."""

    writer: BagWriter
    connections: list[Any]
    topics: Sequence[OutputTopic]
    encoder: Encoder
    csv: CsvSink | None = None
    plot: PlotData | None = None

    def add(self, result: BatchEvaluation, log_ns: NDArray[np.int64]) -> None:
        for part in result.runs():
            stamps = stamp_column(part.stamp_ns)  # one column for every topic of the run
            encoded = [self.encoder.many(t.output, part, stamps) for t in self.topics]
            self.writer.write_block(self.connections, log_ns[part.index], encoded)
        if self.csv is not None:
            self.csv.write(result, log_ns)
        if self.plot is not None:
            self.plot.add(result)


def _run_batches(reader: BagReader, connections: Sequence[Any], setup: NodeSetup, outputs: Outputs,
                 options: ProcessOptions, total: int, report: Report, stop: GracefulStop) -> None:
    """Read, evaluate and write batch by batch until the end of the topic or a stop request."""
    progress = Progress(total, sys.stderr.isatty() if options.progress is None else options.progress)
    tally = Tally()
    with closing(batches(reader, connections, options.batch_size)) as incoming:
        for batch in incoming:
            decoded = decode_jointstates(batch.datas)
            result = setup.pipeline.evaluate_batch(decoded, tally, mass_matrix=setup.publish_mass_matrix)
            outputs.add(result, batch.log_ns)
            report.clamped_messages += int(result.clamped.any(axis=1).sum())
            report.read += len(batch.datas)
            report.processed += result.count
            progress.update(len(batch.datas))
            if stop.requested:
                report.interrupted = True
                break
    progress.finish()
    report.rejected, report.rejected_summary = tally.total, tally.summary()
    if report.processed == 0:
        raise BagError(f"none of the {report.read} messages on {options.topic} could be processed: "
                       f"{report.rejected_summary}")


def process(options: ProcessOptions, node: NodeOptions, *, stream: IO[str] | None = None) -> Report:
    """Run `process`; raises ModelError (BagError) for anything that makes the whole run impossible."""
    stream = sys.stdout if stream is None else stream
    for path, what in ((options.csv, "CSV"), (options.plot, "plot")):
        if path is not None:
            writable_path(path, what)
    setup = node_setup(node)
    for note in setup.notes:
        print(f"note: {note}", file=sys.stderr)
    for warning in setup.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    joint_names = list(setup.pipeline.joint_names)
    terms = [t.output.quantity for t in setup.topics if t.output.is_term]
    report = Report(topics=[t.name for t in setup.topics])
    t0 = time.perf_counter()
    # The handlers go in before the staged output exists: a Ctrl-C while it is being created must not leave it behind.
    stop = GracefulStop("stopping after this batch (Ctrl-C again to abandon the output)")
    with stop, BagReader(options.bag) as reader:
        connections = reader.connections(options.topic, JOINT_STATE)
        total = sum(c.msgcount for c in connections)
        if total == 0:
            raise BagError(f"topic {options.topic} in {options.bag} has no messages")
        report.storage = options.storage
        staged = StagedPath(options.output)
        csv: CsvSink | None = None
        try:
            csv = CsvSink(options.csv, joint_names, terms) if options.csv is not None else None
            with BagWriter(staged.path, report.storage) as writer:
                report.write_mode = writer.bulk
                connections_out = [writer.add_topic(t.name, t.output.msgtype, qos=[qos_profile(depth=t.depth, reliability=t.reliability)])
                                   for t in setup.topics]
                outputs = Outputs(writer, connections_out, setup.topics, Encoder(joint_names), csv,
                                  PlotData() if options.plot is not None else None)
                _run_batches(reader, connections, setup, outputs, options, total, report, stop)
                report.written = writer.count
            if outputs.plot is not None and options.plot is not None:  # before the commits: a failure leaves nothing
                outputs.plot.write(options.plot, joint_names, f"{setup.pipeline.model.describe()}\n{options.bag}")
            staged.commit()
            if csv is not None:
                csv.commit()
        except BaseException:
            staged.discard()
            if csv is not None:
                csv.discard()
            raise
    report.seconds = time.perf_counter() - t0
    _print_report(report, options, stream)
    return report


def _print_report(report: Report, options: ProcessOptions, stream: IO[str]) -> None:
    rate = report.read / report.seconds if report.seconds > 0 else math.inf
    lead = "interrupted: " if report.interrupted else ""
    print(
        f"{lead}processed {report.processed} of {report.read} messages on {options.topic} in {report.seconds:.2f} s "
        f"({rate:,.0f} msg/s) → {options.output} ({report.storage}, {len(report.topics)} topics, {report.written} messages)",
        file=stream,
    )
    if report.rejected:
        print(f"rejected {report.rejected}: {report.rejected_summary}", file=stream)
    if report.clamped_messages:
        print(f"clamped to the effort limits: {report.clamped_messages} messages", file=stream)
    for path in (options.csv, options.plot):
        if path is not None:
            print(f"wrote {path}", file=stream)


def run(args: Any) -> int:
    """The `process` subcommand."""
    node = NodeOptions(
        model=args.model, params=Path(args.params) if args.params else None, base_link=args.base_link, tip_link=args.tip_link,
        acceleration_source=args.acceleration_source, cutoff_hz=args.cutoff, mass_matrix=True if args.mass_matrix else None,
        clamp=False if args.no_clamp else None, node=fully_qualified(args.node),
        strict_inertia=True if getattr(args, "strict_inertia", False) else None,
        drive_file=getattr(args, "drive_file", None),
    )
    options = ProcessOptions(
        bag=Path(args.bag), output=Path(args.output), topic=args.topic, storage=args.storage or "mcap",
        csv=Path(args.csv) if args.csv else None, plot=Path(args.plot) if args.plot else None,
        progress=args.progress, batch_size=max(1, args.batch_size),
    )
    report = process(options, node)
    return EXIT_INTERRUPTED if report.interrupted else 0


__all__ = [
    "NodeOptions",
    "NodeSetup",
    "OutputTopic",
    "ProcessOptions",
    "Report",
    "batches",
    "node_setup",
    "process",
    "read_and_decode",
    "resolve_topic",
    "run",
]
