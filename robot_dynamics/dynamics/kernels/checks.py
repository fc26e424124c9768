"""The kernels' checks of their arguments: the kernels do no bounds checks, so every entry point first checks that
the states are finite and that their shapes agree with the chain and with the output (StateError otherwise)."""

from __future__ import annotations

import numpy as np

from robot_dynamics.dynamics.kernels.jit import njit
from robot_dynamics.errors import StateError


@njit(cache=True)
def _all_finite(x):
    """True unless x holds a NaN or an infinity (a loop: no temporary array, unlike np.isfinite(x).all())."""
    for value in x.flat:  # flat, not ravel(): no copy, no shape arithmetic
        if not np.isfinite(value):
            return False
    return True


@njit(cache=True)
def _check_states(n, q, qd, qdd, out, rows):
    """Raise StateError unless q, q̇, q̈ are finite and share a shape (…, n) that fits out (rows, …, n)."""
    if q.shape != qd.shape or q.shape != qdd.shape or q.shape[-1] != n:
        raise StateError("q, qd and qdd must share a shape (n,) or (N, n), n the chain's number of joints")
    if out.shape[0] != rows or out.shape[1:] != q.shape:
        raise StateError("the output block does not fit the states")
    if not (_all_finite(q) and _all_finite(qd) and _all_finite(qdd)):
        raise StateError("q, qd or qdd contains NaN or Inf")


@njit(cache=True)
def _check_configurations(n, q, out_fits):
    """Raise StateError unless q is finite and of shape (n,) or (N, n), and the caller's output check passed."""
    if q.shape[-1] != n:
        raise StateError("q must have shape (n,) or (N, n), n the chain's number of joints")
    if not out_fits:
        raise StateError("the output block does not fit the configurations")
    if not _all_finite(q):
        raise StateError("q contains NaN or Inf")
