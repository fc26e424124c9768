"""The node's common input in one compiled call: a JointState's bytes → its effort_commands message's bytes, and
those of its ~/terms message when that is wanted too.

At 1 kHz the pipeline's Python (decode, checks, the model call, clamp, encode) runs between DDS work with cold
caches; one compiled call over the bytes does the same arithmetic without it. It takes only inputs whose outcome it
knows: the layout of the last input the full path accepted (the same bytes for names, counts and frame_id), finite
numbers in and out, no clamp. It is only made when the settings need nothing else per input: q̈ from the message
or zero (not differentiated), no age limits, every term in the command. Anything else goes the full path, which
gives the reasons, so that a rule stays written once: the shortcut only ever gives the full path's bytes
(test_shortcut.py checks that, bit for bit). The other outputs need the full path's Evaluation.
"""

from __future__ import annotations

import sys

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.cdr.encode import MessageTemplate
from robot_dynamics.cdr.layout import STAMP, JointStateLayout
from robot_dynamics.dynamics import fast, kernels
from robot_dynamics.dynamics.kernels.layout import TAKEN
from robot_dynamics.feedforward.acceleration import AccelerationSource
from robot_dynamics.feedforward.checks import JointMatcher
from robot_dynamics.feedforward.outputs import ALL_TERMS, EFFORT_COMMANDS, Encoder
from robot_dynamics.feedforward.settings import PipelineSettings
from robot_dynamics.model import RobotModel


class CommandShortcut:
    """For one model, output order, settings and encoder of its outputs; `learn` an accepted input's layout, then
    `messages` gives the outputs' bytes for an input of that layout, or None for the full path."""

    def __init__(
        self, kernel: fast.Kernel, order: NDArray[np.intp], bounds: NDArray[np.float64], clamp: bool,
        reads_effort: bool, encoder: Encoder,
    ) -> None:  # fmt: skip
        n = kernel.dof
        self._kernel = kernel
        self._order = np.ascontiguousarray(order, dtype=np.int64)
        self._limits = np.ascontiguousarray(bounds, dtype=np.float64)  # (2, n): lower, upper in output order
        self._clamp = clamp
        self._reads_effort = reads_effort
        self._encoder = encoder
        self._template = encoder.template(EFFORT_COMMANDS, "")
        self._state = np.zeros((3, n))
        self._block = np.zeros((kernel.rows, n))
        self._message = _buffer(self._template)
        self._terms = np.zeros(0, np.uint8)  # the layout's ~/terms message, once learned
        self.layout: JointStateLayout | None = None  # the layout taken, once learned
        self._args: tuple[object, ...] = ()
        # Compiled ahead or by the JIT (kernels.one_state): every argument is an array made here, of its types.
        self._command = kernels.one_state().command_from_message

    @classmethod
    def of(
        cls, model: RobotModel, settings: PipelineSettings, order: NDArray[np.intp], bounds: NDArray[np.float64],
        clamp: bool, encoder: Encoder,
    ) -> CommandShortcut | None:  # fmt: skip
        """The shortcut for these, or None when they need the full path for every input; bounds (2, n), the effort
        limits (lower, upper) in output order, and whether τ is clamped to them (the pipeline's rule)."""
        kernel = model.kernel
        source = settings.acceleration_source
        if (
            not isinstance(kernel, fast.Kernel)  # mimic joints, branches: the tree kernel
            or source == AccelerationSource.DIFFERENTIATE  # the differentiator keeps state from input to input
            or settings.max_input_age > 0.0  # both need the clock and compare it with the stamp
            or settings.max_input_delay > 0.0
            or not settings.all_terms
            or sys.byteorder != "little"
        ):
            return None
        return cls(kernel, order, bounds, clamp, source == AccelerationSource.MESSAGE, encoder)

    def learn(self, raw: bytes, layout: JointStateLayout, matcher: JointMatcher) -> None:
        """Take inputs of `layout` from now on: that of `raw`, an input the full path has just accepted."""
        if layout is self.layout:
            return
        self.layout = None
        if layout.order != "<":
            return
        lengths = (layout.position.count, layout.velocity.count, layout.effort.count)
        index = matcher.layout(layout.names, lengths, self._reads_effort).index
        if index is None:
            return
        ranges = np.array(layout.fixed, dtype=np.int64).reshape(-1, 2)
        expected = np.frombuffer(b"".join(raw[a:b] for a, b in layout.fixed), np.uint8)
        effort = layout.effort.offset if self._reads_effort else -1
        terms = self._encoder.template(ALL_TERMS, layout.frame_id)
        self._terms = _buffer(terms)
        fields = np.array(
            [layout.size, layout.position.offset, layout.velocity.offset, effort, STAMP.start,
             self._template.fields["data"].offset, terms.fields["effort"].offset, int(self._clamp)], dtype=np.int64,
        )  # fmt: skip
        k = self._kernel
        self._args = (
            ranges, expected, fields, np.ascontiguousarray(index, dtype=np.int64), self._order, self._limits,
            k.packed, self._state, self._block, self._message,
        )  # fmt: skip
        self.layout = layout

    def messages(self, raw: bytes, terms: bool = False) -> tuple[bytes, bytes | None] | None:
        """effort_commands' bytes for this input and, if asked, ~/terms', as the full path would encode them; None:
        take the full path."""
        if self.layout is None:
            return None
        wanted = self._terms if terms else _NONE
        if self._command(np.frombuffer(raw, np.uint8), *self._args, wanted) != TAKEN:
            return None
        return self._message.tobytes(), (self._terms.tobytes() if terms else None)


_NONE = np.zeros(0, np.uint8)  # no ~/terms message wanted


def _buffer(template: MessageTemplate) -> NDArray[np.uint8]:
    """A writable copy of a message template: the numbers and the stamp are written in, the rest stays."""
    return np.frombuffer(bytearray(template.data), np.uint8)
