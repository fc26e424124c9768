"""Where `process` writes besides the output bag: staged files (moved into place only when complete), the CSV,
the plot, and the progress bar."""

from __future__ import annotations

import math
import os
import shutil
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.bags.bagfile import BagError
from robot_dynamics.feedforward.evaluation import BatchEvaluation
from robot_dynamics.files import writable_path
from robot_dynamics.terms import Terms


class StagedPath:
    """A file or bag written beside its final path and moved there on `commit`; removed if never committed."""

    def __init__(self, final: Path) -> None:
        self.final = Path(final)
        if self.final.exists():
            raise BagError(f"{self.final} exists already: choose another output or remove it")
        writable_path(self.final, "output")
        self._dir = Path(tempfile.mkdtemp(prefix=f".{self.final.name}.", suffix=".incomplete", dir=self.final.parent))
        self.path = self._dir / self.final.name  # same name: a bag names its storage file after its directory

    def commit(self) -> None:
        if self.final.exists():
            raise BagError(f"{self.final} appeared while processing: the result is left in {self.path}")
        os.replace(self.path, self.final)
        shutil.rmtree(self._dir, ignore_errors=True)

    def discard(self) -> None:
        shutil.rmtree(self._dir, ignore_errors=True)


class CsvSink:
    """One row per processed message: times, then each quantity for each joint (shortest exact float text)."""

    def __init__(self, path: Path, joint_names: Sequence[str], terms: Sequence[str]) -> None:
        self.staged = StagedPath(path)
        self.quantities = ("position", "velocity", "acceleration", "effort_command", *terms)
        header = ["bag_time_ns", "stamp_ns", "t"] + [f"{q}.{j}" for q in self.quantities for j in joint_names]
        self._file: IO[str] = open(self.staged.path, "w", newline="")
        self._file.write(",".join(header) + "\n")
        self._t0: int | None = None

    def write(self, result: BatchEvaluation, log_ns: NDArray[np.int64]) -> None:
        if not result.count:
            return
        if self._t0 is None:
            self._t0 = int(result.stamp_ns[0])
        columns: dict[str, NDArray[np.float64]] = {
            "position": result.position,
            "velocity": result.velocity,
            "acceleration": result.acceleration,
            "effort_command": result.command,
        }
        values = np.hstack([columns[q] if q in columns else getattr(result.terms, q) for q in self.quantities]).tolist()
        t = ((result.stamp_ns - self._t0) / 1e9).tolist()
        lines = [
            f"{a},{b},{c!r}," + ",".join(map(repr, row))
            for a, b, c, row in zip(log_ns[result.index].tolist(), result.stamp_ns.tolist(), t, values)
        ]
        self._file.write("\n".join(lines) + "\n")

    def commit(self) -> None:
        self._file.close()
        self.staged.commit()

    def discard(self) -> None:
        self._file.close()
        self.staged.discard()


@dataclass
class PlotData:
    """What the plot needs, gathered batch by batch."""

    stamps: list[NDArray[np.int64]] = field(default_factory=list)
    positions: list[NDArray[np.float64]] = field(default_factory=list)
    terms: list[Terms] = field(default_factory=list)
    measured: list[NDArray[np.float64]] = field(default_factory=list)  # measured effort (NaN: none), when any

    def add(self, result: BatchEvaluation, measured: NDArray[np.float64] | None = None) -> None:
        if result.count:
            self.stamps.append(result.stamp_ns)
            self.positions.append(result.position)
            self.terms.append(result.terms)
            self.measured.append(np.full(result.position.shape, np.nan) if measured is None else measured)

    def write(self, path: Path, joint_names: Sequence[str], title: str) -> Path:
        from robot_dynamics.plots import plot_terms

        stamps = np.concatenate(self.stamps)
        t = (stamps - stamps[0]) / 1e9
        names = ("inertia", "coriolis", "gravity", "friction", "external", "drive")
        terms = Terms(*(np.concatenate([getattr(x, f) for x in self.terms]) for f in names))
        measured = np.concatenate(self.measured)
        staged = StagedPath(path)
        try:
            plot_terms(
                staged.path,
                t,
                terms,
                list(joint_names),
                q=np.concatenate(self.positions),
                title=title,
                measured=measured if np.isfinite(measured).any() else None,
            )
            staged.commit()
        except BaseException:
            staged.discard()
            raise
        return path


class Progress:
    """A one-line progress bar on a terminal (nothing otherwise): messages read, rate, time left.

    `update` may come from the reading thread, many times a second; the line is redrawn at most every REDRAW s.
    """

    WIDTH = 30
    REDRAW = 0.1  # s

    def __init__(self, total: int, enabled: bool, stream: IO[str] | None = None) -> None:
        self.total = max(total, 1)
        self.enabled = enabled
        self.stream = sys.stderr if stream is None else stream
        self.done = 0
        self._t0 = time.perf_counter()
        self._drawn = -math.inf
        self._lock = threading.Lock()

    def update(self, count: int) -> None:
        with self._lock:
            self.done += count
            now = time.perf_counter()
            if self.enabled and (now - self._drawn >= self.REDRAW or self.done >= self.total):
                self._drawn = now
                self._draw(now)

    def line(self, now: float) -> str:
        fraction = min(self.done / self.total, 1.0)
        bar = "#" * int(fraction * self.WIDTH)
        elapsed = max(now - self._t0, 1e-9)
        rate = self.done / elapsed
        left = (self.total - self.done) / rate if rate > 0 else math.inf
        eta = "--:--" if not math.isfinite(left) else f"{int(left) // 60:d}:{int(left) % 60:02d}"
        return f"[{bar:<{self.WIDTH}}] {fraction:6.1%}  {self.done}/{self.total} messages  {rate:,.0f} msg/s  ETA {eta}"

    def _draw(self, now: float) -> None:
        self.stream.write("\r" + self.line(now) + "\x1b[K")
        self.stream.flush()

    def interject(self, text: str) -> None:
        """A line of its own (a warning) above the bar."""
        with self._lock:
            if self.enabled:
                self.stream.write("\r\x1b[K")
            self.stream.write(text + "\n")
            if self.enabled:
                self._draw(time.perf_counter())
            self.stream.flush()

    def finish(self) -> None:
        if self.enabled:
            with self._lock:
                self._draw(time.perf_counter())
                self.stream.write("\n")
                self.stream.flush()
