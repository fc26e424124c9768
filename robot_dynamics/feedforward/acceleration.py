"""Where q̈ comes from: the message, differentiation of q̇, or zero; one implementation for 1 or N inputs.

Differentiation uses the inputs' stamps, not a clock, so replayed bags and sim time give the same q̈ as live data.
The filter is y += α (x − y), α = Δt / (Δt + 1/(2π f_c)): the discrete form of a first-order lag that stays correct
when Δt varies. The first input after a reset has no predecessor: q̈ = 0 for it (the feedforward keeps flowing).
An input whose stamp is not after the previous one is rejected and becomes the new reference: after a jump back in
time (a simulation reset, a bag replayed in a loop) the next input is differentiated against it instead of every
later one being rejected.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.feedforward.checks import NS, Reason, Rejection
from robot_dynamics.feedforward.choices import AccelerationSource

Array = NDArray[np.float64]
__all__ = ["AccelerationSource", "Differentiator", "backwards_rejection"]


def _filter() -> Callable[..., tuple[Array, NDArray[np.bool_]]]:
    """rowwise.differentiate: the node's compiled-ahead copy if this process chose it, else the JIT's, imported at
    the first input to differentiate (every pipeline has a Differentiator, and importing numba costs a second)."""
    from robot_dynamics.dynamics.kernels import ahead

    compiled = ahead.chosen()
    if compiled is not None:
        return compiled.differentiate
    from robot_dynamics.rowwise import differentiate

    return differentiate


class Differentiator:
    """q̈ from successive q̇ and stamps through a first-order low-pass filter with cut-off `cutoff_hz`."""

    def __init__(self, cutoff_hz: float, dof: int) -> None:
        if not cutoff_hz > 0.0:
            raise ValueError(f"the cut-off frequency must be > 0 Hz, got {cutoff_hz:g}")
        self.cutoff_hz = cutoff_hz
        self.time_constant = 1.0 / (2.0 * math.pi * cutoff_hz)
        self._stamp = np.zeros(1, dtype=np.int64)
        self._qd = np.zeros(dof)
        self._qdd = np.zeros(dof)
        self._started = np.zeros(1, dtype=np.bool_)
        self._one_stamp = np.zeros(1, dtype=np.int64)
        self._run: Callable[..., tuple[Array, NDArray[np.bool_]]] | None = None

    def _differentiate(self, stamps: NDArray[np.int64], qd: Array) -> tuple[Array, NDArray[np.bool_]]:
        """The filter over the rows; stamps and q̇ as the compiled copy needs them (it checks no types)."""
        if self._run is None:
            self._run = _filter()
        qd = np.ascontiguousarray(qd, dtype=np.float64)
        if qd.ndim != 2 or len(stamps) != len(qd) or qd.shape[1] != len(self._qd):
            raise ValueError(f"q̇ of shape {qd.shape} for {len(stamps)} stamps and {len(self._qd)} joints")
        return self._run(stamps, qd, self.time_constant, self._stamp, self._qd, self._qdd, self._started)

    def update(self, stamps_ns: NDArray[np.int64], qd: Array) -> tuple[Array, dict[int, Rejection]]:
        """q̈ for each row (N, n), and the rows rejected (row → Rejection) for a stamp that is not after the last."""
        previous = int(self._stamp[0])
        stamps = np.ascontiguousarray(stamps_ns, dtype=np.int64)
        qdd, backwards = self._differentiate(stamps, qd)
        rejected = {}
        for row in np.flatnonzero(backwards).tolist():
            before = int(stamps[row - 1]) if row > 0 else previous
            rejected[row] = backwards_rejection(int(stamps[row]) - before)
        return qdd, rejected

    def update_one(self, stamp_ns: int, qd: Array) -> Array | Rejection:
        """`update` for one input: its q̈ (n,), or the Rejection."""
        self._one_stamp[0] = stamp_ns
        previous = int(self._stamp[0])
        qdd, backwards = self._differentiate(self._one_stamp, qd.reshape(1, -1))
        return backwards_rejection(stamp_ns - previous) if backwards[0] else qdd[0]


def backwards_rejection(dt_ns: int) -> Rejection:
    detail = f"stamp is {-dt_ns / NS:.6f} s before the previous message's (differentiating q̇ needs increasing stamps)"
    return Rejection(Reason.STAMP_BACKWARDS, detail)
