"""What the bench/ scripts share: what they print about the machine, and where example-robot-data's URDFs are."""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

PANDA_URDF = "panda_description/urdf/panda.urdf"  # relative to example-robot-data's robots/ directory


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo, or what platform knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def describe() -> str:
    """The line the scripts print about the machine: CPU, CPUs, system and Python."""
    return (
        f"{cpu_model()}, {os.cpu_count()} CPUs, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}"
    )


def robots_dir() -> Path | None:
    """example-robot-data's robots/ directory (the wheel puts it under its cmeel prefix), or None if not installed.

    A bench/test dependency only: the package itself never needs it.
    """
    for base in [Path(sys.prefix), *map(Path, sys.path)]:
        for root in (base / "share", base / "cmeel.prefix" / "share"):
            candidate = root / "example-robot-data" / "robots"
            if (candidate / PANDA_URDF).is_file():
                return candidate
    return None
