"""Properties of the model on random chains drawn by hypothesis (fast form; the explicit form is checked elsewhere)."""

from __future__ import annotations

import numpy as np
from chains import random_model, random_state
from hypothesis import given, settings
from hypothesis import strategies as st

chains = st.tuples(st.integers(0, 2**32 - 1), st.integers(1, 9))


@settings(max_examples=40, deadline=None)
@given(chains)
def test_mass_matrix_is_symmetric_positive_definite(seed_dof):
    seed, dof = seed_dof
    rng = np.random.default_rng(seed)
    model = random_model(rng, dof)
    D = model.mass_matrix(random_state(rng, dof)[0])
    assert np.allclose(D, D.T, rtol=0, atol=1e-12 * max(1.0, np.abs(D).max()))
    assert np.linalg.eigvalsh(D)[0] > 0.0


@settings(max_examples=40, deadline=None)
@given(chains)
def test_kinetic_energy_is_half_qd_D_qd_and_inertia_term_is_D_qdd(seed_dof):
    """D q̈ from the inverse dynamics equals the mass matrix times q̈; the Coriolis term does no work at q̇ = 0."""
    seed, dof = seed_dof
    rng = np.random.default_rng(seed)
    model = random_model(rng, dof)
    q, qd, qdd = random_state(rng, dof)
    terms = model.inverse_dynamics(q, qd, qdd)
    D = model.mass_matrix(q)
    assert np.allclose(terms.inertia, D @ qdd, rtol=1e-10, atol=1e-10)
    still = model.inverse_dynamics(q, np.zeros(dof), qdd)
    assert np.allclose(still.coriolis, 0.0, atol=1e-12)
    # h is quadratic in q̇: doubling q̇ quadruples it
    doubled = model.inverse_dynamics(q, 2 * qd, qdd)
    assert np.allclose(doubled.coriolis, 4 * terms.coriolis, rtol=1e-10, atol=1e-10)


@settings(max_examples=25, deadline=None)
@given(chains, st.integers(2, 6))
def test_power_balance_holds_along_random_sine_trajectories(seed_dof, harmonics):
    """q̇ᵀ(τ − C) = d/dt(q̇ᵀ D q̇ / 2), with the time derivative by a fourth-order central difference."""
    seed, dof = seed_dof
    rng = np.random.default_rng(seed)
    model = random_model(rng, dof)
    from robot_dynamics.trajectory import SineTrajectory

    trajectory = SineTrajectory(
        rng.uniform(-1, 1, dof), rng.uniform(0.1, 1, dof), rng.uniform(0.1, harmonics, dof), rng.uniform(0, 6, dof)
    )
    t, dt = float(rng.uniform(0, 3)), 1e-4

    def kinetic(time: float) -> float:
        q, qd, _ = trajectory.at(time)
        return 0.5 * qd @ model.mass_matrix(q) @ qd

    q, qd, qdd = trajectory.at(t)
    terms = model.inverse_dynamics(q, qd, qdd)
    power = qd @ (terms.total - terms.gravity)
    rate = (-kinetic(t + 2 * dt) + 8 * kinetic(t + dt) - 8 * kinetic(t - dt) + kinetic(t - 2 * dt)) / (12 * dt)
    assert abs(power - rate) <= 1e-6 * max(1.0, abs(rate))


@settings(max_examples=25, deadline=None)
@given(chains, st.integers(1, 20))
def test_batch_results_equal_row_by_row_results(seed_dof, samples):
    seed, dof = seed_dof
    rng = np.random.default_rng(seed)
    model = random_model(rng, dof)
    q, qd, qdd = random_state(rng, dof, batch=samples)
    batch = model.inverse_dynamics(q, qd, qdd)
    for i in range(samples):
        row = model.inverse_dynamics(q[i], qd[i], qdd[i])
        assert np.allclose(batch.total[i], row.total, rtol=1e-13, atol=1e-12)
        assert np.allclose(batch.coriolis[i], row.coriolis, rtol=1e-13, atol=1e-12)
