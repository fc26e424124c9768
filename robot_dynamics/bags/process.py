"""`robot-dynamics process`: every JointState of a bag through the node's pipeline, offline and in batches.

    robot-dynamics process run.mcap --model panda.urdf --tip-link panda_hand -o run_torques --csv run.csv --plot run.png

The output bag has the topics and types the node publishes (effort_commands, <node>/torques, <node>/inertia,
<node>/coriolis, <node>/gravity, and friction, external, mass_matrix when configured), each message stamped with
its input's stamp and logged at its input's log time, so that a tool that reads a recording of the node reads
this too. The node's configuration is given the way the node takes it — `--params` with the node's parameters
file — and/or by the flags, which win (`bags.node_setup`: `ros.config.configure`, as the node); the model, the
checks, q̈ and the clamping are the node's own pipeline (`FeedforwardPipeline.evaluate_batch`), so the numbers and
the reasons for rejecting a message are the node's.

Messages are read, decoded, evaluated and written a batch at a time, so memory stays flat on long bags and a
Ctrl-C stops at a batch boundary: the output is then finished and holds what was done. A second Ctrl-C, an error,
or a run in which no message could be processed leaves no output at all. The output is written next to its final
place and moved there only when it is complete, so a bag at OUT is never a broken one.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from contextlib import closing
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.bags.bagfile import BagError, BagReader, BagWriter
from robot_dynamics.bags.node_setup import NodeOptions, NodeSetup, OutputTopic, node_setup
from robot_dynamics.bags.reading import BATCH_SIZE, DEFAULT_TOPIC, batches
from robot_dynamics.bags.residuals import Residuals, effort_is_not_acceleration, measured_effort
from robot_dynamics.bags.signals import GracefulStop
from robot_dynamics.bags.sinks import CsvSink, PlotData, Progress, StagedPath
from robot_dynamics.bags.trajectories import TrajectoryReport, TrajectoryWriter, trajectory_connections
from robot_dynamics.bags.trajectories import summary as trajectory_summary
from robot_dynamics.cdr.decode import decode_jointstates
from robot_dynamics.cdr.encode import stamp_column
from robot_dynamics.feedforward.acceleration import AccelerationSource
from robot_dynamics.feedforward.checks import Tally
from robot_dynamics.feedforward.evaluation import BatchEvaluation
from robot_dynamics.feedforward.outputs import JOINT_STATE, Encoder
from robot_dynamics.files import writable_path

EXIT_INTERRUPTED = 130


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
    trajectory_topics: tuple[str, ...] | None = None  # None: every JointTrajectory topic of the bag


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
    residuals: Residuals | None = None  # measured − model, when the JointStates carry measured effort
    trajectories: TrajectoryReport | None = None
    warnings: list[str] = field(default_factory=list)


@dataclass
class Outputs:
    """Where a run's results go: the output bag's connections, and the optional CSV and plot."""

    writer: BagWriter
    connections: list[Any]
    topics: Sequence[OutputTopic]
    encoder: Encoder
    csv: CsvSink | None = None
    plot: PlotData | None = None

    def add(self, result: BatchEvaluation, log_ns: NDArray[np.int64], measured: NDArray[np.float64] | None) -> None:
        for part in result.runs():
            stamps = stamp_column(part.stamp_ns)  # one column for every topic of the run
            encoded = [self.encoder.many(t.output, part, stamps) for t in self.topics]
            self.writer.write_block(self.connections, log_ns[part.index], encoded)
        if self.csv is not None:
            self.csv.write(result, log_ns)
        if self.plot is not None:
            self.plot.add(result, measured)


def _run_batches(
    reader: BagReader,
    connections: Sequence[Any],
    setup: NodeSetup,
    outputs: Outputs,
    options: ProcessOptions,
    total: int,
    report: Report,
    stop: GracefulStop,
) -> None:
    """Read, evaluate and write batch by batch until the end of the topic or a stop request."""
    progress = Progress(total, sys.stderr.isatty() if options.progress is None else options.progress)
    tally = Tally()
    pipeline = setup.pipeline
    reads_effort = pipeline.settings.acceleration_source == AccelerationSource.MESSAGE
    residuals = None if reads_effort else Residuals(pipeline.joint_names)
    with closing(batches(reader, connections, options.batch_size, progress.update)) as incoming:
        for batch in incoming:
            decoded = decode_jointstates(batch.datas)
            result = pipeline.evaluate_batch(decoded, tally, mass_matrix=setup.publish_mass_matrix)
            measured = None
            if residuals is not None:
                measured = measured_effort(decoded, result, pipeline)
                residuals.add(measured, result.terms.total)
            elif report.read == 0:  # the first batch tells whether effort is q̈ at all
                warning = effort_is_not_acceleration(result)
                if warning is not None:
                    report.warnings.append(warning)
                    progress.interject(f"warning: {warning}")
            outputs.add(result, batch.log_ns, measured if residuals is not None and residuals.any else None)
            report.clamped_messages += int(result.clamped.any(axis=1).sum())
            report.read += len(batch.datas)
            report.processed += result.count
            if stop.requested:
                report.interrupted = True
                break
    progress.finish()
    report.residuals = residuals if residuals is not None and residuals.any else None
    report.rejected, report.rejected_summary = tally.total, tally.summary()
    if report.processed == 0:
        raise BagError(
            f"none of the {report.read} messages on {options.topic} could be processed: {report.rejected_summary}"
        )


def _inputs(reader: BagReader, options: ProcessOptions) -> tuple[list[Any], list[Any]]:
    """The JointState and the JointTrajectory connections to process; BagError when there is nothing to do."""
    trajectories = trajectory_connections(reader, options.trajectory_topics)
    names = {t.name for t in reader.topics()}
    if trajectories and options.topic == DEFAULT_TOPIC and DEFAULT_TOPIC not in names:
        return [], trajectories  # a bag of trajectories only
    states = reader.connections(options.topic, JOINT_STATE)
    if sum(c.msgcount for c in states) == 0 and not trajectories:
        raise BagError(f"topic {options.topic} in {options.bag} has no messages")
    return states, trajectories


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
        connections, trajectory_inputs = _inputs(reader, options)
        total = sum(c.msgcount for c in connections)
        report.storage = options.storage
        staged = StagedPath(options.output)
        csv: CsvSink | None = None
        try:
            csv = CsvSink(options.csv, joint_names, terms) if options.csv is not None and total else None
            with BagWriter(staged.path, report.storage) as writer:
                report.write_mode = writer.bulk
                if writer.bulk == "per-message":
                    print(f"note: {slow_path_reason()}", file=sys.stderr)
                connections_out = (
                    [writer.add_topic(t.name, t.output.msgtype, qos=[setup.qos(t.name)]) for t in setup.topics]
                    if total
                    else []
                )
                outputs = Outputs(
                    writer,
                    connections_out,
                    setup.topics,
                    Encoder(joint_names),
                    csv,
                    PlotData() if options.plot is not None and total else None,
                )
                if total:
                    _run_batches(reader, connections, setup, outputs, options, total, report, stop)
                else:
                    report.topics = []
                if trajectory_inputs and not report.interrupted:
                    annotator = TrajectoryWriter(writer, trajectory_inputs, node.node, setup.qos)
                    annotator.run(reader, trajectory_inputs, setup.pipeline)
                    report.trajectories = annotator.report
                    report.topics += list(annotator.report.topics.values())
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


def slow_path_reason() -> str:
    """Why the output is written message by message (the bulk writers need the rosbags they were checked with)."""
    from importlib.metadata import version

    from robot_dynamics.bags.bagfile import BULK_TESTED_ROSBAGS

    return (
        f"rosbags {version('rosbags')} is not a version the fast bag writer was checked against "
        f"({', '.join(BULK_TESTED_ROSBAGS)}): writing message by message, several times slower "
        f"(pip install rosbags=={BULK_TESTED_ROSBAGS[-1]})"
    )


def _print_report(report: Report, options: ProcessOptions, stream: IO[str]) -> None:
    rate = report.read / report.seconds if report.seconds > 0 else math.inf
    lead = "interrupted: " if report.interrupted else ""
    if report.read or not report.trajectories:
        print(
            f"{lead}processed {report.processed} of {report.read} messages on {options.topic} "
            f"in {report.seconds:.2f} s ({rate:,.0f} msg/s) → {options.output} "
            f"({report.storage}, {len(report.topics)} topics, {report.written} messages)",
            file=stream,
        )
    else:
        print(
            f"{lead}wrote {options.output} ({report.storage}, {len(report.topics)} topics, {report.written} "
            f"messages) in {report.seconds:.2f} s",
            file=stream,
        )
    if report.rejected:
        print(f"rejected {report.rejected}: {report.rejected_summary}", file=stream)
    if report.clamped_messages:
        print(f"clamped to the effort limits: {report.clamped_messages} messages", file=stream)
    if report.trajectories is not None:
        for line in trajectory_summary(report.trajectories):
            print(line, file=stream)
    if report.residuals is not None:
        for line in report.residuals.lines():
            print(line, file=stream)
    for path in (options.csv, options.plot):
        if path is not None and (report.read or path is options.plot):
            print(f"wrote {path}", file=stream)


def run(args: Any) -> int:
    """The `process` subcommand."""
    node = NodeOptions.of(args)
    options = ProcessOptions(
        bag=Path(args.bag),
        output=Path(args.output),
        topic=args.topic,
        storage=args.storage or "mcap",
        csv=Path(args.csv) if args.csv else None,
        plot=Path(args.plot) if args.plot else None,
        progress=args.progress,
        batch_size=max(1, args.batch_size),
        trajectory_topics=tuple(args.trajectory_topic) if args.trajectory_topic else None,
    )
    report = process(options, node)
    return EXIT_INTERRUPTED if report.interrupted else 0
