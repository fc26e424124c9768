"""`PipelineSettings`: the per-input behaviour of the feedforward pipeline that the node's runtime parameters
change (where q̈ comes from, the filter, clamping, the input checks' limits, the command's terms).

No numpy here: the node's configuration (`ros.config`) makes these before the pipeline is loaded.
"""

from __future__ import annotations

from dataclasses import dataclass

from robot_dynamics.feedforward.choices import TERMS, AccelerationSource


@dataclass(frozen=True)
class PipelineSettings:
    """The per-input behaviour that runtime parameters change."""

    acceleration_source: AccelerationSource = AccelerationSource.MESSAGE
    cutoff_hz: float = 50.0
    clamp_to_effort_limits: bool = True
    max_input_age: float = 0.0  # s; 0 = no limit (the node's clock: not applied offline)
    max_input_delay: float = 0.0  # s beyond the quickest inputs' delay; 0 = no limit (not applied offline)
    command_terms: tuple[str, ...] = TERMS  # the terms summed into the command, in TERMS order

    @property
    def all_terms(self) -> bool:
        return set(self.command_terms) == set(TERMS)
