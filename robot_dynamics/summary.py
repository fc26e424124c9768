"""RobotModel.describe: the model in one line, as the command lines, the node's log and the plots' titles show it."""

from __future__ import annotations

from typing import TYPE_CHECKING

from robot_dynamics.spatial import REVOLUTE

if TYPE_CHECKING:
    from robot_dynamics.model import RobotModel


def describe(model: RobotModel) -> str:
    """Source, joints, base → tip and gravity; then whatever is configured beyond the bodies, and what is not used."""
    kinds = "".join("R" if j.kind == REVOLUTE else "P" for j in model.joints)
    extra = []
    if model.payload is not None:
        extra.append(f"payload {model.payload.mass:g} kg")
    if model.friction.active:
        extra.append("friction (URDF <dynamics>)" if model.friction_from_urdf else "friction")
    if model.drives.active:
        extra.append("drives")
    if model.wrench.active:
        extra.append(f"wrench ({model.wrench.frame} frame)")
    if model.mimic_joints:
        extra.append(f"mimic {','.join(model.mimic_joints)}")
    if model.locked_joints:
        extra.append(f"locked {','.join(model.locked_joints)}")
    given = [j for j in model.linkage.joints if j.damping or j.friction]
    if given and not model.friction_from_urdf:
        damping = ",".join(f"{j.damping:g}" for j in given)
        friction = ",".join(f"{j.friction:g}" for j in given)
        extra.append(f"URDF <dynamics> of {len(given)} joints not used (damping {damping}; friction {friction})")
    if model.warnings:
        extra.append(f"{len(model.warnings)} warning{'s' if len(model.warnings) > 1 else ''} at load")
    g = ", ".join(f"{v:g}" for v in model.gravity)
    tail = f"; {'; '.join(extra)}" if extra else ""
    return f"{model.source}: {model.dof}-DoF {kinds} chain {model.base_link} → {model.tip_link}, g = ({g}){tail}"


__all__ = ["describe"]
