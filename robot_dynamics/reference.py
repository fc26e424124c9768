"""The model's reference numbers, what method="explicit" returns: the lecture's sums (dynamics.explicit for a
plain chain, linkage.py's projection of them for a tree), numpy's friction and drives, and Jᵀw from the Jacobian.

Every function takes a RobotModel and the states as given, and checks them (states.checked).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from robot_dynamics import linkage as tree
from robot_dynamics.dynamics import explicit
from robot_dynamics.errors import StateError
from robot_dynamics.spatial import Matrix
from robot_dynamics.states import checked
from robot_dynamics.terms import Terms

if TYPE_CHECKING:
    from robot_dynamics.model import RobotModel, Vector


def terms(model: RobotModel, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> Terms:
    """Every term of τ for one state or a batch, added up in Terms."""
    q, qd, qdd = checked(model.dof, q, qd, qdd)
    if model.is_chain:
        inertia, coriolis, gravity = explicit.lagrange_terms(model.paths[0], q, qd, qdd)
    else:
        inertia, coriolis, gravity = tree.lagrange_terms(model.linkage, model.paths, q, qd, qdd)
    friction, wrench, drives = model.friction, model.wrench, model.drives
    tau_f = friction.torque(qd) if friction.active else np.zeros(q.shape)
    external = external_term(model, q) if wrench.active else np.zeros(q.shape)
    drive = drives.torque(qd, qdd, friction.smoothing) if drives.active else None
    return Terms(inertia, coriolis, gravity, tau_f, external, drive)


def mass_matrix(model: RobotModel, q: ArrayLike) -> Matrix:
    """D(q) from the lecture's sums, (n, n) or (N, n, n)."""
    (q,) = checked(model.dof, q)
    if model.is_chain:
        return explicit.mass_matrix(model.paths[0], q)
    return tree.mass_matrix(model.linkage, model.paths, q)


def coefficients(model: RobotModel, q: ArrayLike) -> tuple[Matrix, Matrix, Vector]:
    """The lecture's D_ic (n, n), h_icd (n, n, n) and C_i (n,) at one configuration."""
    (q,) = checked(model.dof, q)
    if q.ndim != 1:
        raise StateError(f"coefficients takes one configuration of shape ({model.dof},), got {q.shape}")
    if model.is_chain:
        return explicit.coefficients(model.paths[0], q)
    return tree.coefficients(model.linkage, model.paths, q)


def external_term(model: RobotModel, q: Vector) -> Vector:
    """+Jᵀ w for checked configurations, w turned into the base frame first when it is given in the tip frame."""
    J = model.tip_jacobian(q)
    R = model.tip_pose(q)[..., :3, :3] if model.wrench.frame == "tip" else None
    w = model.wrench.on_base(R)
    return np.einsum("...ij,...i->...j", J, w)


__all__ = ["coefficients", "external_term", "mass_matrix", "terms"]
