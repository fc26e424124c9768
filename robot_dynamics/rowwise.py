"""The compiled row-by-row loops of the batch paths (numba), apart from the modules that call them, which import
them at their first use: importing those (the node does) then does not import numba.

    rows_match       the CDR decoder's test of which rows have a layout's bytes (cdr/decode.py)
    and_finite_rows  the finite-rows screen of a batch (feedforward/checks.py)
    differentiate    the acceleration filter over successive inputs (feedforward/acceleration.py)
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True)
def rows_match(rows, template, mask, columns):
    """Row i matches when (rows[i] ^ template) & mask is zero at every column of `columns`."""
    out = np.empty(rows.shape[0], dtype=np.bool_)
    for i in range(rows.shape[0]):
        same = True
        for c in columns:
            if (rows[i, c] ^ template[c]) & mask[c]:
                same = False
                break
        out[i] = same
    return out


@njit(cache=True)
def and_finite_rows(a: NDArray[np.float64], finite: NDArray[np.bool_]) -> None:
    """finite[i] &= every a[i, k] is finite: one pass, no (N, n) temporaries (numpy's isfinite().all(axis=1)
    makes one and reduces it along the short axis)."""
    for i in range(a.shape[0]):
        if finite[i]:
            for k in range(a.shape[1]):
                if not math.isfinite(a[i, k]):
                    finite[i] = False
                    break


@njit(cache=True)
def differentiate(stamps, qd, time_constant, state_stamp, state_qd, state_qdd, started):
    """The filter over the rows in turn; the state arrays carry over between calls and are updated in place.

    Returns q̈ per row and which rows were rejected for a stamp that is not after the previous one.
    """
    n_rows, n = qd.shape
    out = np.zeros((n_rows, n))
    backwards = np.zeros(n_rows, dtype=np.bool_)
    for i in range(n_rows):
        if not started[0]:
            started[0] = True
            state_stamp[0] = stamps[i]
            for k in range(n):
                state_qd[k] = qd[i, k]
                state_qdd[k] = 0.0
            continue  # q̈ = 0 for the first input
        dt = (stamps[i] - state_stamp[0]) / 1e9
        if dt <= 0.0:
            backwards[i] = True
        else:
            alpha = dt / (dt + time_constant)
            for k in range(n):
                raw = (qd[i, k] - state_qd[k]) / dt
                state_qdd[k] = state_qdd[k] + alpha * (raw - state_qdd[k])
                out[i, k] = state_qdd[k]
        state_stamp[0] = stamps[i]
        for k in range(n):
            state_qd[k] = qd[i, k]
    return out, backwards
