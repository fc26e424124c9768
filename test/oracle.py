"""The test oracle for the node's output messages: rclpy messages built field by field from one evaluation.

Ported from the old `conversions.OutputBuilder`, which the node published before its outputs became CDR templates:
what rclpy builds from these fields is what every encoder of ours must produce. It uses no robot_dynamics code, so
a mistake in the encoder or in the output table cannot hide in the expected messages too.
"""

from __future__ import annotations

import array
from collections.abc import Sequence
from typing import Any

import numpy as np

NS = 1_000_000_000
ALWAYS_PUBLISHED_TERMS = ("inertia", "coriolis", "gravity")  # friction, external and drive only when configured


def float_array(values: Any) -> array.array:
    return array.array("d", np.ascontiguousarray(values, dtype=np.float64).tobytes())


def effort_commands(ev: Any) -> Any:
    """std_msgs/Float64MultiArray of the commanded τ, no layout."""
    from std_msgs.msg import Float64MultiArray

    msg = Float64MultiArray()
    msg.data = float_array(ev.command)
    return msg


def joint_state(ev: Any, joint_names: Sequence[str], effort: Any, with_state: bool = False) -> Any:
    """A JointState stamped and framed like the input, names in the output order, effort (and q, q̇ if asked)."""
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.name = list(joint_names)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(ev.stamp_ns), NS)
    msg.header.frame_id = ev.frame_id
    if with_state:
        msg.position = float_array(ev.position)
        msg.velocity = float_array(ev.velocity)
    msg.effort = float_array(effort)
    return msg


def mass_matrix(D: Any) -> Any:
    """std_msgs/Float64MultiArray with a 2-D row-major layout: rows (stride n·n), cols (stride n)."""
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

    n = D.shape[0]
    dims = [
        MultiArrayDimension(label="rows", size=n, stride=n * n),
        MultiArrayDimension(label="cols", size=n, stride=n),
    ]
    return Float64MultiArray(layout=MultiArrayLayout(dim=dims, data_offset=0), data=float_array(np.reshape(D, -1)))


def output_messages(
    ev: Any,
    joint_names: Sequence[str],
    *,
    friction: bool,
    wrench: bool,
    D: Any | None = None,
    live: bool = True,
    drive: bool = False,
) -> dict[str, Any]:
    """Output quantity → the message the node publishes for one evaluation (mass_matrix only when D is given)."""
    out = {"effort_commands": effort_commands(ev), "torques": joint_state(ev, joint_names, ev.command, with_state=True)}
    terms = ALWAYS_PUBLISHED_TERMS + (("friction",) if friction else ()) + (("external",) if wrench else ())
    terms += ("drive",) if drive else ()
    out.update({name: joint_state(ev, joint_names, getattr(ev.terms, name)) for name in terms})
    if D is not None:
        out["mass_matrix"] = mass_matrix(D)
    if not live:  # a bag's outputs: ~/terms is the node's only
        return out
    rows = {
        "inertia": ev.terms.inertia,
        "coriolis": ev.terms.coriolis,
        "gravity": ev.terms.gravity,
        "friction": ev.terms.friction,
        "external": ev.terms.external,
        "drive": ev.terms.drive,
        "total": ev.terms.total,
        "command": ev.command,
    }
    names = [f"{row}/{joint}" for row in rows for joint in joint_names]
    out["terms"] = joint_state(ev, names, np.concatenate(list(rows.values())))
    return out


def model_outputs(ev: Any, pipeline: Any, *, with_mass_matrix: bool = False, live: bool = True) -> dict[str, Any]:
    """`output_messages` for a FeedforwardPipeline's evaluation, with its model's friction and wrench."""
    model = pipeline.model
    D = pipeline.mass_matrix(ev) if with_mass_matrix else None
    friction, wrench, drive = model.friction.active, model.wrench.active, model.drives.active
    return output_messages(ev, pipeline.joint_names, friction=friction, wrench=wrench, D=D, live=live, drive=drive)
