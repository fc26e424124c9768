"""A built-in smooth joint trajectory with exact q̇ and q̈, for the demo and the tests (numpy only)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Samples:
    """Times t (N,) and joint positions, velocities, accelerations (N, n)."""

    t: Array
    q: Array
    qd: Array
    qdd: Array


@dataclass(frozen=True)
class SineTrajectory:
    """q_k(t) = centre_k + amplitude_k sin(2π f_k t + phase_k): smooth, so q̇ and q̈ are exact derivatives."""

    centre: Array
    amplitude: Array
    frequency: Array  # Hz
    phase: Array

    @classmethod
    def default(cls, dof: int) -> SineTrajectory:
        """A different slow sweep on each joint, so that every term of the model shows up."""
        k = np.arange(dof, dtype=float)
        return cls(
            centre=0.3 * np.cos(k),
            amplitude=np.full(dof, 0.8),
            frequency=0.25 + 0.1 * k,
            phase=0.7 * k,
        )

    def at(self, t: float | Array) -> tuple[Array, Array, Array]:
        """(q, q̇, q̈) at time t (scalar → (n,), array (N,) → (N, n))."""
        t = np.asarray(t, dtype=float)
        w = 2.0 * np.pi * self.frequency
        angle = np.multiply.outer(t, w) + self.phase
        q = self.centre + self.amplitude * np.sin(angle)
        qd = self.amplitude * w * np.cos(angle)
        qdd = -self.amplitude * w**2 * np.sin(angle)
        return q, qd, qdd

    def sample(self, duration: float, rate: float) -> Samples:
        """The trajectory sampled at `rate` Hz over [0, duration)."""
        t = np.arange(0.0, duration, 1.0 / rate)
        return Samples(t, *self.at(t))
