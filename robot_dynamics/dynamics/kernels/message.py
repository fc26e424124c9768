"""One state read from a serialized message, its terms, and τ written into another message: a single compiled call
for the node's common input (feedforward/shortcut.py lays out the offsets and the templates; see there).

The bytes are read as they are laid out: the input's layout is a set of byte ranges that must hold exactly the
bytes of a message already accepted, and three float64 arrays at known offsets (little-endian, as this machine).
Anything unexpected — another layout, a NaN or Inf in or out, a clamp — is left to the pipeline's full path, which
gives the reason: this call only takes inputs whose outcome it knows is the full path's.
"""

from __future__ import annotations

import numpy as np

from robot_dynamics.dynamics.kernels.algebra import unpack
from robot_dynamics.dynamics.kernels.checks import _all_finite
from robot_dynamics.dynamics.kernels.jit import njit
from robot_dynamics.dynamics.kernels.layout import (
    CLAMP,
    CLAMPED,
    DATA,
    EFFORT,
    NOT_TAKEN,
    PLAIN_ROWS,
    PLAIN_TOTAL,
    POSITION,
    ROW_CORIOLIS,
    ROW_GRAVITY,
    ROW_INERTIA,
    ROW_TOTAL,
    ROWS,
    SIZE,
    STAMP,
    TAKEN,
    TERMS_DATA,
    VELOCITY,
)
from robot_dynamics.dynamics.kernels.terms import _samples_into

NS = 1_000_000_000
# The terms message holds the block's rows (ROWS of them, in the full block's order), then the command. Where each
# of those rows is in a plain chain's block (PLAIN_ROWS: D q̈, h, C, τ); −1: a load's row, zero.
_IN_PLAIN_BLOCK = (ROW_INERTIA, ROW_CORIOLIS, ROW_GRAVITY, -1, -1, -1, PLAIN_TOTAL)


@njit(cache=True, inline="always")
def _double(raw, at):
    return raw[at : at + 8].view(np.float64)[0]


@njit(cache=True)
def command_from_message(raw, ranges, expected, fields, index, order, limits, packed, state, block, message, terms):
    """TAKEN with τ (in output order) written into `message` at fields[DATA] — and, unless `terms` is empty, the
    input's stamp, every term, τ and the command into `terms` at fields[TERMS_DATA]; NOT_TAKEN or CLAMPED otherwise.

    raw, the input's bytes; ranges (r, 2) and expected, the layout's byte ranges and their bytes end to end; index
    (n,), each model joint's place in the message's arrays; order (n,), the model joint of each output; limits
    (2, n), the effort limits (lower, upper) in output order; packed, the chain's tables and scratch in one buffer
    (layout.packed_size); state (3, n) and block (rows, n), scratch.
    """
    if raw.shape[0] != fields[SIZE]:
        return NOT_TAKEN
    j = 0
    for r in range(ranges.shape[0]):
        for b in range(ranges[r, 0], ranges[r, 1]):
            if raw[b] != expected[j]:
                return NOT_TAKEN
            j += 1
    n = index.shape[0]
    for k in range(n):
        at = 8 * index[k]
        state[0, k] = _double(raw, fields[POSITION] + at)
        state[1, k] = _double(raw, fields[VELOCITY] + at)
        state[2, k] = _double(raw, fields[EFFORT] + at) if fields[EFFORT] >= 0 else 0.0
    if not _all_finite(state):
        return NOT_TAKEN
    links, loads, work = unpack(packed)
    _samples_into(links, loads, state[0], state[1], state[2], block, work, 0, 1, False)
    total = block[block.shape[0] - 1]
    if not _all_finite(total):
        return NOT_TAKEN
    for i in range(n):
        tau = total[order[i]]
        if fields[CLAMP] != 0 and not (limits[0, i] <= tau <= limits[1, i]):
            return CLAMPED  # the full path clamps it, counts it and says so
        message[fields[DATA] + 8 * i : fields[DATA] + 8 * i + 8].view(np.float64)[0] = tau
    if terms.shape[0] != 0 and not _terms_into(raw, block, order, terms, fields[STAMP], fields[TERMS_DATA]):
        return NOT_TAKEN
    return TAKEN


@njit(cache=True, inline="always")
def _terms_into(raw, block, order, terms, stamp, at):
    """The stamp and the rows of the terms message; False for a stamp the full path would first normalise."""
    nanosec = raw[stamp + 4 : stamp + 8].view(np.uint32)[0]
    if nanosec >= NS:
        return False
    terms[stamp : stamp + 8] = raw[stamp : stamp + 8]
    n = order.shape[0]
    plain = block.shape[0] == PLAIN_ROWS
    for r in range(ROWS + 1):
        row = min(r, ROW_TOTAL)  # the last row, the command, is τ
        if plain:
            row = _IN_PLAIN_BLOCK[row]
        for i in range(n):
            value = 0.0 if row < 0 else block[row, order[i]]  # τ as commanded: the input was not clamped
            put = at + 8 * (n * r + i)
            terms[put : put + 8].view(np.float64)[0] = value
    return True
