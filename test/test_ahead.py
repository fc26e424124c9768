"""The node's kernels compiled ahead of time (dynamics/kernels/ahead.py): the JIT's results bit for bit, loaded only
when up to date, and with them the node's process does not import numba."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np
import pytest
from bagutil import panda_urdf
from conftest_ros import CONFIG, ros_env  # noqa: F401 (fixtures)

from robot_dynamics import load_model
from robot_dynamics.cdr.encode import jointstates
from robot_dynamics.dynamics import fast, kernels
from robot_dynamics.dynamics.kernels import ahead
from robot_dynamics.feedforward.pipeline import FeedforwardPipeline
from robot_dynamics.feedforward.settings import PipelineSettings
from robot_dynamics.sources import default_model_path

PANDA = str(panda_urdf())  # the example-robot-data wheel's file, found without the ament index
ARM = load_model(default_model_path())


@pytest.fixture(scope="module")
def compiled():
    """The installed module; built into the package first when the sources changed since the install (as the
    install step does), so that the node tests of this run use it too."""
    module = ahead.load()
    if module is None:
        ahead.build()
        module = ahead.load()
    assert module is not None, "ahead.build() left no loadable module"
    return module


@pytest.fixture
def chosen(compiled, monkeypatch):
    """This process chooses the compiled module for the test's duration (as the node's executable does)."""
    monkeypatch.setattr(ahead, "_chosen", [compiled])
    return compiled


def _models():
    panda = load_model(PANDA, tip_link="panda_hand")
    n = panda.dof
    return {
        "two-link arm": ARM,
        "Panda": panda,
        "Panda with friction, a wrench and drives": panda.with_friction(0.2, 0.4)
        .with_wrench([1.0, -2.0, 0.5], [0.1, 0.0, -0.3])
        .with_drives(gear_ratio=np.linspace(20, 50, n), rotor_inertia=1e-5, viscous=1e-3, coulomb_positive=0.01),
    }


MODELS = _models()


@pytest.mark.parametrize("name", list(MODELS))
@pytest.mark.parametrize("zeroed", [False, True])
def test_the_terms_equal_the_jits_bit_for_bit(compiled, name, zeroed):
    model = MODELS[name]
    kernel, n = model.kernel, model.dof
    rng = np.random.default_rng(len(name))
    for _ in range(20):
        q, qd, qdd = rng.uniform(-3, 3, (3, n))
        jit, aot = np.zeros((kernel.rows, n)), np.zeros((kernel.rows, n))
        kernels.inverse_dynamics(kernel.packed, q, qd, qdd, jit, zeroed)
        compiled.inverse_dynamics(kernel.packed, q, qd, qdd, aot, zeroed)
        assert aot.tobytes() == jit.tobytes()
    Q, QD, QDD = (np.ascontiguousarray(a) for a in rng.uniform(-3, 3, (3, 17, n)))
    jit, aot = np.zeros((kernel.rows, 17, n)), np.zeros((kernel.rows, 17, n))
    kernels.inverse_dynamics(kernel.packed, Q, QD, QDD, jit, zeroed)
    compiled.inverse_dynamics_batch(kernel.packed, Q, QD, QDD, aot, zeroed)
    assert aot.tobytes() == jit.tobytes()


@pytest.mark.parametrize("name", list(MODELS))
def test_a_model_built_after_the_choice_gives_the_jits_terms_and_refuses_alike(chosen, name):
    jit_model = MODELS[name]
    model = jit_model.with_gravity(jit_model.gravity)  # a new value: bound to the compiled module now
    assert model._terms.__qualname__.startswith("_ahead_terms_call")
    assert jit_model._terms.__qualname__.startswith("terms_call")
    n = model.dof
    rng = np.random.default_rng(1)
    for shape in [(n,), (5, n), (200, n)]:  # one state, a small batch, one for the pool (the JIT's)
        q, qd, qdd = rng.uniform(-2, 2, (3, *shape))
        for name_ in ("total", "inertia", "coriolis", "gravity", "friction", "external", "drive"):
            assert (
                getattr(model.inverse_dynamics(q, qd, qdd), name_).tobytes()
                == getattr(jit_model.inverse_dynamics(q, qd, qdd), name_).tobytes()
            ), name_
    q = rng.uniform(-2, 2, n)
    odd = (list(q), q.astype(np.float32), np.asfortranarray(np.stack([q, q]))[0])  # converted first, as by the JIT
    assert model.inverse_dynamics(*odd).total.tobytes() == jit_model.inverse_dynamics(*odd).total.tobytes()
    with pytest.raises(Exception, match="NaN or Inf") as refused:
        model.inverse_dynamics(q, q, np.full(n, np.nan))
    with pytest.raises(type(refused.value)):
        jit_model.inverse_dynamics(q, q, np.full(n, np.nan))
    with pytest.raises(Exception, match="shape") as refused:
        model.inverse_dynamics(q[:-1], q[:-1], q[:-1])


@pytest.mark.parametrize("name", list(MODELS))
def test_the_mass_matrix_equals_the_jits_bit_for_bit(compiled, chosen, name):
    model = MODELS[name]
    rng = np.random.default_rng(3)
    for q in rng.uniform(-3, 3, (20, model.dof)):
        jit, aot = np.empty((model.dof, model.dof)), np.empty((model.dof, model.dof))
        kernels.mass_matrix(model.kernel.packed, q, jit)
        compiled.mass_matrix(model.kernel.packed, q, aot)
        assert aot.tobytes() == jit.tobytes()
        assert fast.mass_matrix(model.kernel, q).tobytes() == jit.tobytes()  # the compiled module's, chosen


def test_unpack_and_block_rows_are_the_jits(compiled):
    for model in MODELS.values():
        packed = model.kernel.packed
        for a, b in zip(compiled.unpack(packed), kernels.unpack(packed)):
            assert np.shares_memory(a, packed) and a.shape == b.shape and a.tobytes() == b.tobytes()
        loads = kernels.unpack(packed)[1]
        assert compiled.block_rows(loads, model.dof) == kernels.block_rows(loads, model.dof) == model.kernel.rows


@pytest.mark.parametrize("name", list(MODELS))
def test_the_nodes_shortcut_gives_the_jits_bytes(chosen, name):
    """The same messages through a pipeline built with the compiled module and one built with the JIT (whose
    shortcut test_shortcut.py checks against the full path): the same bytes, and the same inputs left over."""
    jit_model = MODELS[name]
    settings = PipelineSettings(clamp_to_effort_limits=True)
    aot_pipeline = FeedforwardPipeline(jit_model.with_gravity(jit_model.gravity), settings=settings)
    ahead._chosen.clear()  # the JIT's, built after the choice is undone (monkeypatch restores the list after)
    jit_pipeline = FeedforwardPipeline(jit_model, settings=settings)
    assert aot_pipeline._shortcut._command is not jit_pipeline._shortcut._command
    n = jit_model.dof
    rng = np.random.default_rng(7)
    q, qd, qdd = rng.uniform(-1, 1, (3, 300, n))
    qdd[::9] *= 100  # some clamped: left to the full path
    qd[5, 0] = np.nan  # not finite: left to the full path
    stamps = 1_000_000_000 + np.arange(300, dtype=np.int64)
    raws = [r.tobytes() for r in jointstates(stamps, jit_model.joint_names, position=q, velocity=qd, effort=qdd).rows()]
    for pipeline in (aot_pipeline, jit_pipeline):
        pipeline.evaluate_serialized(raws[0])  # learn the layout
    left = 0
    for i, raw in enumerate(raws):
        out = aot_pipeline.shortcut(raw, terms=i % 2 == 0)
        assert out == jit_pipeline.shortcut(raw, terms=i % 2 == 0)
        left += out is None
    assert 0 < left < 100  # both outcomes were exercised


def test_the_differentiator_equals_the_jits_bit_for_bit(chosen, monkeypatch):
    """acceleration_source differentiate: batches and single inputs, stamps that go back among them, the filter's
    state carried over; through the compiled copy and through the JIT's, from the same start."""
    from robot_dynamics.feedforward import acceleration
    from robot_dynamics.feedforward.acceleration import Differentiator

    rng = np.random.default_rng(3)
    stamps = np.cumsum(rng.integers(500_000, 1_500_000, 400)).astype(np.int64)
    stamps[[50, 51, 200]] -= 5_000_000  # a jump back (then on from there), and another
    qd = rng.standard_normal((400, 7))

    def run() -> tuple[list[np.ndarray], list[object]]:
        d = Differentiator(12.0, 7)
        batches = [d.update(stamps[a:b], qd[a:b]) for a, b in ((0, 1), (1, 90), (90, 300))]
        ones = [d.update_one(int(stamps[k]), qd[k]) for k in range(300, 400)]
        arrays = [q for q, _ in batches] + [o for o in ones if isinstance(o, np.ndarray)]
        return arrays, [sorted(r) for _, r in batches] + [type(o).__name__ for o in ones]

    assert acceleration._filter() is chosen.differentiate
    ahead_arrays, ahead_rejected = run()
    monkeypatch.setattr(ahead, "_chosen", [])
    assert acceleration._filter() is not chosen.differentiate
    jit_arrays, jit_rejected = run()
    assert ahead_rejected == jit_rejected and ahead_rejected[1:3] == [[49], [110]]
    assert len(ahead_arrays) == len(jit_arrays)
    for a, b in zip(ahead_arrays, jit_arrays):
        assert a.tobytes() == b.tobytes()
    with pytest.raises(ValueError, match="shape"):  # the compiled copy checks no shapes: the caller does
        Differentiator(12.0, 7).update(stamps[:3], qd[:3, :6])


def test_only_an_up_to_date_module_is_loaded(compiled, tmp_path):
    for path in (ahead.module_path(), ahead.module_path().with_name(ahead.STAMP)):
        shutil.copy(path, tmp_path)
    assert ahead.load(tmp_path) is not None
    stamp = tmp_path / ahead.STAMP
    stamp.write_text(stamp.read_text()[::-1])  # compiled from other sources, another numba or another CPU
    assert ahead.load(tmp_path) is None
    stamp.unlink()
    assert ahead.load(tmp_path) is None
    assert ahead.load(tmp_path / "nowhere") is None


def test_warm_if_stale_builds_only_for_sources_it_has_not_built_or_failed_for(compiled, tmp_path):
    """`./dev` runs `python -m robot_dynamics.warm --if-stale` at every run: a no-op while the module is current."""
    from robot_dynamics import warm

    assert warm.stale(tmp_path)  # no module: build
    (tmp_path / warm.FAILED).write_text(ahead.stamp())
    assert not warm.stale(tmp_path)  # a build failed for these sources here: not again at every run
    (tmp_path / warm.FAILED).write_text("other sources")
    assert warm.stale(tmp_path)
    for name in (ahead.module_path(ahead.PACKAGE).name, ahead.STAMP):
        shutil.copy(ahead.PACKAGE / name, tmp_path / name)
    assert not warm.stale(tmp_path)  # current
    built = ahead.module_path(ahead.PACKAGE).stat().st_mtime_ns
    assert warm.main(["--if-stale"]) == 0
    assert ahead.module_path(ahead.PACKAGE).stat().st_mtime_ns == built  # nothing was built


def test_the_thread_pool_size_is_found_as_numba_finds_it():
    assert fast._pool_size() == numba.config.NUMBA_NUM_THREADS
    assert fast._MAX_CHUNKS == 4 * numba.config.NUMBA_NUM_THREADS


@pytest.mark.parametrize("source", ["message", "differentiate"])
def test_a_process_that_chose_them_serves_the_panda_without_importing_numba(compiled, source):
    """The node's path in a fresh process: its model, its pipeline, the warm-up and inputs through the full path
    and the shortcut, with numba never imported; q̈ from the messages or differentiated."""
    code = f"""
import sys
from robot_dynamics.dynamics.kernels import ahead
assert ahead.choose()
import numpy as np
from robot_dynamics import load_model
from robot_dynamics.cdr.encode import jointstates
from robot_dynamics.feedforward.pipeline import FeedforwardPipeline
from robot_dynamics.feedforward.acceleration import AccelerationSource
from robot_dynamics.feedforward.settings import PipelineSettings
from robot_dynamics.warm import warm_node_path
model = load_model({PANDA!r}, tip_link="panda_hand")
settings = PipelineSettings(acceleration_source=AccelerationSource({source!r}))
warm_node_path(model, settings)
pipeline = FeedforwardPipeline(model, settings=settings)
z = np.full((1, model.dof), 0.3)
for k in range(1, 4):
    raw = jointstates(np.full(1, k * 10**6), model.joint_names, position=z, velocity=k * z, effort=z).rows()[0]
    pipeline.evaluate_serialized(raw.tobytes())
if settings.acceleration_source == AccelerationSource.MESSAGE:
    assert pipeline.shortcut(raw.tobytes(), terms=True) is not None
print(sorted(m for m in sys.modules if m.split(".")[0] in ("numba", "llvmlite")))
"""
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"


@pytest.mark.parametrize("source", ["message", "differentiate"])
def test_the_node_started_by_its_executable_loads_neither_numba_nor_llvm(compiled, ros_env, source):
    """Its warm-up before the ready line runs the differentiator too, when q̈ is differentiated."""
    args = ["--params-file", str(CONFIG / "two_link_arm_node.yaml"), "-p", "publish_mass_matrix:=true"]
    args += ["-p", f"acceleration_source:={source}"]
    process = ros_env.node("ahead", args).start()
    try:
        start = time.monotonic()
        while "]: ready: " not in process.output() and time.monotonic() - start < 60.0 and process.running():
            time.sleep(0.05)
        ready = [line for line in process.output().splitlines() if "]: ready: " in line]
        assert ready, process.output()
        assert ready[0].endswith("kernels compiled ahead"), ready[0]
        maps = Path(f"/proc/{process.pid}/maps").read_text()
        loaded = sorted({line.split()[-1] for line in maps.splitlines() if "numba" in line or "llvmlite" in line})
        assert loaded == [], loaded
    finally:
        process.stop()
