"""The choices that parameters name — where q̈ comes from, the terms of τ — as plain enums and tuples.

No numpy and no numba here: the parameter declarations (and so `inverse_dynamics_node --help`) load at once.
`acceleration` and `outputs` re-export these names where the pipeline uses them.
"""

from __future__ import annotations

from enum import Enum


class AccelerationSource(str, Enum):
    """Where q̈ comes from."""

    MESSAGE = "message"  # the JointState's effort array carries q̈ (desired states)
    DIFFERENTIATE = "differentiate"  # from successive velocities and stamps, low-pass filtered (measured states)
    ZERO = "zero"


TERMS = ("inertia", "coriolis", "gravity", "friction", "external", "drive")  # the terms of τ, in the order summed
