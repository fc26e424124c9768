"""`robot-dynamics process`: every JointState of a bag through the node's pipeline, offline and in batches.

    robot-dynamics process run.mcap --model panda.urdf --tip-link panda_hand -o run_torques --csv run.csv --plot run.png

The output bag has the topics and types the node publishes (effort_commands, <node>/torques, <node>/inertia,
<node>/coriolis, <node>/gravity, and friction, external, mass_matrix when configured), each message stamped with
its input's stamp and logged at its input's log time, so that a tool that reads a recording of the node reads
this too. The node's configuration is given the way the node takes it — `--params` with the node's parameters
file — and/or by the flags, which win; the model, the validation, q̈ and the clamping are the node's own code
(see batch.py), so the numbers and the reasons for skipping a message are the node's.

Messages are read, decoded, evaluated and written a batch at a time, so memory stays flat on long bags and a
Ctrl-C stops at a batch boundary: the output is then finished and holds what was done. A second Ctrl-C, an error,
or a run in which no message could be processed leaves no output at all. The output is written next to its final
place and moved there only when it is complete, so a bag at OUT is never a broken one.
"""

from __future__ import annotations

import math
import os
import queue
import shutil
import sys
import tempfile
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
from robot_dynamics.bags.batch import BatchEvaluator, BatchResult
from robot_dynamics.ros.jointstate_cdr import Dimension, Encoded, decode_jointstates, float64_multiarrays, jointstates, stamp_column
from robot_dynamics.bags.signals import GracefulStop
from robot_dynamics.files import writable_path
from robot_dynamics.errors import ModelError
from robot_dynamics.model import Terms

JOINT_STATE = "sensor_msgs/msg/JointState"
FLOAT64_MULTI_ARRAY = "std_msgs/msg/Float64MultiArray"
DEFAULT_TOPIC = "/joint_states"
DEFAULT_NODE = "/inverse_dynamics"
BATCH_SIZE = 16384  # messages per batch: large enough for the bulk paths, small enough for a prompt Ctrl-C
READ_AHEAD = 2  # batches read ahead of the one being processed
EXIT_INTERRUPTED = 130
NODE_ONLY_PARAMETERS = ("use_sim_time", "start_type_description_service")  # rclpy's own: nothing to do offline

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
        ):
            if value is not None:
                out[name] = value
        return out


@dataclass(frozen=True)
class NodeSetup:
    """The node's pipeline as the parameters make it, and what the outputs need to know."""

    pipeline: Any  # FeedforwardPipeline
    publish_mass_matrix: bool
    output_depth: int
    output_reliability: str
    notes: tuple[str, ...] = ()


def read_params_file(path: Path, node: str) -> dict[str, Any]:
    """The parameters a ROS 2 params file gives the node `node` (fully qualified), nested keys joined with '.'.

    Sections apply as rcl applies them, later ones winning: /**, /**/<name>, <name>, the fully qualified name.
    """
    import yaml

    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ModelError(f"cannot read the parameters file {path}: {' '.join(str(exc).split())}") from None
    if not isinstance(data, dict):
        raise ModelError(f"{path} is not a ROS 2 parameters file (no '<node>: ros__parameters:' section)")
    name = node.rsplit("/", 1)[-1]
    sections = ("/**", f"/**/{name}", name, node.lstrip("/"), node)
    values: dict[str, Any] = {}
    found = False
    for key in dict.fromkeys(sections):
        section = data.get(key)
        if isinstance(section, dict) and isinstance(section.get("ros__parameters"), dict):
            values.update(_flatten(section["ros__parameters"]))
            found = True
    if not found:
        raise ModelError(f"{path} has no parameters for node {node} (sections: {', '.join(map(str, data))})")
    return values


def _flatten(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


def node_setup(options: NodeOptions) -> NodeSetup:
    """Load the model and build the pipeline exactly as the node does at start-up (parameters.py, conversions.py)."""
    from rclpy.parameter import Parameter

    from robot_dynamics.ros.conversions import FeedforwardPipeline
    from robot_dynamics.ros.parameters import (
        RUNTIME_SPECS,
        STARTUP_SPECS,
        RuntimeConfig,
        apply_to_model,
        load_configured_model,
        startup_config,
    )

    values = {s.name: None if isinstance(s.default, Parameter.Type) else s.default for s in STARTUP_SPECS + RUNTIME_SPECS}
    notes = []
    if options.params is not None:
        given = read_params_file(options.params, options.node)
        # As the node does: a typo in a params file would otherwise be silently ignored.
        unknown = sorted(k for k in given if k not in values and k not in NODE_ONLY_PARAMETERS and not k.startswith("qos_overrides."))
        if unknown:
            notes.append(f"unknown parameter(s) ignored: {', '.join(unknown)}")
        values.update(given)
    values.update(options.overrides())
    startup = startup_config(values)
    if startup.model_from_topic:
        raise ModelError("no model: give --model FILE, or model_file / robot_description in the --params file")
    runtime = RuntimeConfig.from_values({s.name: values[s.name] for s in RUNTIME_SPECS})
    model = load_configured_model(startup)
    try:
        model = apply_to_model(model, runtime)
        pipeline = FeedforwardPipeline(model, startup.joints, runtime.settings())
    except ValueError as exc:  # a ModelError is a ValueError too: both name the parameter
        raise ModelError(f"parameter {exc}") from None
    if runtime.max_input_age > 0:
        notes.append("max_input_age is ignored offline: it compares stamps with the node's clock")
    if runtime.terms_decimation > 1:
        notes.append("terms_decimation is ignored offline: every input's terms are written")
    return NodeSetup(pipeline, startup.publish_mass_matrix, startup.output_qos.depth, startup.output_qos.reliability, tuple(notes))


# ---------------------------------------------------------------------------------------------- output topics
@dataclass(frozen=True)
class OutputTopic:
    """One of the node's output topics: its resolved name, type, and which quantity it carries."""

    name: str
    msgtype: str
    quantity: str  # 'effort_commands', 'torques', a term name, or 'mass_matrix'


def fully_qualified(node: str) -> str:
    """'/inverse_dynamics' for 'inverse_dynamics' (a node in the root namespace), '/ns/name' as it is."""
    return "/" + node.strip("/")


def resolve_topic(name: str, node: str) -> str:
    """A node-relative topic name as rcl resolves it for the node `node` (fully qualified)."""
    node = fully_qualified(node)
    if name.startswith("/"):
        return name
    if name.startswith("~/"):
        return f"{node.rstrip('/')}/{name[2:]}"
    namespace = node.rsplit("/", 1)[0]
    return f"{namespace}/{name}"


def output_topics(node: str, terms: Sequence[str], mass_matrix: bool) -> list[OutputTopic]:
    """The node's outputs in its publishing order: effort_commands, torques, the terms, the mass matrix."""
    from robot_dynamics.ros import conversions as conv

    topics = [
        OutputTopic(resolve_topic(conv.EFFORT_COMMANDS_TOPIC, node), FLOAT64_MULTI_ARRAY, "effort_commands"),
        OutputTopic(resolve_topic(conv.TORQUES_TOPIC, node), JOINT_STATE, "torques"),
    ]
    topics += [OutputTopic(resolve_topic(conv.TERM_TOPICS[t], node), JOINT_STATE, t) for t in terms]
    if mass_matrix:
        topics.append(OutputTopic(resolve_topic(conv.MASS_MATRIX_TOPIC, node), FLOAT64_MULTI_ARRAY, "mass_matrix"))
    return topics


def encode_outputs(result: BatchResult, rows: slice, topics: Sequence[OutputTopic], joint_names: Sequence[str]) -> list[Encoded]:
    """Every output message of the rows (one frame_id), per topic, as conversions.build_outputs makes them."""
    frame_id = result.frame_ids[int(result.layout[rows.start])]
    stamps = stamp_column(result.stamp_ns[rows])  # one column for every JointState topic
    out = []
    for topic in topics:
        q = topic.quantity
        if q == "effort_commands":
            out.append(float64_multiarrays(result.command[rows]))
        elif q == "torques":
            out.append(jointstates(stamps, joint_names, position=result.position[rows], velocity=result.velocity[rows],
                                   effort=result.command[rows], frame_id=frame_id))
        elif q == "mass_matrix":
            assert result.mass_matrix is not None
            n = len(joint_names)
            dims = (Dimension("rows", n, n * n), Dimension("cols", n, n))
            out.append(float64_multiarrays(result.mass_matrix[rows].reshape(-1, n * n), dims))
        else:
            out.append(jointstates(stamps, joint_names, effort=getattr(result.terms, q)[rows], frame_id=frame_id))
    return out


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


# ---------------------------------------------------------------------------------------------- outputs on disk
class StagedPath:
    """A file or bag written beside its final path and moved there on `commit`; removed if never committed."""

    def __init__(self, final: Path) -> None:
        self.final = Path(final)
        if self.final.exists():
            raise BagError(f"{self.final} exists already: choose another output or remove it")
        writable_path(self.final, "output")
        self._dir = Path(tempfile.mkdtemp(prefix=f".{self.final.name}.", suffix=".incomplete", dir=self.final.parent))
        self.path = self._dir / self.final.name  # same name: a bag names its storage file after its directory

    def commit(self) -> None:
        if self.final.exists():
            raise BagError(f"{self.final} appeared while processing: the result is left in {self.path}")
        os.replace(self.path, self.final)
        shutil.rmtree(self._dir, ignore_errors=True)

    def discard(self) -> None:
        shutil.rmtree(self._dir, ignore_errors=True)


class CsvSink:
    """One row per processed message: times, then each quantity for each joint (shortest exact float text)."""

    def __init__(self, path: Path, joint_names: Sequence[str], terms: Sequence[str]) -> None:
        self.staged = StagedPath(path)
        self.quantities = ("position", "velocity", "acceleration", "effort_command", *terms)
        header = ["bag_time_ns", "stamp_ns", "t"] + [f"{q}.{j}" for q in self.quantities for j in joint_names]
        self._file: IO[str] = open(self.staged.path, "w", newline="")
        self._file.write(",".join(header) + "\n")
        self._t0: int | None = None

    def write(self, result: BatchResult, log_ns: NDArray[np.int64]) -> None:
        if not result.count:
            return
        if self._t0 is None:
            self._t0 = int(result.stamp_ns[0])
        columns: dict[str, NDArray[np.float64]] = {
            "position": result.position, "velocity": result.velocity, "acceleration": result.acceleration,
            "effort_command": result.command,
        }
        values = np.hstack([columns[q] if q in columns else getattr(result.terms, q) for q in self.quantities]).tolist()
        t = ((result.stamp_ns - self._t0) / 1e9).tolist()
        lines = [
            f"{a},{b},{c!r}," + ",".join(map(repr, row))
            for a, b, c, row in zip(log_ns[result.index].tolist(), result.stamp_ns.tolist(), t, values)
        ]
        self._file.write("\n".join(lines) + "\n")

    def commit(self) -> None:
        self._file.close()
        self.staged.commit()

    def discard(self) -> None:
        self._file.close()
        self.staged.discard()


@dataclass
class PlotData:
    """What the plot needs, gathered batch by batch."""

    stamps: list[NDArray[np.int64]] = field(default_factory=list)
    positions: list[NDArray[np.float64]] = field(default_factory=list)
    terms: list[Terms] = field(default_factory=list)

    def add(self, result: BatchResult) -> None:
        if result.count:
            self.stamps.append(result.stamp_ns)
            self.positions.append(result.position)
            self.terms.append(result.terms)

    def write(self, path: Path, joint_names: Sequence[str], title: str) -> Path:
        from robot_dynamics.plots import plot_terms

        stamps = np.concatenate(self.stamps)
        t = (stamps - stamps[0]) / 1e9
        terms = Terms(*(np.concatenate([getattr(x, f) for x in self.terms]) for f in ("inertia", "coriolis", "gravity", "friction", "external")))
        staged = StagedPath(path)
        try:
            plot_terms(staged.path, t, terms, list(joint_names), q=np.concatenate(self.positions), title=title)
            staged.commit()
        except BaseException:
            staged.discard()
            raise
        return path


class Progress:
    """A one-line progress bar on a terminal (nothing otherwise)."""

    WIDTH = 30

    def __init__(self, total: int, enabled: bool, stream: IO[str] | None = None) -> None:
        self.total = max(total, 1)
        self.enabled = enabled
        self.stream = sys.stderr if stream is None else stream
        self.done = 0
        self._t0 = time.perf_counter()

    def update(self, count: int) -> None:
        self.done += count
        if not self.enabled:
            return
        fraction = min(self.done / self.total, 1.0)
        bar = "#" * int(fraction * self.WIDTH)
        rate = self.done / max(time.perf_counter() - self._t0, 1e-9)
        self.stream.write(f"\r[{bar:<{self.WIDTH}}] {fraction:6.1%}  {self.done}/{self.total} messages  {rate:,.0f} msg/s")
        self.stream.flush()

    def finish(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


# ---------------------------------------------------------------------------------------------- the command
@dataclass(frozen=True)
class ProcessOptions:
    bag: Path
    output: Path
    topic: str = DEFAULT_TOPIC
    storage: str = "mcap"  # Jazzy's default, and the fast one: sqlite3 costs ~3 µs per row inserted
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
    skipped_summary: str = ""
    skipped: int = 0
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
    topics: list[OutputTopic]
    joint_names: list[str]
    csv: CsvSink | None = None
    plot: PlotData | None = None

    def add(self, result: BatchResult, log_ns: NDArray[np.int64]) -> None:
        for rows in result.runs():
            self.writer.write_block(self.connections, log_ns[result.index[rows]], encode_outputs(result, rows, self.topics, self.joint_names))
        if self.csv is not None:
            self.csv.write(result, log_ns)
        if self.plot is not None:
            self.plot.add(result)


def _run_batches(reader: BagReader, connections: Sequence[Any], evaluator: BatchEvaluator, outputs: Outputs,
                 options: ProcessOptions, total: int, report: Report, stop: GracefulStop) -> None:
    """Read, evaluate and write batch by batch until the end of the topic or a stop request."""
    progress = Progress(total, sys.stderr.isatty() if options.progress is None else options.progress)
    with closing(batches(reader, connections, options.batch_size)) as incoming:
        for batch in incoming:
            result = evaluator.evaluate(decode_jointstates(batch.datas))
            outputs.add(result, batch.log_ns)
            report.read += len(batch.datas)
            report.processed += result.count
            progress.update(len(batch.datas))
            if stop.requested:
                report.interrupted = True
                break
    progress.finish()
    report.skipped, report.skipped_summary = evaluator.skipped.total, evaluator.skipped.summary()
    report.clamped_messages = evaluator.clamped_messages
    if report.processed == 0:
        raise BagError(f"none of the {report.read} messages on {options.topic} could be processed: {report.skipped_summary}")


def process(options: ProcessOptions, node: NodeOptions, *, stream: IO[str] | None = None) -> Report:
    """Run `process`; raises ModelError (BagError) for anything that makes the whole run impossible."""
    stream = sys.stdout if stream is None else stream
    for path, what in ((options.csv, "CSV"), (options.plot, "plot")):
        if path is not None:
            writable_path(path, what)
    setup = node_setup(node)
    for note in setup.notes:
        print(f"note: {note}", file=sys.stderr)
    evaluator = BatchEvaluator(setup.pipeline, mass_matrix=setup.publish_mass_matrix)
    joint_names = list(setup.pipeline.joint_names)
    topics = output_topics(node.node, evaluator.published_terms, setup.publish_mass_matrix)
    report = Report(topics=[t.name for t in topics])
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
            csv = CsvSink(options.csv, joint_names, evaluator.published_terms) if options.csv is not None else None
            with BagWriter(staged.path, report.storage) as writer:
                report.write_mode = writer.bulk
                qos = [qos_profile(depth=setup.output_depth, reliability=setup.output_reliability)]
                outputs = Outputs(writer, [writer.add_topic(t.name, t.msgtype, qos=qos) for t in topics], topics, joint_names, csv,
                                  PlotData() if options.plot is not None else None)
                _run_batches(reader, connections, evaluator, outputs, options, total, report, stop)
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
    if report.skipped:
        print(f"skipped {report.skipped}: {report.skipped_summary}", file=stream)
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
    "encode_outputs",
    "node_setup",
    "output_topics",
    "process",
    "read_and_decode",
    "read_params_file",
    "resolve_topic",
    "run",
]
