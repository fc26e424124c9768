"""A chain with mimic joints or moving branches as the dynamics sees it: a tree of joints, taken as paths.

The model's inputs and outputs are its independent joints; every moving joint k (of the chain or of a branch) is
driven by one of them, q_k = a_k q_d + b_k (a = 1, b = 0 for the independent joint itself), so that with the
constant matrix G (G_kd = a_k): q̇_full = G q̇, q̈_full = G q̈, and by virtual work τ = Gᵀ τ_full, D = Gᵀ D_full G.

The tree's torques are sums over bodies of what each body needs from the joints between it and the base: so the
tree is taken as paths, each a serial chain from the base to a leaf, every body counted in exactly one of them
(its place in the others massless). Path 0 is the chain to the tip. docs/model.md#mimic-joints has the details.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.chain import Chain
from robot_dynamics.dynamics import explicit
from robot_dynamics.errors import ModelError
from robot_dynamics.parts import Branch, Joint, RigidBody
from robot_dynamics.spatial import Matrix

Vector = NDArray[np.float64]


@dataclass(frozen=True)
class Linkage:
    """Every moving joint, its parent, which independent joint drives it, and the paths base → leaf."""

    joints: tuple[Joint, ...]  # the chain's joints, then the branches'
    parents: tuple[int, ...]  # index of each joint's parent moving joint, −1 for the base
    independent: tuple[int, ...]  # the independent joints (indices into `joints`), in the model's order
    coordinates: Matrix  # (len(joints), 3): driving independent joint (its place in `independent`), a, b
    paths: tuple[tuple[int, ...], ...]  # joint indices of each path from the base; path 0 the chain to the tip

    @classmethod
    def of(cls, chain: Sequence[Joint], branches: Sequence[Branch], source: str) -> Linkage:
        """The linkage of a chain and its branches; ModelError for a name used twice, an unknown parent or a mimic
        of a joint that is not an independent joint of the model."""
        joints = [*chain, *(b.joint for b in branches)]
        index = {joint.name: k for k, joint in enumerate(joints)}
        if len(index) != len(joints):
            raise ModelError(f"duplicate joint names in {[joint.name for joint in joints]}", source=source)
        parents = list(range(-1, len(chain) - 1))
        for k, branch in enumerate(branches, start=len(chain)):
            if branch.parent is None:
                parents.append(-1)
            elif index.get(branch.parent, k) >= k:
                raise ModelError(
                    f"branch joint '{branch.joint.name}' hangs on '{branch.parent}', which is not a "
                    "joint of the chain or of an earlier branch",
                    source=source,
                )
            else:
                parents.append(index[branch.parent])
        independent = [k for k, joint in enumerate(joints) if joint.mimic is None]
        place = {joints[k].name: i for i, k in enumerate(independent)}
        coordinates = np.zeros((len(joints), 3))
        for k, joint in enumerate(joints):
            if joint.mimic is None:
                coordinates[k] = (place[joint.name], 1.0, 0.0)
            elif joint.mimic.joint in place:
                coordinates[k] = (place[joint.mimic.joint], joint.mimic.multiplier, joint.mimic.offset)
            else:
                what = "a mimic joint itself" if joint.mimic.joint in index else "not a joint of the model"
                raise ModelError(
                    f"joint '{joint.name}' mimics '{joint.mimic.joint}', which is {what}: a mimic "
                    "joint follows an independent joint of the model",
                    source=source,
                )
        if not independent:
            raise ModelError("every joint mimics another: the model has no independent joint", source=source)
        coordinates.flags.writeable = False
        return cls(tuple(joints), tuple(parents), tuple(independent), coordinates, _paths(parents, len(chain)))

    @property
    def plain(self) -> bool:
        """A serial chain of independent joints: the dynamics is the chain's own, with no projection."""
        return len(self.paths) == 1 and len(self.independent) == len(self.joints)

    @property
    def dof(self) -> int:
        return len(self.independent)

    def chains(self, bodies: Sequence[RigidBody], gravity: Vector, tip: Matrix) -> list[Chain]:
        """Each path as a Chain; a body is in the first path that reaches it and massless in the others."""
        counted: set[int] = set()
        chains = []
        for p, path in enumerate(self.paths):
            own = [bodies[k] if k not in counted else RigidBody() for k in path]
            counted.update(path)
            chains.append(chain_of([self.joints[k] for k in path], own, gravity, tip if p == 0 else np.eye(4)))
        return chains

    def path_coordinates(self, p: int) -> Matrix:
        """(n_p, 3): the coordinate map of path p's joints."""
        return np.ascontiguousarray(self.coordinates[list(self.paths[p])])

    def selection(self, p: int) -> Matrix:
        """G_p (n_p, n): path p's joint rates from the independent ones, q̇_p = G_p q̇."""
        G = np.zeros((len(self.paths[p]), self.dof))
        for row, (d, a, _) in enumerate(self.path_coordinates(p)):
            G[row, int(d)] = a
        return G

    def path_positions(self, p: int, q: Vector) -> Vector:
        """Path p's joint positions q_k = a_k q_d + b_k, for one configuration (n,) or a batch (N, n)."""
        c = self.path_coordinates(p)
        return c[:, 1] * q[..., c[:, 0].astype(int)] + c[:, 2]

    def reflected(self, values: Sequence[float], squared: bool = True) -> Vector:
        """Per independent joint, the sum of a per-joint coefficient over the joints it drives, each reflected by
        its multiplier: a² c for a viscous one (a rate times a rate), |a| c for a Coulomb one."""
        out = np.zeros(self.dof)
        for value, (d, a, _) in zip(values, self.coordinates):
            out[int(d)] += (a * a if squared else abs(a)) * value
        return out


def _paths(parents: list[int], chain_length: int) -> tuple[tuple[int, ...], ...]:
    """Path 0: the chain; then the path to every other leaf (a joint no other hangs on), in joint order."""

    def to_base(k: int) -> tuple[int, ...]:
        path = []
        while k >= 0:
            path.append(k)
            k = parents[k]
        return tuple(reversed(path))

    has_child = set(parents)
    leaves = [k for k in range(chain_length, len(parents)) if k not in has_child]
    return (tuple(range(chain_length)), *(to_base(k) for k in leaves))


def chain_of(joints: Sequence[Joint], bodies: Sequence[RigidBody], gravity: Vector, tip: Matrix) -> Chain:
    """The read-only arrays of a serial chain of these joints and bodies."""
    chain = Chain(
        kinds=np.array([j.kind for j in joints], dtype=np.int64),
        axes=np.array([j.axis for j in joints], dtype=float),
        before=np.array([j.before for j in joints], dtype=float),
        after=np.array([j.after for j in joints], dtype=float),
        pseudo_inertia=np.array([b.pseudo_inertia() for b in bodies]),
        mass=np.array([b.mass for b in bodies]),
        com=np.array([b.com for b in bodies]),
        gravity=np.array(gravity, dtype=float),
        tip=np.array(tip, dtype=float),
    )
    for a in vars(chain).values():
        a.flags.writeable = False  # the kernel tables are built from these: changing them would not reach them
    return chain


# ---------------------------------------------------------------------------------------------- the reference
def lagrange_terms(linkage: Linkage, chains: Sequence[Chain], q: Vector, qd: Vector, qdd: Vector) -> tuple[Vector, ...]:
    """(D q̈, h, C) of the independent joints: each path's lecture sums (explicit.py), projected by G_pᵀ and added."""
    out = [np.zeros(q.shape) for _ in range(3)]
    for p, chain in enumerate(chains):
        G = linkage.selection(p)
        terms = explicit.lagrange_terms(chain, linkage.path_positions(p, q), qd @ G.T, qdd @ G.T)
        for total, term in zip(out, terms):
            total += term @ G
    return tuple(out)


def coefficients(linkage: Linkage, chains: Sequence[Chain], q: Vector) -> tuple[Matrix, Matrix, Vector]:
    """The lecture's D_ic, h_icd and C_i of the independent joints: Σ_p G_pᵀ D_p G_p, h_p and C_p alike."""
    n = linkage.dof
    D, h, C = np.zeros((n, n)), np.zeros((n, n, n)), np.zeros(n)
    for p, chain in enumerate(chains):
        G = linkage.selection(p)
        Dp, hp, Cp = explicit.coefficients(chain, linkage.path_positions(p, q))
        D += G.T @ Dp @ G
        h += np.einsum("abe,ai,bc,ed->icd", hp, G, G, G)
        C += Cp @ G
    return D, h, C


def mass_matrix(linkage: Linkage, chains: Sequence[Chain], q: Vector) -> Matrix:
    """D(q) of the independent joints; (N, n, n) for a batch."""
    if q.ndim == 2:
        return np.array([mass_matrix(linkage, chains, row) for row in q])
    return coefficients(linkage, chains, q)[0]


def tip_jacobian(linkage: Linkage, chains: Sequence[Chain], q: Vector) -> Matrix:
    """The tip's geometric Jacobian with respect to the independent joints: path 0's, times G_0."""
    return explicit.tip_jacobian(chains[0], linkage.path_positions(0, q)) @ linkage.selection(0)


__all__ = ["Linkage", "chain_of", "coefficients", "lagrange_terms", "mass_matrix", "tip_jacobian"]
