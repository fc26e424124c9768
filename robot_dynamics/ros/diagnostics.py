"""What the node counts and reports: inputs, rejections by reason, clamps, timing percentiles → DiagnosticArray.

Everything here is plain Python/numpy except `diagnostic_array`, which builds the message. Time comes in as
arguments (monotonic nanoseconds), so the counters are testable without a clock.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.feedforward.checks import Reason, Rejection

OK, WARN, ERROR = 0, 1, 2  # diagnostic_msgs/DiagnosticStatus levels (bytes in the message)


class TimingWindow:
    """Durations (ns) since the last `take()`, in a preallocated ring: no allocation on the 1 kHz path."""

    def __init__(self, capacity: int = 8192) -> None:
        self._ring = np.zeros(capacity, dtype=np.int64)
        self._count = 0

    def add(self, duration_ns: int) -> None:
        self._ring[self._count % len(self._ring)] = duration_ns
        self._count += 1

    def take(self) -> NDArray[np.int64]:
        """The durations recorded since the last take (the newest `capacity` of them), and start afresh."""
        n = min(self._count, len(self._ring))
        out = self._ring[:n].copy()
        self._count = 0
        return out


def percentiles_us(durations_ns: NDArray[np.int64], qs: Sequence[float] = (50.0, 99.0)) -> list[float] | None:
    """Percentiles in microseconds, or None without samples."""
    if len(durations_ns) == 0:
        return None
    return [float(v) / 1e3 for v in np.percentile(durations_ns, qs)]


class Throttle:
    """At most one warning per key per period; the warning says how many were held back in between."""

    def __init__(self, period_ns: int) -> None:
        self.period_ns = period_ns
        self._last: dict[str, int] = {}
        self._held: Counter[str] = Counter()

    def allow(self, key: str, now_ns: int) -> int | None:
        """None: stay quiet. Otherwise warn now; the number is how many were held back since the last warning."""
        last = self._last.get(key)
        if last is not None and now_ns - last < self.period_ns:
            self._held[key] += 1
            return None
        self._last[key] = now_ns
        held = self._held.pop(key, 0)
        return held


@dataclass
class Counts:
    """Totals since start."""

    received: int = 0
    processed: int = 0
    shortcut: int = 0  # of them through the compiled shortcut (feedforward.shortcut)
    rejected: Counter[Reason] = field(default_factory=Counter)
    clamped_messages: int = 0
    clamped_joints: Counter[str] = field(default_factory=Counter)
    last_rejection: Rejection | None = None

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())


class NodeStatistics:
    """The node's counters and timings, and the key/value pairs of its status, computed once per period."""

    def __init__(self, joint_names: Sequence[str] = ()) -> None:
        self.counts = Counts()
        self.joint_names = list(joint_names)
        self.compute = TimingWindow()  # input received → effort_commands published
        self.callback = TimingWindow()  # the whole callback, every output published
        self.last_processed_ns = 0  # monotonic time of the last processed input (the input timeout's reference)
        self._period_start_ns: int | None = None
        self._received_at_start = 0
        self._rejected_at_start = 0
        self._clamped_at_start = 0

    # -------------------------------------------------------------- the 1 kHz path
    def received(self) -> None:
        self.counts.received += 1

    def rejected(self, rejection: Rejection) -> None:
        self.counts.rejected[rejection.reason] += 1
        self.counts.last_rejection = rejection

    def processed(self, clamped: NDArray[np.bool_] | None, compute_ns: int, callback_ns: int) -> None:
        """One processed input; `clamped`, which joints its command clamped (None: one the shortcut took, which
        never clamps)."""
        self.counts.processed += 1
        self.last_processed_ns = time.monotonic_ns()
        if clamped is None:
            self.counts.shortcut += 1
        elif clamped.any():
            self.counts.clamped_messages += 1
            for k in np.flatnonzero(clamped):
                self.counts.clamped_joints[self.joint_names[k]] += 1
        self.compute.add(compute_ns)
        self.callback.add(callback_ns)

    # -------------------------------------------------------------- once per period
    def status(
        self, now_ns: int, *, model_line: str, settings_line: str, waiting_for: str = ""
    ) -> tuple[int, str, list[tuple[str, str]]]:
        """(level, message, key/value pairs) for the period that ends now; starts the next period."""
        c = self.counts
        start = self._period_start_ns
        elapsed = (now_ns - start) / 1e9 if start is not None else 0.0
        received = c.received - self._received_at_start
        rejected = c.rejected_total - self._rejected_at_start
        clamped = c.clamped_messages - self._clamped_at_start
        self._period_start_ns = now_ns
        self._received_at_start, self._rejected_at_start, self._clamped_at_start = (
            c.received,
            c.rejected_total,
            c.clamped_messages,
        )
        rate = received / elapsed if elapsed > 0 else 0.0
        compute = percentiles_us(self.compute.take())
        callback = percentiles_us(self.callback.take())

        if waiting_for:
            level, message = WARN, f"waiting for {waiting_for}"
        elif rejected or clamped:
            parts = [f"{rejected} input(s) rejected"] if rejected else []
            parts += [f"{clamped} command(s) clamped to effort limits"] if clamped else []
            level, message = WARN, ", ".join(parts) + f" in the last {elapsed:.1f} s"
        elif c.received == 0:
            level, message = OK, "waiting for joint_states"
        elif received == 0:
            level, message = WARN, "no joint_states in the last period"
        else:
            level, message = OK, f"{rate:.0f} Hz"

        def us(values: list[float] | None, i: int) -> str:
            return "n/a" if values is None else f"{values[i]:.1f}"

        pairs = [
            ("model", model_line),
            ("settings", settings_line),
            ("input rate (Hz)", f"{rate:.1f}"),
            ("compute time p50 (us)", us(compute, 0)),
            ("compute time p99 (us)", us(compute, 1)),
            ("callback time p50 (us)", us(callback, 0)),
            ("callback time p99 (us)", us(callback, 1)),
            ("messages received", str(c.received)),
            ("messages processed", str(c.processed)),
            ("messages through the shortcut", str(c.shortcut)),
            ("rejected", str(c.rejected_total)),
        ]
        pairs += [(f"rejected: {reason.value}", str(c.rejected[reason])) for reason in Reason]
        pairs.append(("last rejection", str(c.last_rejection) if c.last_rejection else ""))
        pairs.append(("effort-limit clamps", str(sum(c.clamped_joints.values()))))
        pairs.append(("clamped messages", str(c.clamped_messages)))
        pairs += [(f"clamped: {name}", str(c.clamped_joints[name])) for name in self.joint_names]
        return level, message, pairs


def settings_summary(c: Any) -> str:
    """The runtime settings of a node configuration (ros.config), in one line of /diagnostics."""
    cutoff = f" (cut-off {c.differentiation.cutoff_frequency:g} Hz)" if c.acceleration_source == "differentiate" else ""
    return (
        f"acceleration_source {c.acceleration_source}{cutoff}"
        f", clamp_to_effort_limits {str(c.clamp_to_effort_limits).lower()}, max_input_age {c.max_input_age:g} s"
        f", max_input_delay {c.max_input_delay:g} s"
        f", terms_decimation {c.terms_decimation}, executor {c.executor}"
        f", command_terms {'+'.join(c.settings().command_terms)}"
    )


def diagnostic_array(
    stamp: object, name: str, hardware_id: str, level: int, message: str, pairs: list[tuple[str, str]]
) -> object:
    """diagnostic_msgs/DiagnosticArray with one status."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    status = DiagnosticStatus(
        level=bytes([level]),
        name=name,
        message=message,
        hardware_id=hardware_id,
        values=[KeyValue(key=k, value=v) for k, v in pairs],
    )
    out = DiagnosticArray(status=[status])
    out.header.stamp = stamp
    return out


def values_of(array_msg: object) -> dict[str, str]:
    """The key/value pairs of a DiagnosticArray's first status, as a dict (for tests and tools)."""
    status = array_msg.status[0]  # type: ignore[attr-defined]
    return {kv.key: kv.value for kv in status.values}
