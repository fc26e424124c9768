"""The node as `process` and `annotate` configure it offline, with no node running: its pipeline from a params
file and flags (`NodeOptions`), exactly as the node makes it at start-up (`ros.config.configure`,
`ros.model_file`), and its output topics as that node would publish them — resolved names and offered QoS
(`NodeSetup`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from robot_dynamics.bags.bagfile import qos_profile
from robot_dynamics.errors import ModelError
from robot_dynamics.feedforward.outputs import Output
from robot_dynamics.feedforward.pipeline import FeedforwardPipeline

DEFAULT_NODE = "/inverse_dynamics"


@dataclass(frozen=True)
class NodeOptions:
    """How the node would be configured: its parameters file, and values that override it (the flags given)."""

    model: str | None = None
    params: Path | None = None
    parameters: Mapping[str, Any] = field(default_factory=dict)  # parameter name → value
    node: str = DEFAULT_NODE

    @classmethod
    def of(cls, args: Any) -> NodeOptions:
        """From the command line of `bags.commands.add_node_arguments`."""
        from robot_dynamics.bags.commands import flagged_parameters

        params = Path(args.params) if args.params else None
        return cls(args.model, params, flagged_parameters(args), fully_qualified(args.node))

    def overrides(self) -> dict[str, Any]:
        """Parameter name → value for what was given beside the params file."""
        out: dict[str, Any] = {} if self.model is None else {"model_file": self.model, "robot_description": ""}
        return {**out, **self.parameters}


@dataclass(frozen=True)
class OutputTopic:
    """One of the node's outputs as the node `node` would publish it, by its resolved name (QoS: `NodeSetup.qos`)."""

    name: str
    output: Output


@dataclass(frozen=True)
class NodeSetup:
    """The node's pipeline as the parameters make it, its output topics, and notes for the user."""

    pipeline: FeedforwardPipeline
    topics: tuple[OutputTopic, ...]
    publish_mass_matrix: bool
    notes: tuple[str, ...] = ()
    parameters: dict[str, Any] = field(default_factory=dict)  # as given (for the QoS of further outputs)
    warnings: tuple[str, ...] = ()  # the model's, as the node logs them at start-up

    def qos(self, topic: str) -> Any:
        """The offered QoS of the node's publisher on `topic` (resolved), for the bag's metadata."""
        from robot_dynamics.ros.params_file import offered_qos

        depth, reliability = offered_qos(self.parameters, topic)
        return qos_profile(depth=depth, reliability=reliability)


def node_setup(options: NodeOptions) -> NodeSetup:
    """The model, the pipeline and the outputs exactly as the node makes them at start-up (ros.config)."""
    config, pipeline, given, notes = node_pipeline(options)
    topics = [
        OutputTopic(resolve_topic(output.topic, options.node), output)
        for output in pipeline.outputs(config.publish_mass_matrix, live=False)
    ]
    return NodeSetup(
        pipeline, tuple(topics), config.publish_mass_matrix, tuple(notes), dict(given), pipeline.model.warnings
    )


def node_pipeline(options: NodeOptions) -> tuple[Any, FeedforwardPipeline, dict[str, Any], list[str]]:
    """(config, pipeline, the parameters as given, notes): the node's configuration and pipeline from a params
    file and flags, as the node makes them at start-up (no rclpy: `annotate` uses it too)."""
    from robot_dynamics.ros.config import configure, ignored_offline
    from robot_dynamics.ros.model_file import load_configured_model
    from robot_dynamics.ros.parameters import unknown
    from robot_dynamics.ros.params_file import read_params_file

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
    notes += ignored_offline(config)
    return config, pipeline, given, notes


def fully_qualified(node: str) -> str:
    """'/inverse_dynamics' for 'inverse_dynamics' (a node in the root namespace), '/ns/name' as it is."""
    return "/" + node.strip("/")


def resolve_topic(name: str, node: str) -> str:
    """A node-relative topic name as rcl resolves it for the node `node` (fully qualified): rclpy's expansion."""
    from rclpy.expand_topic_name import expand_topic_name

    namespace, _, node_name = fully_qualified(node).rpartition("/")
    return expand_topic_name(name, node_name, namespace or "/")
