"""numba's decorators for the modules with compiled code, imported from here so that the stale-cache guard
(cache.py) has run before the first of those modules loads a function from numba's cache, whichever it is."""

from __future__ import annotations

from numba import njit, prange, types

from robot_dynamics.dynamics.kernels.cache import clear_if_stale

clear_if_stale()

__all__ = ["njit", "prange", "types"]
