"""Compile every numba kernel once and leave the machine code in numba's disk cache: part of the install.

    python -m robot_dynamics.warm               # what an install runs
    python -m robot_dynamics.warm --if-stale    # only if a source changed since (./dev, at every run)

`./dev` runs it after installing into the venv, and setup.py after a `colcon build` (or pip) install, so that the
node's first start loads cached kernels instead of compiling them. With `--if-stale` it does nothing while the
compiled module is up to date, nor after a build that already failed for the same sources (a machine without a
C compiler), so that an edited kernel is compiled again at the next `./dev` run instead of leaving the node on
the JIT. Each kernel is compiled for the argument types
the package calls it with: one state and a batch (serial and parallel), with and without an output given. Then the
node's kernels are compiled ahead of time into an extension module (dynamics/kernels/ahead.py): with it, the node's
process does not import numba at all.
"""

from __future__ import annotations

import sys
import time
from contextlib import suppress
from pathlib import Path
from typing import Any

import numpy as np

from robot_dynamics.dynamics.kernels import ahead
from robot_dynamics.text import one_line

MIMIC_URDF = """<robot name="warm">
  <link name="base"/>
  <link name="a"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="b"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/></joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/>
    <mimic joint="j1" multiplier="2" offset="0.1"/></joint>
</robot>"""


def warm_node_path(model: Any, settings: Any = None, mass_matrix: bool = False) -> None:
    """One input through a throwaway pipeline of the node's (its full path, then the compiled shortcut when the
    settings allow it), and D(q) if asked: numba's compile, or its cache load, happens now, not on the first input."""
    from robot_dynamics.cdr.encode import jointstates
    from robot_dynamics.feedforward.acceleration import AccelerationSource, Differentiator
    from robot_dynamics.feedforward.pipeline import FeedforwardPipeline

    z = np.zeros((1, model.dof))
    raw = jointstates(np.ones(1, np.int64), model.joint_names, position=z, velocity=z, effort=z).rows()[0].tobytes()
    pipeline = FeedforwardPipeline(model, settings=settings)
    pipeline.evaluate_serialized(raw)
    pipeline.shortcut(raw, terms=True)
    if settings is None or settings.acceleration_source == AccelerationSource.DIFFERENTIATE:
        Differentiator(1.0, model.dof).update_one(0, z[0])
    if mass_matrix:
        model.mass_matrix(z[0])


def warm_up() -> list[str]:
    """Call each compiled kernel with the argument types of its real callers; the names of what was compiled."""
    from robot_dynamics.cdr.decode import decode_jointstates
    from robot_dynamics.cdr.encode import jointstates
    from robot_dynamics.dynamics import fast
    from robot_dynamics.feedforward.acceleration import Differentiator
    from robot_dynamics.feedforward.checks import finite_rows
    from robot_dynamics.sources import default_model_path, load_model

    model = load_model(default_model_path())
    warm_node_path(model)
    n = model.dof
    loaded = model.with_friction(0.1, 0.2).with_wrench([1.0, 0.0, 0.0])
    for rows in (None, 4, 256):  # one state; a batch too small for the thread pool; one that uses it
        shape = (n,) if rows is None else (rows, n)
        z = np.zeros(shape)
        for m in (model, loaded):
            terms = m.inverse_dynamics(z, z, z)
            fast.inverse_dynamics(m.kernel, z, z, z, out=m.kernel.block(*shape[:-1]))
        model.mass_matrix(z)
        model.tip_jacobian(z)
        model.tip_pose(z)
    assert np.isfinite(terms.total).all()
    finite_rows(np.zeros((3, n)), np.full((3, n), np.nan))
    d = Differentiator(1.0, n)
    d.update_one(0, np.zeros(n))
    d.update(np.arange(1, 4, dtype=np.int64), np.zeros((3, n)))
    mimic = load_model(MIMIC_URDF)  # the tree kernels: a chain with a mimic joint takes them
    z = np.zeros(mimic.dof)
    mimic.inverse_dynamics(z, z, z)
    mimic.inverse_dynamics(np.zeros((4, mimic.dof)), np.zeros((4, mimic.dof)), np.zeros((4, mimic.dof)))
    mimic.mass_matrix(z)
    for count in (2, 3):  # (N, size) rows compared as 32-bit words, and as bytes when the size is not a multiple of 4
        names = ["a"] * count
        rows = jointstates(np.arange(4), names, position=np.zeros((4, count)), velocity=np.zeros((4, count))).rows()
        decode_jointstates([r.tobytes() for r in rows] + [rows[0].tobytes()[:-1] + b"\x01"])
    return [
        "inverse_dynamics",
        "mass_matrix",
        "tip_jacobian",
        "tip_pose",
        "the tree kernels",
        "differentiator",
        "finite-rows screen",
        "cdr decoder",
        "the node's shortcut",
    ]


FAILED = "_ahead.failed"  # beside the module: the stamp of the sources a build failed for here


def stale(directory: Path = ahead.PACKAGE) -> bool:
    """Whether the node's compiled module is out of date (or missing) and no build failed for these sources."""
    if ahead.load(directory) is not None:
        return False
    try:
        return (directory / FAILED).read_text() != ahead.stamp()
    except OSError:
        return True


def main(argv: list[str] | None = None) -> int:
    if "--if-stale" in (sys.argv[1:] if argv is None else argv):
        if not stale():
            return 0
        print("robot_dynamics.warm: the node's compiled kernels are older than their sources: compiling again")
    _forget_failure()
    t0 = time.perf_counter()
    try:
        done = warm_up()
    except Exception as exc:
        _failed()
        print(
            f"robot_dynamics.warm: the kernels were not compiled ahead ({type(exc).__name__}: {exc}); the first "
            "start of the node will compile them",
            file=sys.stderr,
        )
        return 1
    print(f"robot_dynamics.warm: compiled and cached {', '.join(done)} in {time.perf_counter() - t0:.1f} s")
    t0 = time.perf_counter()
    try:
        built = ahead.build()
    except Exception as exc:  # a machine without a C compiler: the node then imports numba and loads its cache
        _failed()
        why = f"{type(exc).__name__}: {one_line(exc, last=True)}" if str(exc).strip() else type(exc).__name__
        print(
            f"robot_dynamics.warm: the node's kernels were not compiled ahead ({why}); the node will use numba's "
            "cached kernels, and start slower",
            file=sys.stderr,
        )
        return 1
    print(f"robot_dynamics.warm: compiled the node's kernels ahead into {built} in {time.perf_counter() - t0:.1f} s")
    return 0


def _failed() -> None:
    with suppress(OSError):  # a read-only install: --if-stale will try again
        (ahead.PACKAGE / FAILED).write_text(ahead.stamp())


def _forget_failure() -> None:
    with suppress(OSError):  # a read-only install, where the build itself will fail and say so
        (ahead.PACKAGE / FAILED).unlink(missing_ok=True)


if __name__ == "__main__":
    sys.exit(main())
