"""Small algebra in registers: 3-vectors as tuples (×, ·, s a + b, +, a symmetric 3x3 times a vector), and the
reads and writes of the scratch table, of one state or a batch's sample, and of an output block; `unpack` cuts a
chain's packed buffer into the tables and scratch the passes read.

The 3-vector helpers are compiled functions that LLVM inlines; `_at` and `_put` are functions of their own so that
numba prunes the branch of the other number of dimensions at compile time.
"""

from __future__ import annotations

from robot_dynamics.dynamics.kernels.jit import njit
from robot_dynamics.dynamics.kernels.layout import LINK_COLUMNS, WORK_COLUMNS


@njit(cache=True)
def _cross(a, b):
    """a × b."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True)
def _dot(a, b):
    """a · b."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def _axpy(s, a, b):
    """s a + b."""
    return (s * a[0] + b[0], s * a[1] + b[1], s * a[2] + b[2])


@njit(cache=True)
def _add(a, b):
    """a + b."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True)
def _sym_apply(S, x):
    """S x for a symmetric S stored as (xx yy zz xy xz yz)."""
    return (
        S[0] * x[0] + S[3] * x[1] + S[4] * x[2],
        S[3] * x[0] + S[1] * x[1] + S[5] * x[2],
        S[4] * x[0] + S[5] * x[1] + S[2] * x[2],
    )


@njit(cache=True)
def _store(work, k, col, a):
    """work[k, col:col+3] = a."""
    work[k, col] = a[0]
    work[k, col + 1] = a[1]
    work[k, col + 2] = a[2]


@njit(cache=True)
def _load(work, k, col):
    """work[k, col:col+3] as a 3-tuple."""
    return (work[k, col], work[k, col + 1], work[k, col + 2])


@njit(cache=True)
def _at(x, s, k):
    """x[k] for one state (n,), x[s, k] for a batch (N, n): numba prunes the other branch at compile time."""
    if x.ndim == 1:
        return x[k]
    return x[s, k]


@njit(cache=True)
def _put(out, row, s, k, value):
    """out[row, k] = value for one state's (rows, n) block, out[row, s, k] for a batch's (rows, N, n)."""
    if out.ndim == 2:
        out[row, k] = value
    else:
        out[row, s, k] = value


@njit(cache=True, inline="always")
def unpack(packed):
    """links, loads and work: the views of a packed buffer (layout.packed_size) that the kernels take."""
    n = int(packed[0])
    loads_start, loads_end = 1 + n * LINK_COLUMNS, packed.shape[0] - n * WORK_COLUMNS
    links = packed[1:loads_start].reshape((n, LINK_COLUMNS))
    return links, packed[loads_start:loads_end], packed[loads_end:].reshape((n, WORK_COLUMNS))
