"""The one table of outputs: each output's topic, message type, content and when it is published, and its encoding.

The node creates its publishers from this table, `process` its output topics, the README documents it; a new
output is one row here. Every output is encoded one way (robot_dynamics.cdr's templates, zero padding): for the
node one message per input (`Encoder.one`), for the bag tools N at once (`Encoder.many`), from the same template.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING, Any

from robot_dynamics.feedforward.choices import TERMS

if TYPE_CHECKING:  # the encoder imports them when it first encodes: the table itself loads without numpy
    import numpy as np
    from numpy.typing import NDArray

    from robot_dynamics.cdr.encode import Encoded, MessageTemplate

JOINT_STATE = "sensor_msgs/msg/JointState"
FLOAT64_MULTI_ARRAY = "std_msgs/msg/Float64MultiArray"
JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
INPUT_TOPIC = "joint_states"
TRAJECTORY_INPUT_TOPIC = "joint_trajectory"
ROBOT_DESCRIPTION_TOPIC = "robot_description"


class When(str, Enum):
    """When an output is published (beside the node's subscriber check: see the README)."""

    ALWAYS = "always"
    FRICTION = "when friction is configured"
    WRENCH = "when a tip wrench is configured"
    DRIVE = "when drives are configured"
    MASS_MATRIX = "when publish_mass_matrix is true"
    LIVE = "by the node only (offline, the term topics carry the same)"
    TRAJECTORY = "for every joint_trajectory input"  # not per JointState: see robot_dynamics.feedforward.trajectory


@dataclass(frozen=True)
class Output:
    """One output: `quantity` names what it carries (an attribute of an evaluation, or of its terms)."""

    quantity: str
    topic: str  # relative to the node: `~/x` is /<namespace>/<node name>/x
    msgtype: str
    when: When
    content: str

    @property
    def is_term(self) -> bool:
        return self.quantity in TERMS


ALL_TERMS_ROWS = (*TERMS, "total", "command")  # the rows of ~/terms, in this order

OUTPUTS = (
    Output(
        "effort_commands",
        "effort_commands",
        FLOAT64_MULTI_ARRAY,
        When.ALWAYS,
        "τ in `joints` order (clamped when clamping is on), for a forward-command effort controller",
    ),
    Output(
        "torques",
        "~/torques",
        JOINT_STATE,
        When.ALWAYS,
        "names, the input's positions and velocities, effort = τ as commanded",
    ),
    Output("inertia", "~/inertia", JOINT_STATE, When.ALWAYS, "effort = D(q) q̈ (unclamped)"),
    Output("coriolis", "~/coriolis", JOINT_STATE, When.ALWAYS, "effort = h(q, q̇) (unclamped)"),
    Output("gravity", "~/gravity", JOINT_STATE, When.ALWAYS, "effort = C(q) (unclamped)"),
    Output("friction", "~/friction", JOINT_STATE, When.FRICTION, "effort = τ_f(q̇) (unclamped)"),
    Output("external", "~/external", JOINT_STATE, When.WRENCH, "effort = +Jᵀw (unclamped)"),
    Output(
        "drive",
        "~/drive",
        JOINT_STATE,
        When.DRIVE,
        "effort = τ_drive(q̇, q̈): armature and motor friction, reflected through the gear (unclamped)",
    ),
    Output(
        "mass_matrix",
        "~/mass_matrix",
        FLOAT64_MULTI_ARRAY,
        When.MASS_MATRIX,
        "D(q) + diag(armature) (the drives' reflected inertia, if any), row-major, `layout.dim` = rows "
        "(stride n²), cols (stride n)",
    ),
    Output(
        "terms",
        "~/terms",
        JOINT_STATE,
        When.LIVE,
        "every term, the total and τ as commanded in one message: name '<term>/<joint>', effort = the value",
    ),
    Output(
        "joint_trajectory",
        "~/joint_trajectory",
        JOINT_TRAJECTORY,
        When.TRAJECTORY,
        "the joint_trajectory input with every point's effort = τ as commanded (command_terms, clamped)",
    ),
)
BY_QUANTITY = {o.quantity: o for o in OUTPUTS}
EFFORT_COMMANDS = BY_QUANTITY["effort_commands"]
JOINT_TRAJECTORY_OUTPUT = BY_QUANTITY["joint_trajectory"]
ALL_TERMS = BY_QUANTITY["terms"]
PER_INPUT = tuple(o for o in OUTPUTS if o.when is not When.TRAJECTORY)  # one message per JointState input


def published(
    *, friction: bool, wrench: bool, mass_matrix: bool, live: bool = True, drive: bool = False
) -> tuple[Output, ...]:
    """The outputs in publishing order (effort_commands first) for this configuration; `live`: the node's."""
    on = {
        When.ALWAYS: True,
        When.FRICTION: friction,
        When.WRENCH: wrench,
        When.MASS_MATRIX: mass_matrix,
        When.LIVE: live,
        When.DRIVE: drive,
    }
    return tuple(o for o in PER_INPUT if on[o.when])


def fields(output: Output, ev: Any, mass_matrix: NDArray[np.float64] | None = None) -> dict[str, NDArray[np.float64]]:
    """The float64 fields of `output` for an evaluation: one input's (n,) arrays or a batch's (N, n)."""
    if output.quantity == "effort_commands":
        return {"data": ev.command}
    if output.quantity == "torques":
        return {"position": ev.position, "velocity": ev.velocity, "effort": ev.command}
    if output.quantity == "mass_matrix":
        assert mass_matrix is not None
        return {"data": mass_matrix.reshape(*mass_matrix.shape[:-2], -1)}
    if output.quantity == "terms":
        import numpy as np  # here: the table itself loads without numpy (the --help of every command)

        t = ev.terms
        rows = (t.inertia, t.coriolis, t.gravity, t.friction, t.external, t.drive, t.total, ev.command)
        return {"effort": np.concatenate(rows, axis=-1)}
    return {"effort": getattr(ev.terms, output.quantity)}


class Encoder:
    """Serialized output messages for one output order of joints, a template per (output, frame_id)."""

    _MAX_TEMPLATES = 64  # an input whose frame_id changes every message must not grow this without bound

    def __init__(self, joint_names: Sequence[str]) -> None:
        self.joint_names = list(joint_names)
        self._templates: dict[tuple[str, str], MessageTemplate] = {}

    def template(self, output: Output, frame_id: str) -> MessageTemplate:
        key = (output.quantity, frame_id if output.msgtype == JOINT_STATE else "")
        t = self._templates.get(key)
        if t is None:
            if len(self._templates) >= self._MAX_TEMPLATES:
                self._templates.clear()
            t = self._templates[key] = self._make(output, frame_id)
        return t

    def _make(self, output: Output, frame_id: str) -> MessageTemplate:
        from robot_dynamics.cdr.encode import Dimension, float64_multiarray_template, jointstate_template

        n = len(self.joint_names)
        if output.quantity == "effort_commands":
            return float64_multiarray_template((), n)
        if output.quantity == "mass_matrix":
            return float64_multiarray_template((Dimension("rows", n, n * n), Dimension("cols", n, n)), n * n)
        if output.quantity == "terms":
            names = [f"{row}/{joint}" for row in ALL_TERMS_ROWS for joint in self.joint_names]
            return jointstate_template(frame_id, names, effort=len(names))
        state = n if output.quantity == "torques" else 0
        return jointstate_template(frame_id, self.joint_names, position=state, velocity=state, effort=n)

    def one(self, output: Output, ev: Any, mass_matrix: NDArray[np.float64] | None = None) -> bytes:
        """One input's message on `output`."""
        return self.template(output, ev.frame_id).one(ev.stamp_ns, fields(output, ev, mass_matrix))

    def many(self, output: Output, batch: Any, stamps: NDArray[np.uint8] | None = None) -> Encoded:
        """The messages of a batch that shares one frame_id (a `BatchEvaluation.runs` part) on `output`;
        `stamps`: their `stamp_column`, when already made for another output."""
        from robot_dynamics.cdr.encode import stamp_column

        stamps = stamp_column(batch.stamp_ns) if stamps is None else stamps
        template = self.template(output, batch.frame_ids[int(batch.layout[0])])
        return template.many(stamps, fields(output, batch, batch.mass_matrix))
