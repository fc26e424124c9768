"""The Puma 560 of config/puma560.yaml, drives included, against the Robotics Toolbox for Python's own model of it.

roboticstoolbox-python is a test-only reference (pinned in requirements.txt; the package never imports it). Its
`rne` adds to the rigid-body torque each joint's G² Jm q̈ (the rotor's inertia through the gear) and its friction
G² B q̇ + |G| Tc(sign q̇): our `drive` term. The toolbox's Coulomb friction jumps at q̇ = 0, ours is smoothed by
tanh(q̇ / smoothing); away from rest (|q̇| ≥ 0.05 rad/s, 50 smoothing widths) the two are the same double.
"""

from __future__ import annotations

import numpy as np
import pytest

rtb = pytest.importorskip("roboticstoolbox", reason="roboticstoolbox-python is the reference for these tests")

import robot_dynamics  # noqa: E402

PUMA = "config/puma560.yaml"
TOL = 1e-9  # relative to max(1, |reference|)


@pytest.fixture(scope="module")
def toolbox():
    return rtb.models.DH.Puma560()


@pytest.fixture(scope="module")
def puma():
    return robot_dynamics.load_model(PUMA)


def states() -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Random states and the toolbox's named poses, joint velocities away from rest (and one joint at rest)."""
    rng = np.random.default_rng(560)
    poses = [rng.uniform(-np.pi, np.pi, 6) for _ in range(6)]
    poses += [np.zeros(6), np.array([0, np.pi / 2, -np.pi / 2, 0, 0, 0])]  # the toolbox's qz and qr
    poses += [np.array([0, np.pi / 4, -np.pi, 0, np.pi / 4, 0])]  # and qn
    out = []
    for q in poses:
        qd = rng.uniform(0.05, 2.0, 6) * rng.choice([-1.0, 1.0], 6)
        out.append((q, qd, rng.uniform(-4, 4, 6)))
    q, qd, qdd = out[0]
    out.append((q, np.where(np.arange(6) == 2, 0.0, qd), qdd))  # q̇_3 = 0: no Coulomb friction in either
    return out


def rigid(toolbox):
    """The toolbox's model without drives: no friction, no rotor inertia."""
    bare = toolbox.nofriction(coulomb=True, viscous=True)
    for link in bare.links:
        link.Jm = 0.0
    return bare


def close(ours: np.ndarray, reference: np.ndarray, what: str) -> None:
    error = np.abs(ours - reference) / np.maximum(1.0, np.abs(reference))
    assert error.max() <= TOL, f"{what}: {error.max():.3g} (ours {ours}, toolbox {reference})"


@pytest.mark.parametrize("method", ["fast", "explicit"])
def test_the_puma_with_its_drives_is_the_toolboxs_rne(toolbox, puma, method):
    bare = rigid(toolbox)
    for q, qd, qdd in states():
        terms = puma.inverse_dynamics(q, qd, qdd, method=method)
        full, body = toolbox.rne(q, qd, qdd), bare.rne(q, qd, qdd)
        close(terms.total, full, "τ")
        close(terms.inertia + terms.coriolis + terms.gravity, body, "rigid body")
        close(terms.drive, full - body, "drive")
        close(terms.drive, puma.drives.torque(qd, qdd, puma.friction.smoothing), "drive in numpy")
        still = toolbox.rne(q, qd, qdd, gravity=[0, 0, 0])
        close(terms.total - terms.gravity, still, "τ without gravity")


def test_the_drive_term_is_armature_and_motor_friction_reflected_by_the_gear(toolbox, puma):
    """At rest only the armature G² Jm q̈ remains; at constant speed only the friction G² B q̇ + |G| Tc."""
    q, qdd = np.full(6, 0.3), np.array([1.0, -2.0, 0.5, 3.0, -1.0, 2.0])
    G = np.array([link.G for link in toolbox.links])
    Jm = np.array([link.Jm for link in toolbox.links])
    close(puma.inverse_dynamics(q, np.zeros(6), qdd).drive, G**2 * Jm * qdd, "armature")
    qd = np.array([0.5, -0.5, 0.5, -0.5, 0.5, -0.5])
    B = np.array([link.B for link in toolbox.links])
    Tc = np.array([link.Tc[0] if v > 0 else link.Tc[1] for link, v in zip(toolbox.links, qd)])
    close(puma.inverse_dynamics(q, qd, np.zeros(6)).drive, G**2 * B * qd + np.abs(G) * Tc, "friction")


def test_the_mass_matrix_with_armature_is_the_toolboxs_inertia(toolbox, puma):
    for q, _, _ in states()[:4]:
        close(puma.mass_matrix(q, armature=True), toolbox.inertia(q), "D + diag(G² Jm)")
        rigid_D = puma.mass_matrix(q)
        close(rigid_D, rigid(toolbox).inertia(q), "D")
        armature = np.diag(puma.mass_matrix(q, armature=True) - rigid_D)
        np.testing.assert_allclose(armature, puma.drives.reflected_armature, rtol=1e-12)
