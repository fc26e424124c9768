"""numba's disk cache of the kernels follows every source they are compiled from (dynamics/kernels/cache.py).

numba alone checks a cached kernel against the kernel's own file: the test edits a helper in algebra.py that
tip_pose (configuration.py) reaches through the forward pass (forward.py), in a copy of the package, and reads
tip_pose in fresh processes, with the package's guard and, to show what the guard prevents, without it.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import robot_dynamics

PACKAGE = Path(robot_dynamics.__file__).parent

# One revolute joint about z with every fixed frame the identity: the tip pose's T[0, 0] is cos(q).
PROBE = """
import numpy as np
from robot_dynamics.dynamics import kernels as k
identity = (1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
packed = np.zeros(k.packed_size(1))
packed[0] = 1
links, loads, _ = k.unpack(packed)
links[0, k.FRAME : k.FRAME + 12] = identity
loads[k.LOAD_TIP : k.LOAD_TIP + 12] = identity
T = np.empty((4, 4))
k.tip_pose(packed, np.zeros(1), T)
print(repr(float(T[0, 0])), sum(k.tip_pose.stats.cache_hits.values()))
"""


def _tip_pose_in_a_fresh_process(root: Path) -> tuple[float, int]:
    """T[0, 0] of the probe at q = 0 with the package under `root`, and how many kernels came from the cache."""
    env = {key: value for key, value in os.environ.items() if key != "NUMBA_CACHE_DIR"}  # the copy's __pycache__
    result = subprocess.run(
        [sys.executable, "-c", PROBE],
        env={**env, "PYTHONPATH": str(root)},
        cwd=root,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr
    value, hits = result.stdout.split()
    return float(value), int(hits)


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1, f"{old!r} not found once in {path.name}"
    path.write_text(text.replace(old, new))


@pytest.fixture
def copy(tmp_path):
    shutil.copytree(PACKAGE, tmp_path / "robot_dynamics", ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


def test_an_edited_helper_reaches_a_cached_kernel_of_another_module(copy):
    kernels = copy / "robot_dynamics" / "dynamics" / "kernels"
    assert _tip_pose_in_a_fresh_process(copy) == (1.0, 0)  # compiled, and cached

    _edit(kernels / "algebra.py", "return x[k]\n", "return x[k] + 1.0\n")  # every joint now reads q + 1
    value, hits = _tip_pose_in_a_fresh_process(copy)
    assert value == pytest.approx(math.cos(1.0)) and hits == 0  # the guard cleared the cache: compiled again

    assert _tip_pose_in_a_fresh_process(copy) == (value, 1)  # unchanged sources: the cache is kept and loaded

    # Without the guard numba keeps the machine code of tip_pose, whose own file did not change.
    _edit(kernels / "jit.py", "\nclear_if_stale()", "\npass")
    _edit(kernels / "algebra.py", "return x[k] + 1.0\n", "return x[k] + 2.0\n")
    assert _tip_pose_in_a_fresh_process(copy) == (value, 1)  # stale: still cos(1), not cos(2)
