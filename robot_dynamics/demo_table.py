"""The demo's fixed-width table of q, τ and its inertia, Coriolis and gravity terms per joint: printed in full by
the offline demo (`print_table`), redrawn in place with the latest sample by the live one (`LiveTable`).
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Any, TextIO

if TYPE_CHECKING:
    import numpy as np

    from robot_dynamics.model import RobotModel
    from robot_dynamics.terms import Terms


def print_table(model: RobotModel, t: np.ndarray, q: np.ndarray, terms: Terms, every: int) -> None:
    """A fixed-width table: per sample and joint, q and τ with its inertia, Coriolis and gravity terms."""
    print(_header())
    for i in range(0, len(t), every):
        for k, name in enumerate(model.joint_names):
            print(
                _row(
                    t[i],
                    name,
                    q[i, k],
                    terms.total[i, k],
                    terms.inertia[i, k],
                    terms.coriolis[i, k],
                    terms.gravity[i, k],
                )
            )


def _header() -> str:
    return f"{'t (s)':>6} {'joint':>8} {'q':>8} {'τ':>10} {'inertia':>10} {'coriolis':>10} {'gravity':>10}"


def _row(t: float, name: str, q: float, tau: float, inertia: float, coriolis: float, gravity: float) -> str:
    return f"{t:6.2f} {name:>8} {q:8.3f} {tau:10.4f} {inertia:10.4f} {coriolis:10.4f} {gravity:10.4f}"


class LiveTable:
    """The latest sample's τ and terms per joint, redrawn in place on a terminal, printed once a second otherwise."""

    def __init__(self, joints: list[str], out: TextIO = sys.stdout) -> None:
        self.joints = joints
        self.out = out
        self.tty = out.isatty()
        self.period = 0.1 if self.tty else 1.0
        self._next = 0.0
        self._drawn = 0

    def due(self, now: float) -> bool:
        return now >= self._next

    def show(
        self, now: float, t: float, q: np.ndarray, torques: Any, terms: dict[str, Any], done: int, sent: int
    ) -> None:
        self._next = now + self.period
        lines = [f"t = {t:5.2f} s   outputs received for {done}/{sent} inputs", _header()]
        for k, name in enumerate(self.joints):
            lines.append(
                _row(
                    t,
                    name,
                    q[k],
                    torques.effort[k],
                    terms["inertia"].effort[k],
                    terms["coriolis"].effort[k],
                    terms["gravity"].effort[k],
                )
            )
        if self.tty and self._drawn:
            self.out.write(f"\x1b[{self._drawn}F")  # back to the first line of the previous block, redraw over it
        self.out.write("".join(f"{line}\x1b[K\n" if self.tty else f"{line}\n" for line in lines))
        self.out.flush()
        self._drawn = len(lines)
