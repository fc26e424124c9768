"""States going to the compiled kernels: the checks that name the offending array, and the fast test that a
state can go as it is (the kernels check shapes and finiteness themselves)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robot_dynamics.errors import StateError


def checked(dof: int, *arrays: ArrayLike, finite: bool = True) -> list[NDArray[np.float64]]:
    """q, q̇, q̈ as C-contiguous float64, checked: one shape (n,) or (N, n) and, if `finite`, no NaN or Inf."""
    out = []
    for name, a in zip(("q", "qd", "qdd"), arrays):
        try:
            x = np.ascontiguousarray(a, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise StateError(f"{name} is not an array of numbers: {exc}") from None
        if x.ndim not in (1, 2) or x.shape[-1] != dof:
            raise StateError(f"{name} must have shape ({dof},) or (N, {dof}), got {x.shape}")
        if out and x.shape != out[0].shape:
            raise StateError(f"{name} has shape {x.shape} but q has {out[0].shape}")
        if finite and not np.isfinite(x).all():
            raise StateError(f"{name} contains NaN or Inf")
        out.append(x)
    return out


_F64 = np.dtype(np.float64)
_ONE = (8,)  # the strides of a C-contiguous float64 vector


def ready1(q: object) -> bool:
    """True when q can go to the kernels as it is: a C-contiguous float64 ndarray of 1 or 2 dimensions.

    The kernels check the shapes against the chain; what numba would otherwise compile a new version for is
    checked here, from the strides first (an ndarray's `flags` is an object made on every access). The dtype test
    is by identity: an equal dtype that is another object only takes the slow path.
    """
    return type(q) is np.ndarray and q.dtype is _F64 and _c_layout(q)


def ready3(q: object, qd: object, qdd: object) -> bool:
    """`ready1` for all three, with one number of dimensions (the kernels compare their shapes): a mix of (n,)
    and (N, n) would otherwise start a compilation for that mix, only to be refused."""
    if not (
        type(q) is np.ndarray
        and type(qd) is np.ndarray
        and type(qdd) is np.ndarray
        and q.dtype is _F64
        and qd.dtype is _F64
        and qdd.dtype is _F64
    ):
        return False
    if q.strides == qd.strides == qdd.strides == _ONE:
        return True
    return q.ndim == qd.ndim == qdd.ndim and _c_layout(q) and _c_layout(qd) and _c_layout(qdd)


def _c_layout(q: np.ndarray) -> bool:
    """1 or 2 dimensions, C-contiguous: the plain strides, else (an empty batch, a dimension of 1) the flags."""
    s = q.strides
    if s == _ONE or (len(s) == 2 and s[1] == 8 and s[0] == 8 * q.shape[1]):
        return True
    return (q.ndim == 1 or q.ndim == 2) and q.flags.c_contiguous


__all__ = ["checked", "ready1", "ready3"]
