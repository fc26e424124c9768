"""The explicit form against its closed form and the model's identities (docs/model.md#two-link-arm, #identities)."""

from __future__ import annotations

import numpy as np
import pytest
from chains import random_model, random_state

import robot_dynamics
from robot_dynamics.dynamics import explicit

L1, L2, M1, M2, R, G = 0.5, 0.4, 3.0, 2.0, 0.03, 9.81


def lecture_terms(q, qd, qdd):
    """The lecture's final slides for the two-link arm, term by term: (inertia, coriolis, gravity)."""
    c1, c2, s2, c12 = np.cos(q[0]), np.cos(q[1]), np.sin(q[1]), np.cos(q[0] + q[1])
    D11 = (M1 / 3 + M2) * L1**2 + M2 * L2**2 / 3 + M2 * L1 * L2 * c2 + R**2 * (M1 + M2) / 4
    D12 = M2 * L2**2 / 3 + M2 * R**2 / 4 + M2 * L1 * L2 * c2 / 2
    D22 = M2 * L2**2 / 3 + M2 * R**2 / 4
    inertia = np.array([D11 * qdd[0] + D12 * qdd[1], D12 * qdd[0] + D22 * qdd[1]])
    coriolis = np.array(
        [-M2 * L1 * L2 * s2 * qd[0] * qd[1] - M2 * L1 * L2 * s2 * qd[1] ** 2 / 2, M2 * L1 * L2 * s2 * qd[0] ** 2 / 2]
    )
    gravity = np.array([M1 * G * L1 * c1 / 2 + M2 * G * L1 * c1 + M2 * G * L2 * c12 / 2, M2 * G * L2 * c12 / 2])
    return inertia, coriolis, gravity


def close(a, b, rtol=1e-10):
    """|a − b| ≤ rtol · max(1, |b|), elementwise-norm style."""
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) <= rtol * max(1.0, float(np.max(np.abs(b))))


@pytest.fixture(scope="module")
def arm():
    return robot_dynamics.load_model(robot_dynamics.default_model_path())


@pytest.mark.parametrize("method", ["explicit", "fast"])
def test_two_link_arm_matches_the_lecture_closed_form_term_by_term(arm, method):
    rng = np.random.default_rng(29)
    for _ in range(200):
        q, qd, qdd = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-4, 4, 2), rng.uniform(-10, 10, 2)
        terms = arm.inverse_dynamics(q, qd, qdd, method=method)
        inertia, coriolis, gravity = lecture_terms(q, qd, qdd)
        assert close(terms.inertia, inertia)
        assert close(terms.coriolis, coriolis)
        assert close(terms.gravity, gravity)
        assert close(terms.total, inertia + coriolis + gravity)


def test_two_link_coefficients_are_the_slides(arm):
    rng = np.random.default_rng(2)
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, 2)
        D, h, C = arm.coefficients(q)
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        assert D[0, 1] == pytest.approx(M2 * L2**2 / 3 + M2 * R**2 / 4 + M2 * L1 * L2 * c2 / 2, rel=1e-12)
        assert D[1, 1] == pytest.approx(M2 * L2**2 / 3 + M2 * R**2 / 4, rel=1e-12)
        # h_111 = 0, h_112 = h_121 = −½ m2 L1 L2 s2, h_122 = −½ m2 L1 L2 s2, h_211 = ½ m2 L1 L2 s2, h_2cd = 0 otherwise
        half = M2 * L1 * L2 * s2 / 2
        assert np.allclose(h[0], [[0.0, -half], [-half, -half]], atol=1e-13)
        assert np.allclose(h[1], [[half, 0.0], [0.0, 0.0]], atol=1e-13)
        assert C[1] == pytest.approx(M2 * G * L2 * np.cos(q.sum()) / 2, rel=1e-12, abs=1e-13)


def test_the_lecture_U_matrices_are_derivatives_of_T(arm):
    """U_jk = ∂T_j/∂q_k and U_jkm = ∂U_jk/∂q_m, checked by central differences."""
    q = np.array([0.4, -1.1])
    L = explicit.LectureTerms(arm.chain, q)
    eps = 1e-6
    for j in (1, 2):
        for k in (1, 2):
            dq = np.zeros(2)
            dq[k - 1] = eps
            Tp = explicit.LectureTerms(arm.chain, q + dq).T[j]
            Tm = explicit.LectureTerms(arm.chain, q - dq).T[j]
            assert np.allclose(L.U(j, k), (Tp - Tm) / (2 * eps), atol=1e-8)
            for m in (1, 2):
                dm = np.zeros(2)
                dm[m - 1] = eps
                Up = explicit.LectureTerms(arm.chain, q + dm).U(j, k)
                Um = explicit.LectureTerms(arm.chain, q - dm).U(j, k)
                assert np.allclose(L.U2(j, k, m), (Up - Um) / (2 * eps), atol=1e-8)


@pytest.mark.parametrize("dof", [1, 3, 5])
def test_random_chains_satisfy_the_model_identities(dof):
    rng = np.random.default_rng(100 + dof)
    model = random_model(rng, dof)
    for _ in range(5):
        q, qd, _ = random_state(rng, dof)
        D, h, C = model.coefficients(q)
        assert np.allclose(D, D.T, atol=1e-12)
        assert np.linalg.eigvalsh(D)[0] > 0.0
        assert np.allclose(h, h.transpose(0, 2, 1), atol=1e-12)  # h_icd = h_idc
        # h is the Christoffel form of D: ∂D_ic/∂q_d = h_icd + h_cid, checked against central differences of D
        eps = 1e-6
        for d in range(dof):
            e = np.zeros(dof)
            e[d] = eps
            dD = (model.coefficients(q + e)[0] - model.coefficients(q - e)[0]) / (2 * eps)
            assert np.allclose(dD, h[:, :, d] + h[:, :, d].T, atol=1e-7)
        # With ∂D_ic/∂q_d = h_icd + h_cid, the Christoffel symbols c_icd = ½(∂_d D_ic + ∂_c D_id − ∂_i D_cd) give
        # N_ic = Σ_d c_icd q̇_d with N q̇ = h, and Ḋ − 2N skew-symmetric.
        dD = h + h.transpose(1, 0, 2)  # dD[i, c, d] = ∂D_ic/∂q_d
        christoffel = 0.5 * (dD + dD.transpose(0, 2, 1) - dD.transpose(2, 0, 1))
        N = np.einsum("icd,d->ic", christoffel, qd)
        dD_dt = np.einsum("icd,d->ic", dD, qd)
        assert np.allclose(N @ qd, np.einsum("icd,c,d->i", h, qd, qd), atol=1e-9)
        S = dD_dt - 2 * N
        assert np.allclose(S, -S.T, atol=1e-9)


def test_power_balance_along_a_trajectory():
    """q̇ᵀ(τ − C) = d/dt(q̇ᵀ D q̇ / 2) along q(t), with d/dt by central differences in time."""
    rng = np.random.default_rng(7)
    model = random_model(rng, 4)
    from robot_dynamics.trajectory import SineTrajectory

    trajectory = SineTrajectory.default(4)
    dt = 1e-5

    def kinetic(t):
        q, qd, _ = trajectory.at(t)
        return 0.5 * qd @ model.mass_matrix(q, method="explicit") @ qd

    for t in (0.1, 0.7, 1.9):
        q, qd, qdd = trajectory.at(t)
        terms = model.inverse_dynamics(q, qd, qdd, method="explicit")
        power = qd @ (terms.total - terms.gravity)
        assert power == pytest.approx((kinetic(t + dt) - kinetic(t - dt)) / (2 * dt), rel=1e-6, abs=1e-7)
