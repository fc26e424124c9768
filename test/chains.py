"""Random serial chains for property tests: any mix of revolute and prismatic joints, axes, frames and bodies."""

from __future__ import annotations

import numpy as np

from robot_dynamics.model import Joint, RigidBody, RobotModel
from robot_dynamics.spatial import PRISMATIC, REVOLUTE, rpy_matrix, transform


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A random rotation matrix (roll, pitch, yaw uniform)."""
    return rpy_matrix(rng.uniform(-np.pi, np.pi, 3))


def random_body(rng: np.random.Generator) -> RigidBody:
    """A physically valid body: positive principal moments that satisfy the triangle inequality, turned at random."""
    mass = rng.uniform(0.2, 5.0)
    half_sizes = rng.uniform(0.02, 0.3, 3)
    a, b, c = half_sizes**2
    principal = mass / 5.0 * np.diag([b + c, a + c, a + b])  # a solid ellipsoid's moments
    R = random_rotation(rng)
    return RigidBody(mass, rng.uniform(-0.2, 0.2, 3), R @ principal @ R.T)


def random_joint(rng: np.random.Generator, name: str, prismatic_share: float = 0.3) -> Joint:
    """A joint with a random unit axis between two random rigid frames."""
    kind = PRISMATIC if rng.uniform() < prismatic_share else REVOLUTE
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    before = transform(random_rotation(rng), rng.uniform(-0.3, 0.3, 3))
    after = transform(random_rotation(rng), rng.uniform(-0.1, 0.1, 3))
    return Joint.of(name, kind, axis, before, after, effort_limit=float(rng.uniform(10, 100)))


def random_model(rng: np.random.Generator, dof: int, prismatic_share: float = 0.3) -> RobotModel:
    """A random chain of `dof` joints with gravity pointing somewhere arbitrary."""
    joints = [random_joint(rng, f"j{k + 1}", prismatic_share) for k in range(dof)]
    bodies = [random_body(rng) for _ in range(dof)]
    tip = transform(random_rotation(rng), rng.uniform(-0.2, 0.2, 3))
    return RobotModel(joints, bodies, gravity=rng.normal(size=3) * 5.0, tip=tip, source=f"<random {dof}-joint chain>")


def random_state(rng: np.random.Generator, dof: int, batch: int | None = None) -> tuple[np.ndarray, ...]:
    """(q, q̇, q̈) of shape (dof,) or (batch, dof)."""
    shape = (dof,) if batch is None else (batch, dof)
    return rng.uniform(-2, 2, shape), rng.uniform(-3, 3, shape), rng.uniform(-5, 5, shape)
