"""The compiled O(n) kernels (dynamics/fast.py) against the lecture's explicit O(n⁴) form, on random chains.

The kernels are reached as users reach them: RobotModel's methods, or dynamics.fast with `model.kernel`.

Agreement is required to 1e-10 relative to max(1, max |reference|). Chains mix revolute and prismatic joints with
random unit axes, rotated `before`/`after` frames and physically valid, rotated bodies; gravity points anywhere.
"""

from __future__ import annotations

import dataclasses
import itertools
import subprocess
import sys

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robot_dynamics.dynamics import explicit, fast
from robot_dynamics.errors import ModelError, StateError
from robot_dynamics.model import Joint, RigidBody, RobotModel
from robot_dynamics.spatial import PRISMATIC, REVOLUTE, rpy_matrix, trans, transform
from robot_dynamics.terms import Terms

RTOL = 1e-10


# ====================================================================== random chains (self-contained on purpose)
def rotation(rng: np.random.Generator) -> np.ndarray:
    return rpy_matrix(rng.uniform(-np.pi, np.pi, 3))


def body(rng: np.random.Generator) -> RigidBody:
    """A solid box of random sides, turned at random, centre of mass anywhere near the frame: valid by construction."""
    m = rng.uniform(0.1, 4.0)
    a, b, c = rng.uniform(0.02, 0.5, 3) ** 2
    R = rotation(rng)
    return RigidBody(m, rng.uniform(-0.3, 0.3, 3), R @ (m / 12 * np.diag([b + c, a + c, a + b])) @ R.T)


def joint(rng: np.random.Generator, name: str, kind: int) -> Joint:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    before = transform(rotation(rng), rng.uniform(-0.4, 0.4, 3))
    after = transform(rotation(rng), rng.uniform(-0.2, 0.2, 3))
    return Joint.of(name, kind, axis, before, after)


def chain_model(seed: int, dof: int, kinds: str = "mixed") -> RobotModel:
    """A random chain; kinds 'mixed' (about a third prismatic), 'revolute' or 'prismatic'."""
    rng = np.random.default_rng(seed)
    share = {"mixed": 0.35, "revolute": 0.0, "prismatic": 1.0}[kinds]
    joints = [joint(rng, f"j{k}", PRISMATIC if rng.uniform() < share else REVOLUTE) for k in range(dof)]
    bodies = [body(rng) for _ in range(dof)]
    tip = transform(rotation(rng), rng.uniform(-0.2, 0.2, 3))
    return RobotModel(joints, bodies, gravity=rng.normal(size=3) * 6.0, tip=tip)


def state(seed: int, dof: int, batch: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(10_000 + seed)
    shape = (dof,) if batch is None else (batch, dof)
    return rng.uniform(-3, 3, shape), rng.uniform(-3, 3, shape), rng.uniform(-6, 6, shape)


def lagrange(model: RobotModel, q, qd, qdd) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(D q̈, h, C) from the public call, the production kernel."""
    t = model.inverse_dynamics(q, qd, qdd)
    return t.inertia, t.coriolis, t.gravity


def assert_close(actual: np.ndarray, reference: np.ndarray, rtol: float = RTOL, what: str = "") -> None:
    """max |actual − reference| ≤ rtol · max(1, max |reference|)."""
    actual, reference = np.asarray(actual), np.asarray(reference)
    assert actual.shape == reference.shape, f"{what}: shape {actual.shape} != {reference.shape}"
    scale = max(1.0, float(np.max(np.abs(reference)))) if reference.size else 1.0
    error = float(np.max(np.abs(actual - reference))) if reference.size else 0.0
    assert error <= rtol * scale, f"{what}: max error {error:.3e} > {rtol:g} × {scale:.3e}"


CASES = [(seed, dof, kinds) for dof in (1, 2, 12) for seed, kinds in ((1, "mixed"), (2, "revolute"), (3, "prismatic"))]
CASES += [(4, 3, "mixed"), (5, 5, "mixed"), (6, 7, "mixed"), (7, 7, "revolute")]


# ====================================================================== single states
@pytest.mark.parametrize("seed, dof, kinds", CASES)
def test_terms_match_explicit(seed, dof, kinds):
    model = chain_model(seed, dof, kinds)
    for s in range(3):
        q, qd, qdd = state(100 * seed + s, dof)
        reference = explicit.lagrange_terms(model.chain, q, qd, qdd)
        ours = lagrange(model, q, qd, qdd)
        for name, a, b in zip(("inertia", "coriolis", "gravity"), ours, reference):
            assert a.shape == (dof,) and a.dtype == np.float64
            assert_close(a, b, what=f"{name}, {dof} joints ({kinds})")


@pytest.mark.parametrize("seed, dof, kinds", CASES)
def test_mass_matrix_matches_explicit(seed, dof, kinds):
    model = chain_model(seed, dof, kinds)
    q, _, _ = state(seed, dof)
    assert_close(model.mass_matrix(q), explicit.mass_matrix(model.chain, q), what="D(q)")


@pytest.mark.parametrize("seed, dof, kinds", CASES)
def test_tip_jacobian_matches_explicit(seed, dof, kinds):
    model = chain_model(seed, dof, kinds)
    q, _, _ = state(seed, dof)
    assert_close(model.tip_jacobian(q), explicit.tip_jacobian(model.chain, q), what="tip Jacobian")


@pytest.mark.parametrize("seed, dof, kinds", CASES)
def test_tip_pose_matches_explicit(seed, dof, kinds):
    model = chain_model(seed, dof, kinds)
    q, _, _ = state(seed, dof)
    assert_close(model.tip_pose(q), explicit.link_poses(model.chain, q)[-1] @ model.chain.tip, what="tip")


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), dof=st.integers(1, 8))
def test_terms_match_explicit_on_arbitrary_chains(seed, dof):
    model = chain_model(seed, dof)
    q, qd, qdd = state(seed, dof)
    for a, b in zip(lagrange(model, q, qd, qdd), explicit.lagrange_terms(model.chain, q, qd, qdd)):
        assert_close(a, b)
    assert_close(model.mass_matrix(q), explicit.mass_matrix(model.chain, q))


def test_public_model_call_uses_the_fast_kernel_and_agrees():
    model = chain_model(8, 6)
    q, qd, qdd = state(8, 6)
    fast_terms = model.inverse_dynamics(q, qd, qdd)
    explicit_terms = model.inverse_dynamics(q, qd, qdd, method="explicit")
    for name in ("inertia", "coriolis", "gravity", "total"):
        assert_close(getattr(fast_terms, name), getattr(explicit_terms, name), what=name)
    assert_close(model.mass_matrix(q), model.mass_matrix(q, method="explicit"))


def test_the_fast_entry_point_gives_the_models_terms_and_fills_a_given_output():
    """fast.inverse_dynamics's rows are the model's Terms, τ added in Terms' order; `out` is filled, not replaced;
    terms_call(kernel), the same bound to the kernel, gives the same bytes.

    A plain chain (no friction, wrench or drives) has a 4-row block (D q̈, h, C, τ), written whole by the kernel's
    copy of the pass without that work, so a fresh block and a caller's `out` agree bit for bit; a loaded chain
    has all 7 rows, the drive row zero without drives, and its fresh block agrees with a given `out` too."""
    plain = chain_model(9, 5)
    loaded = plain.with_friction(0.2, 0.1).with_wrench([1.0, 0.0, -2.0], [0.0, 0.3, 0.0])
    assert (plain.kernel.rows, loaded.kernel.rows) == (4, 7)
    for model, batch in itertools.product((plain, loaded), (None, 3, 70)):  # one state; the short path; the pool
        q, qd, qdd = state(9, 5, batch=batch)
        block = fast.inverse_dynamics(model.kernel, q, qd, qdd)
        assert fast.terms_call(model.kernel)(q, qd, qdd).tobytes() == block.tobytes()
        terms = model.inverse_dynamics(q, qd, qdd)
        assert block.shape[0] == model.kernel.rows
        assert terms.names == (Terms.PLAIN_NAMES if model is plain else Terms.NAMES)
        for row, name in enumerate(terms.names):
            np.testing.assert_array_equal(block[row], getattr(terms, name))
        parts = [getattr(terms, name) for name in ("inertia", "coriolis", "gravity", "friction", "external")]
        np.testing.assert_array_equal(terms.total, parts[0] + parts[1] + parts[2] + parts[3] + parts[4])
        assert not terms.drive.any()  # no drives: the drive term is zero and τ is the sum of the other five
        assert terms.friction.any() == terms.external.any() == (model is loaded)
        reference = model.inverse_dynamics(q, qd, qdd, method="explicit")
        for name in Terms.NAMES:
            assert_close(getattr(terms, name), getattr(reference, name), what=name)
        out = np.full_like(block, np.nan)
        assert fast.inverse_dynamics(model.kernel, q, qd, qdd, out=out) is out
        assert out.tobytes() == block.tobytes()
    with pytest.raises(StateError, match="output block does not fit"):  # a plain chain's block has 4 rows
        fast.inverse_dynamics(plain.kernel, q[0], qd[0], qdd[0], out=np.empty((7, 5)))
    q = state(9, 5)[0]
    D = np.empty((5, 5))
    assert fast.mass_matrix(model.kernel, q, out=D) is D and np.array_equal(D, model.mass_matrix(q))
    with pytest.raises(StateError, match="out must be a writeable C-contiguous float64 array"):
        fast.mass_matrix(model.kernel, q, out=np.empty((5, 5), dtype=np.float32))
    with pytest.raises(StateError, match="output block does not fit"):
        fast.inverse_dynamics(model.kernel, q, q, q, out=np.empty((7, 4)))


@pytest.mark.parametrize("frame", ["tip", "base"])
def test_feedforward_kernel_adds_friction_and_the_wrench_as_the_reference_does(frame):
    """One compiled pass for all five terms: τ_f and Jᵀw as numpy and the Jacobian give them (method='explicit')."""
    viscous, coulomb = [0.3, 0.0, 0.1, 0.5, 0.0, 0.2], [0.0, 0.0, 1.5, 0.4, 0.0, 0.7]
    model = chain_model(12, 6).with_friction(viscous=viscous, coulomb=coulomb, smoothing=0.05)
    model = model.with_wrench([2.0, -1.0, 4.0], [0.3, 0.0, -0.6], frame=frame)
    q, qd, qdd = state(12, 6)
    qd[2] = 0.01  # inside the tanh's smoothing band
    fast_terms = model.inverse_dynamics(q, qd, qdd)
    reference = model.inverse_dynamics(q, qd, qdd, method="explicit")
    for name in ("inertia", "coriolis", "gravity", "friction", "external", "total"):
        assert_close(getattr(fast_terms, name), getattr(reference, name), what=name)
    # joints 2 and 5 have no friction: exactly +0.0, not the −0.0 that 0 · (−q̇) would give
    assert (
        fast_terms.friction[1] == 0.0
        and fast_terms.friction[4] == 0.0
        and not np.signbit(fast_terms.friction[[1, 4]]).any()
    )
    added = fast_terms.inertia + fast_terms.coriolis + fast_terms.gravity + fast_terms.friction + fast_terms.external
    np.testing.assert_array_equal(fast_terms.total, added)  # Terms' own order of addition
    np.testing.assert_array_equal(model.external_term(q), fast_terms.external)  # the public call gives the same bits


def test_feedforward_batch_rows_are_the_single_results_bit_for_bit():
    """The bag tools rely on it: a batch through the thread pool gives each row exactly the node's numbers, for a
    loaded chain and for a plain one (its 4-row block)."""
    plain = chain_model(13, 7)
    loaded = plain.with_friction(0.2, 0.6, smoothing=0.02).with_wrench([1.0, 2.0, -3.0], [0.1, -0.2, 0.3], frame="tip")
    Q, Qd, Qdd = state(13, 7, batch=300)  # above the parallel threshold
    for model in (plain, loaded):
        batch = model.inverse_dynamics(Q, Qd, Qdd)
        for i in (0, 1, 150, 299):
            row = model.inverse_dynamics(Q[i], Qd[i], Qdd[i])
            for name in Terms.NAMES:
                assert getattr(batch, name)[i].tobytes() == getattr(row, name).tobytes(), (i, name)
        np.testing.assert_array_equal(model.external_term(Q)[150], batch.external[150])
    assert not plain.external_term(Q).any()


def test_a_kernel_refuses_loads_and_tables_of_the_wrong_shape():
    model = chain_model(14, 3)
    with pytest.raises(
        ModelError,
        match=r"friction must be \(3, 3\), the wrench \(7,\) and the drives \(3, 4\), got "
        r"\(2, 3\)",
    ):
        fast.Kernel.of(model.chain, np.zeros((2, 3)), np.zeros(7))
    with pytest.raises(ModelError, match=r"got \(3, 3\), \(6,\) and \(3, 4\)"):
        fast.Kernel.of(model.chain, np.zeros((3, 3)), np.zeros(6))
    with pytest.raises(ModelError, match=r"got \(3, 3\), \(7,\) and \(3, 3\)"):
        fast.Kernel.of(model.chain, np.zeros((3, 3)), np.zeros(7), np.zeros((3, 3)))
    k = model.kernel
    with pytest.raises(ModelError, match=r"Kernel.packed must be a C-contiguous float64 array of shape \(192,\)"):
        fast.Kernel(k.packed[:-1].copy(), k.chunk_work, k.dof, k.rows)
    with pytest.raises(ModelError, match=r"Kernel.chunk_work must be"):
        fast.Kernel(k.packed, k.chunk_work[:, :2].copy(), k.dof, k.rows)
    with pytest.raises(ModelError, match=r"Kernel.packed must start with the number of joints, 3"):
        fast.Kernel(np.concatenate([[4.0], k.packed[1:]]), k.chunk_work, k.dof, k.rows)
    with pytest.raises(ModelError, match=r"Kernel.rows must be 4 for these loads"):
        fast.Kernel(k.packed, k.chunk_work, k.dof, 7)


# ====================================================================== batches
@pytest.mark.parametrize("dof", [1, 2, 7, 12])
def test_batch_matches_explicit_row_by_row(dof):
    model = chain_model(20 + dof, dof)
    Q, Qd, Qdd = state(dof, dof, batch=4)
    ours = lagrange(model, Q, Qd, Qdd)
    reference = explicit.lagrange_terms(model.chain, Q, Qd, Qdd)
    for a, b in zip(ours, reference):
        assert a.shape == (4, dof)
        assert_close(a, b)
    assert_close(model.mass_matrix(Q), explicit.mass_matrix(model.chain, Q))


@pytest.mark.parametrize("batch", [1, 5, 64, 257])  # below and above the size where the thread pool takes over
@pytest.mark.parametrize("dof", [1, 2, 12])
def test_batch_equals_single_samples(dof, batch):
    model = chain_model(30 + dof, dof)
    Q, Qd, Qdd = state(batch, dof, batch=batch)
    inertia, coriolis, gravity = lagrange(model, Q, Qd, Qdd)
    D = model.mass_matrix(Q)
    J = model.tip_jacobian(Q)
    T = model.tip_pose(Q)
    assert inertia.shape == coriolis.shape == gravity.shape == (batch, dof)
    assert D.shape == (batch, dof, dof) and J.shape == (batch, 6, dof)
    for s in range(batch):
        row = lagrange(model, Q[s], Qd[s], Qdd[s])
        for a, b in zip((inertia[s], coriolis[s], gravity[s]), row):
            assert_close(a, b, rtol=1e-14)
        assert_close(D[s], model.mass_matrix(Q[s]), rtol=1e-14)
        assert_close(J[s], model.tip_jacobian(Q[s]), rtol=1e-14)
        assert_close(T[s], model.tip_pose(Q[s]), rtol=1e-14)


def test_parallel_batch_equals_serial_batch():
    model = chain_model(40, 9)
    Q, Qd, Qdd = state(40, 9, batch=500)
    parallel = lagrange(model, Q, Qd, Qdd)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)  # the batch then runs the one-thread kernel
    try:
        serial = lagrange(model, Q, Qd, Qdd)
    finally:
        numba.set_num_threads(threads)
    for a, b in zip(parallel, serial):
        assert_close(a, b, rtol=1e-14)


def test_empty_batch():
    model = chain_model(41, 3)
    Q = np.zeros((0, 3))
    for term in lagrange(model, Q, Q, Q):
        assert term.shape == (0, 3)
    assert model.mass_matrix(Q).shape == (0, 3, 3)


# ====================================================================== the physics, independently of explicit.py
def test_pendulum_and_prismatic_lift_by_hand():
    """One revolute link: C = m g l cos q, D = I_zz + m l²; one vertical slider: C = m g, D = m, h = 0."""
    m, l, g = 2.0, 0.7, 9.81
    izz = 0.05
    pendulum = RobotModel(
        [Joint("hinge", REVOLUTE, np.array([0.0, 0.0, 1.0]), np.eye(4), np.eye(4))],
        [RigidBody(m, np.array([l, 0.0, 0.0]), np.diag([0.01, izz, izz]))],
        gravity=(0.0, -g, 0.0),
    )
    q, qd, qdd = np.array([0.3]), np.array([1.7]), np.array([-2.0])
    inertia, coriolis, gravity = lagrange(pendulum, q, qd, qdd)
    assert_close(gravity, [m * g * l * np.cos(0.3)], rtol=1e-14)
    assert_close(inertia, [(izz + m * l * l) * -2.0], rtol=1e-14)
    assert_close(coriolis, [0.0], rtol=1e-14)

    slider = RobotModel(
        [Joint("lift", PRISMATIC, np.array([0.0, 0.0, 1.0]), trans(0.1, 0.2, 0.3), np.eye(4))],
        [RigidBody(m, np.array([0.1, -0.2, 0.05]), np.diag([0.02, 0.03, 0.04]))],
        gravity=(0.0, 0.0, -g),
    )
    inertia, coriolis, gravity = lagrange(slider, q, qd, qdd)
    assert_close(gravity, [m * g], rtol=1e-14)
    assert_close(inertia, [m * -2.0], rtol=1e-14)
    assert_close(coriolis, [0.0], rtol=1e-14)


@pytest.mark.parametrize("dof", [2, 7, 12])
def test_mass_matrix_is_symmetric_positive_definite_and_gives_the_inertia_term(dof):
    model = chain_model(50 + dof, dof)
    q, qd, qdd = state(50, dof)
    D = model.mass_matrix(q)
    np.testing.assert_array_equal(D, D.T)
    assert np.linalg.eigvalsh(D)[0] > 0.0
    inertia, _, _ = lagrange(model, q, qd, qdd)
    assert_close(inertia, D @ qdd, rtol=1e-12)


# ====================================================================== tables per model
def test_a_reconfigured_model_has_its_own_tables_and_the_old_one_keeps_its_own():
    model = chain_model(60, 5)
    q, qd, qdd = state(60, 5)
    before = lagrange(model, q, qd, qdd)
    moved = model.with_gravity((1.0, 2.0, -3.0)).with_payload(1.5, (0.05, 0.0, 0.1), (0.01, 0.0, 0.0, 0.02, 0.0, 0.03))
    after = lagrange(moved, q, qd, qdd)
    reference = explicit.lagrange_terms(moved.chain, q, qd, qdd)
    for a, b, old, again in zip(after, reference, before, lagrange(model, q, qd, qdd)):
        assert_close(a, b)
        assert not np.allclose(a, old)  # the change is visible: nothing stale was reused
        np.testing.assert_array_equal(again, old)  # and the original still computes its own numbers
    assert not np.shares_memory(moved.kernel.packed, model.kernel.packed)  # scratch is never shared between models


def test_bad_shapes_and_non_finite_states_raise_instead_of_reading_out_of_bounds():
    model = chain_model(70, 4)
    q = np.zeros(4)
    bad = [
        (fast.inverse_dynamics, (np.zeros(3), np.zeros(3), np.zeros(3))),
        (fast.inverse_dynamics, (q, np.zeros(5), q)),
        (fast.inverse_dynamics, (np.zeros((2, 4)), np.zeros((3, 4)), np.zeros((2, 4)))),
        (fast.inverse_dynamics, (q, np.array([0.0, np.nan, 0.0, 0.0]), q)),
        (fast.inverse_dynamics, (np.full((70, 4), np.inf), np.zeros((70, 4)), np.zeros((70, 4)))),
        (fast.mass_matrix, (np.zeros(5),)),
        (fast.mass_matrix, (np.array([[0.0, 0.0, np.nan, 0.0]]),)),
        (fast.tip_jacobian, (np.zeros((2, 3)),)),
        (fast.tip_jacobian, (np.full(4, np.nan),)),
        (fast.tip_pose, (np.zeros(3),)),
    ]
    for function, args in bad:
        with pytest.raises(StateError):
            function(model.kernel, *args)


def test_states_of_mixed_dimensions_are_refused_without_compiling_a_kernel_for_them():
    """(N, n) beside (n,) goes to the batch path's kernels only in one layout: refused by name, nothing compiled."""
    from robot_dynamics.dynamics import kernels

    model = chain_model(43, 3)
    Q = np.zeros((200, 3))  # a batch big enough for the parallel kernel
    model.inverse_dynamics(Q, Q, Q)
    before = len(kernels.inverse_dynamics_parallel.signatures)
    with pytest.raises(StateError, match="qd has shape"):
        model.inverse_dynamics(Q, np.zeros(3), Q)
    assert len(kernels.inverse_dynamics_parallel.signatures) == before


def test_a_non_unit_axis_is_refused():
    """Joint.of normalises an axis; a Chain built by hand with a non-unit one is refused by the kernel's tables."""
    model = RobotModel(
        [Joint.of("j", REVOLUTE, np.array([0.0, 0.0, 2.0]), np.eye(4), np.eye(4))],
        [RigidBody(1.0, np.zeros(3), np.eye(3) * 0.01)],
    )
    assert model.chain.axes[0] == pytest.approx([0.0, 0.0, 1.0])
    chain = dataclasses.replace(model.chain, axes=np.array([[0.0, 0.0, 2.0]]))
    with pytest.raises(ModelError, match="unit"):
        fast.Kernel.of(chain)


def test_import_loads_only_the_single_thread_terms_kernel_and_needs_no_pinocchio():
    """The terms' single-thread kernel exists for its two layouts only; every other kernel waits for its first call."""
    code = (
        "import sys, robot_dynamics.dynamics.fast, robot_dynamics.dynamics.kernels as k; "
        "assert len(k.inverse_dynamics.signatures) == 2 and not k.inverse_dynamics_parallel.signatures; "
        "assert not k.mass_matrix.signatures and not k.tree_inverse_dynamics.signatures; "
        "assert 'pinocchio' not in sys.modules; print('ok')"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stderr
