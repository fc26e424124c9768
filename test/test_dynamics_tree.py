"""Trees (mimic joints, moving branches) and drives in the compiled kernel, against the explicit form and identities.

Random trees are built with the library's own parts (Joint, Mimic, Branch): a chain with mimic joints, branches
that follow it or are inputs of their own, on random axes and frames. The fast kernel (TreeKernel) must give the
explicit form's numbers (linkage.py: each path's lecture sums, projected) to 1e-10; batches, threads and `out=` the
single call's bits; D(q) q̈ the inertia term; J the finite difference of the tip pose. Pinocchio checks the same
projection independently (test_mimic_against_pinocchio.py, test_example_robots.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from chains import random_body, random_joint, random_rotation

from robot_dynamics import Branch, Joint, Mimic, ModelError, RigidBody, RobotModel
from robot_dynamics.dynamics import fast
from robot_dynamics.spatial import transform

TOL = 1e-10
NAMES = ("inertia", "coriolis", "gravity", "friction", "external", "drive", "total")


def following(joint: Joint, leader: str, rng: np.random.Generator) -> Joint:
    """The joint, now following `leader` with a random multiplier and offset."""
    mimic = Mimic(leader, float(rng.uniform(-2, 2)), float(rng.uniform(-0.5, 0.5)))
    return Joint(joint.name, joint.kind, joint.axis, joint.before, joint.after, joint.effort_limit, mimic)


def random_tree(seed: int, loaded: bool = True) -> RobotModel:
    """A 6-joint chain (two of them mimic joints) and four branches: one an input of its own, the others following
    chain or branch joints, one hanging on the base; friction, a wrench and drives if `loaded`."""
    rng = np.random.default_rng(seed)
    chain = [random_joint(rng, f"c{k}") for k in range(6)]
    chain[2] = following(chain[2], "c0", rng)
    chain[5] = following(chain[5], "free", rng)  # follows a branch joint: which is an input then
    branches = (
        Branch(random_joint(rng, "free"), random_body(rng), "c1"),
        Branch(following(random_joint(rng, "b1"), "c3", rng), random_body(rng), "c2"),
        Branch(following(random_joint(rng, "b2"), "free", rng), random_body(rng), "b1"),
        Branch(following(random_joint(rng, "b3"), "c4", rng), random_body(rng), None),
    )
    model = RobotModel(
        chain,
        [random_body(rng) for _ in chain],
        branches=branches,
        gravity=rng.normal(size=3) * 5,
        tip=transform(random_rotation(rng), rng.uniform(-0.2, 0.2, 3)),
        source=f"<random tree {seed}>",
    )
    if not loaded:
        return model
    n = model.dof
    model = model.with_friction(rng.uniform(0, 0.5, n), rng.uniform(0, 0.5, n), smoothing=0.05)
    model = model.with_wrench(rng.normal(size=3), rng.normal(size=3), "tip" if seed % 2 else "base")
    return model.with_drives(
        gear_ratio=rng.uniform(-100, 100, n),
        rotor_inertia=rng.uniform(0, 1e-4, n),
        armature=rng.uniform(0, 0.1, n),
        viscous=rng.uniform(0, 1e-3, n),
        coulomb_positive=rng.uniform(0, 0.02, n),
        coulomb_negative=rng.uniform(0, 0.02, n),
    )


def state(seed: int, n: int, batch: int | None = None):
    rng = np.random.default_rng(1000 + seed)
    shape = (n,) if batch is None else (batch, n)
    q, qd, qdd = rng.uniform(-2, 2, shape), rng.uniform(-3, 3, shape), rng.uniform(-5, 5, shape)
    qd[..., 0] = 0.01  # inside the Coulomb smoothing band
    return q, qd, qdd


def assert_close(a, b, what=""):
    a, b = np.asarray(a), np.asarray(b)
    error = np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b)))
    assert error <= TOL, f"{what}: {error:.3g}"


def test_a_tree_is_its_independent_joints_and_takes_the_tree_kernel():
    model = random_tree(0)
    assert model.joint_names == ["c0", "c1", "c3", "c4", "free"] and model.dof == 5
    assert model.mimic_joints == ("c2", "c5", "b1", "b2", "b3") and not model.is_chain
    assert isinstance(model.kernel, fast.TreeKernel)
    assert [chain.dof for chain in model.paths] == [6, 3, 5, 1]  # to the tip, to free, to b2, to b3
    plain = RobotModel(list(model.chain_joints[:2]), list(model.bodies[:2]))
    assert plain.is_chain and isinstance(plain.kernel, fast.Kernel) and plain.chain is plain.paths[0]


@pytest.mark.parametrize("seed", range(8))
def test_the_tree_kernel_gives_the_explicit_forms_terms(seed):
    model = random_tree(seed)
    q, qd, qdd = state(seed, model.dof)
    a, b = model.inverse_dynamics(q, qd, qdd), model.inverse_dynamics(q, qd, qdd, method="explicit")
    for name in NAMES:
        assert_close(getattr(a, name), getattr(b, name), name)
    assert_close(model.mass_matrix(q), model.mass_matrix(q, method="explicit"), "D")
    assert_close(model.mass_matrix(q) @ qdd, a.inertia, "D q̈")
    D, h, C = model.coefficients(q)
    assert_close(D, model.mass_matrix(q), "D_ic")
    assert_close(np.einsum("icd,c,d->i", h, qd, qd), a.coriolis, "h_icd")
    assert_close(C, a.gravity, "C_i")
    np.testing.assert_allclose(D, D.T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(D) > 0)
    total = a.inertia + a.coriolis + a.gravity + a.friction + a.external + a.drive
    np.testing.assert_array_equal(a.total, total)


def test_the_tip_jacobian_of_a_tree_is_the_derivative_of_its_tip_pose():
    model = random_tree(3, loaded=False)
    q = state(3, model.dof)[0]
    J, T, eps = model.tip_jacobian(q), model.tip_pose(q), 1e-6
    for k in range(model.dof):
        dq = np.zeros(model.dof)
        dq[k] = eps
        dT = (model.tip_pose(q + dq) - model.tip_pose(q - dq)) / (2 * eps)
        np.testing.assert_allclose(J[:3, k], dT[:3, 3], atol=1e-8)
        W = dT[:3, :3] @ T[:3, :3].T  # ω× = Ṙ Rᵀ
        np.testing.assert_allclose(J[3:, k], [W[2, 1], W[0, 2], W[1, 0]], atol=1e-8)


def test_batches_threads_and_out_give_the_single_calls_bits():
    model = random_tree(5)
    Q, Qd, Qdd = state(5, model.dof, batch=150)  # above the parallel threshold
    batch = model.inverse_dynamics(Q, Qd, Qdd)
    for i in (0, 77, 149):
        row = model.inverse_dynamics(Q[i], Qd[i], Qdd[i])
        for name in NAMES:
            assert getattr(batch, name)[i].tobytes() == getattr(row, name).tobytes(), (i, name)
    block = fast.tree_inverse_dynamics(model.kernel, Q[:10], Qd[:10], Qdd[:10])  # one thread, below the threshold
    out = np.full_like(block, np.nan)
    assert fast.tree_inverse_dynamics(model.kernel, Q[:10], Qd[:10], Qdd[:10], out=out) is out
    np.testing.assert_array_equal(out, block)
    np.testing.assert_array_equal(block, np.array([getattr(batch, name)[:10] for name in NAMES]))
    D = model.mass_matrix(Q[:5])
    for i in range(5):
        np.testing.assert_array_equal(D[i], model.mass_matrix(Q[i]))
    np.testing.assert_array_equal(model.tip_jacobian(Q[:3])[2], model.tip_jacobian(Q[2]))
    np.testing.assert_array_equal(model.tip_pose(Q[:3])[1], model.tip_pose(Q[1]))


def test_bad_states_of_a_tree_are_state_errors():
    model = random_tree(1)
    from robot_dynamics import StateError

    with pytest.raises(StateError, match=r"q must have shape \(5,\) or \(N, 5\), got \(4,\)"):
        model.inverse_dynamics(np.zeros(4), np.zeros(4), np.zeros(4))
    with pytest.raises(StateError, match="qd contains NaN or Inf"):
        model.inverse_dynamics(np.zeros(5), np.array([0, np.nan, 0, 0, 0]), np.zeros(5))
    with pytest.raises(StateError, match="q contains NaN or Inf"):
        model.mass_matrix(np.full(5, np.inf))


def test_a_model_without_drives_has_a_zero_drive_term_and_its_total_is_unchanged():
    model = random_tree(2, loaded=False)
    q, qd, qdd = state(2, model.dof)
    terms = model.inverse_dynamics(q, qd, qdd)
    assert not terms.drive.any() and not model.drives.active
    np.testing.assert_array_equal(
        terms.total, terms.inertia + terms.coriolis + terms.gravity + terms.friction + terms.external
    )
    assert model.with_drives(gear_ratio=30.0).inverse_dynamics(q, qd, qdd).total.tobytes() == terms.total.tobytes()


def test_drives_of_a_plain_chain_in_the_kernel_are_numpys():
    from chains import random_model

    rng = np.random.default_rng(9)
    model = (
        random_model(rng, 6)
        .with_friction(smoothing=0.05)
        .with_drives(
            gear_ratio=[-60, 100, 50, -70, 80, 90],
            rotor_inertia=2e-4,
            armature=[0, 0.1, 0, 0.2, 0, 0],
            viscous=1e-3,
            coulomb_positive=[0.4, 0.1, 0.1, 0.01, 0.01, 0.0],
            coulomb_negative=[0.43, 0.07, 0.1, 0.02, 0, 0],
        )
    )
    q, qd, qdd = rng.uniform(-2, 2, (3, 20, 6))
    qd[:, 0] = np.linspace(-0.1, 0.1, 20)  # through the smoothing band, both directions
    fast_terms, reference = model.inverse_dynamics(q, qd, qdd), model.inverse_dynamics(q, qd, qdd, method="explicit")
    for name in NAMES:
        assert_close(getattr(fast_terms, name), getattr(reference, name), name)
    G = model.drives.gear_ratio
    expected = (G**2 * 2e-4 + model.drives.armature) * qdd + G**2 * 1e-3 * qd
    coulomb = np.where(qd >= 0, model.drives.coulomb_positive, model.drives.coulomb_negative)
    expected += np.abs(G) * coulomb * np.tanh(qd / 0.05)
    assert_close(fast_terms.drive, expected, "τ_drive")
    assert fast_terms.drive[10, 0] != 0.0 and np.all(np.sign(fast_terms.drive[:, 0] - expected[:, 0] + 1) == 1)
    D, Da = model.mass_matrix(q[0]), model.mass_matrix(q[0], armature=True)
    np.testing.assert_allclose(np.diag(Da - D), model.drives.reflected_armature, rtol=1e-14)
    np.testing.assert_array_equal(Da - np.diag(np.diag(Da)), D - np.diag(np.diag(D)))


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda m: m.with_drives(armature=-0.1), r"drive.armature must be ≥ 0, got -0.1 for joint 'c0'"),
        (lambda m: m.with_drives(gear_ratio=[1, 2, 0, 4, 5]), r"drive.gear_ratio must not be 0 \(joint 'c3'\)"),
        (lambda m: m.with_drives(viscous=[1, 2]), r"drive.viscous must be a list of 5 numbers, got shape \(2,\)"),
        (
            lambda m: m.with_drives(coulomb_negative=[0, 0, 0, 0, -1]),
            r"coulomb_negative must be ≥ 0, got -1 for "
            r"joint 'free' \(a magnitude",
        ),
        (lambda m: m.with_drives(rotor_inertia=np.nan), r"drive.rotor_inertia must be finite"),
    ],
)
def test_bad_drives_are_one_line_errors(call, message):
    model = random_tree(4, loaded=False)
    with pytest.raises(ModelError, match=message) as info:
        call(model)
    assert "\n" not in str(info.value)


def test_a_linkage_that_cannot_be_is_refused():
    rng = np.random.default_rng(7)
    a, b, c, d = (random_joint(rng, name) for name in "abcd")
    body = random_body(rng)
    cases = [
        (dict(branches=(Branch(c, body, "nowhere"),)), r"branch joint 'c' hangs on 'nowhere', which is not a joint"),
        (
            dict(branches=(Branch(c, body, "d"), Branch(d, body, "a"))),
            r"'c' hangs on 'd', which is not a joint of the "
            r"chain or of an earlier branch",
        ),
        (dict(joints=[a, following(b, "ghost", rng)]), r"joint 'b' mimics 'ghost', which is not a joint of the model"),
        (
            dict(joints=[a, following(b, "a", rng)], branches=(Branch(following(c, "b", rng), body, "b"),)),
            r"joint 'c' mimics 'b', which is a mimic joint itself",
        ),
        (
            dict(joints=[a, b], branches=(Branch(Joint.of("a", 0, [0, 0, 1], np.eye(4), np.eye(4)), body, None),)),
            r"duplicate joint names in \['a', 'b', 'a'\]",
        ),
    ]
    for changes, message in cases:
        settings = dict(joints=[a, b], bodies=[body, body])
        settings.update(changes)
        with pytest.raises(ModelError, match=message):
            RobotModel(settings.pop("joints"), settings.pop("bodies"), **settings)
    with pytest.raises(ModelError, match="a joint cannot mimic itself"):
        following(a, "a", rng)
    with pytest.raises(ModelError, match=r"multiplier must be a finite number"):
        Mimic("a", float("nan"))


def test_a_physically_invalid_body_built_with_the_library_warns_or_is_refused():
    rng = np.random.default_rng(8)
    joint, odd = random_joint(rng, "j"), RigidBody.of(1.0, [0, 0, 0], np.diag([1.0, 1.0, 5.0]))
    model = RobotModel([joint], [odd])
    assert len(model.warnings) == 1 and "body of the link moved by joint 'j'" in model.warnings[0]
    assert model.with_gravity([0, 0, -1]).warnings == model.warnings  # carried, not found again
    with pytest.raises(ModelError, match=r"^<model>: body of the link moved by joint 'j': inertia not physically"):
        RobotModel([joint], [odd], strict_inertia=True)
    with pytest.raises(ModelError, match="negative mass"):
        RobotModel([joint], [RigidBody.of(-1.0)])
