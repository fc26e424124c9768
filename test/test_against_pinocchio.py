"""The URDF reader and both dynamics forms against Pinocchio: Franka Panda, UR5, random revolute/prismatic chains.

Pinocchio is a test-only reference (the node never imports it). Term by term:
inertia D q̈ = rnea − nle, Coriolis h = nle − g, gravity C = computeGeneralizedGravity, total = rnea, D = crba.
"""

from __future__ import annotations

import site
import sys
from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio", reason="Pinocchio (pip install pin) is the reference for these tests")

from robot_dynamics.sources import urdf  # noqa: E402

METHODS = ["explicit", "fast"]  # fast: robot_dynamics/dynamics/fast.py
TERM_TOL = 1e-9  # absolute, or relative to max(1, |reference|)
MASS_MATRIX_TOL = 1e-10
STATES = 24

PANDA = "panda_description/urdf/panda.urdf"
UR5 = "ur_description/urdf/ur5_robot.urdf"


# ---------------------------------------------------------------------------------------------- finding the URDFs
def robots_dir() -> Path:
    """example-robot-data's robots/ directory: from its Python module if importable, else under a cmeel prefix."""
    candidates = []
    try:
        import example_robot_data  # type: ignore[import-not-found]

        found = Path(example_robot_data.getModelPath(PANDA))  # the robots/ folder or the one above it, by version
        candidates += [found, found / "robots"]
    except (ImportError, AttributeError, OSError, ValueError):
        pass
    roots = [Path(sys.prefix), *(Path(p) for p in site.getsitepackages()), Path(pin.__file__).resolve().parent]
    for root in roots:
        candidates += [root / "share/example-robot-data/robots", root / "cmeel.prefix/share/example-robot-data/robots"]
        for parent in root.parents:  # pinocchio lives inside the cmeel prefix: look upwards too
            candidates.append(parent / "share/example-robot-data/robots")
    for candidate in candidates:
        if (candidate / PANDA).is_file():
            return candidate
    pytest.fail(f"example-robot-data's URDFs (robots/{PANDA}) not found under {[str(r) for r in roots]}")


def robot_file(relative: str) -> Path:
    path = robots_dir() / relative
    if not path.is_file():
        pytest.fail(f"example-robot-data has no {relative} (looked in {path.parent})")
    return path


# ---------------------------------------------------------------------------------------------- comparison
def reference_model(full, locked: tuple[str, ...] = ()):
    """A Pinocchio model with the named joints locked at 0 (as our reader locks off-chain joints)."""
    if not locked:
        return full
    return pin.buildReducedModel(full, [full.getJointId(name) for name in locked], pin.neutral(full))


def velocity_order(ours, reference) -> np.ndarray:
    """Pinocchio's velocity index of each of our joints, checking both models have the same joints."""
    names = [reference.names[i] for i in range(1, reference.njoints)]
    assert sorted(names) == sorted(ours.joint_names), f"Pinocchio joints {names} vs ours {ours.joint_names}"
    assert reference.nq == reference.nv == ours.dof, (
        "a continuous joint (nq = 2 in Pinocchio) would need q ↦ (cos, sin)"
    )
    return np.array([reference.joints[reference.getJointId(name)].idx_v for name in ours.joint_names])


def reference_terms(reference, order, q, qd, qdd) -> dict[str, np.ndarray]:
    """Pinocchio's total, inertia, Coriolis and gravity terms and mass matrix, in our joint order."""
    data = reference.createData()
    out: dict[str, list[np.ndarray]] = {name: [] for name in ("total", "inertia", "coriolis", "gravity", "mass_matrix")}
    for state in zip(q, qd, qdd):
        qp, vp, ap = (np.zeros(reference.nv) for _ in range(3))
        for ours, theirs in zip(state, (qp, vp, ap)):
            theirs[order] = ours
        tau = pin.rnea(reference, data, qp, vp, ap).copy()
        nle = pin.nonLinearEffects(reference, data, qp, vp).copy()
        g = pin.computeGeneralizedGravity(reference, data, qp).copy()
        M = pin.crba(reference, data, qp).copy()
        M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle
        out["total"].append(tau[order])
        out["inertia"].append((tau - nle)[order])
        out["coriolis"].append((nle - g)[order])
        out["gravity"].append(g[order])
        out["mass_matrix"].append(M[np.ix_(order, order)])
    return {name: np.array(values) for name, values in out.items()}


def assert_close(ours: np.ndarray, ref: np.ndarray, tol: float, what: str) -> None:
    """|ours − ref| ≤ tol · max(1, |ref|), elementwise."""
    error = np.abs(ours - ref) / np.maximum(1.0, np.abs(ref))
    worst = np.unravel_index(np.argmax(error), error.shape)
    assert error[worst] <= tol, (
        f"{what}: relative error {error[worst]:.3g} at {worst} (ours {ours[worst]!r}, Pinocchio {ref[worst]!r})"
    )


def states(ours, rng: np.random.Generator, count: int = STATES):
    """Random (q, q̇, q̈); prismatic joints stay within ±0.5 m."""
    span = np.where([j.kind_name == "prismatic" for j in ours.joints], 0.5, np.pi)
    q = rng.uniform(-1, 1, (count, ours.dof)) * span
    return q, rng.uniform(-3, 3, (count, ours.dof)), rng.uniform(-6, 6, (count, ours.dof))


def compare(ours, reference, method: str, seed: int = 0) -> None:
    """Every term and the mass matrix against Pinocchio at random states; gravity set the same way in both."""
    reference = reference.copy()
    reference.gravity.linear = ours.gravity  # Pinocchio's gravity vector is ours, base frame
    order = velocity_order(ours, reference)
    q, qd, qdd = states(ours, np.random.default_rng(seed))
    ref = reference_terms(reference, order, q, qd, qdd)
    terms = ours.inverse_dynamics(q, qd, qdd, method=method)
    for name in ("total", "inertia", "coriolis", "gravity"):
        assert_close(np.asarray(getattr(terms, name)), ref[name], TERM_TOL, f"{method} {name}")
    D = np.asarray(ours.mass_matrix(q, method=method))
    assert_close(D, ref["mass_matrix"], MASS_MATRIX_TOL, f"{method} mass matrix")


# ---------------------------------------------------------------------------------------------- real robots
@pytest.fixture(scope="module")
def panda_path() -> Path:
    return robot_file(PANDA)


@pytest.fixture(scope="module")
def panda(panda_path):
    return urdf.load_urdf_file(panda_path, tip_link="panda_hand")


@pytest.fixture(scope="module")
def panda_reference(panda, panda_path):
    return reference_model(pin.buildModelFromUrdf(str(panda_path)), panda.locked_joints)


def test_panda_chain_is_read_as_expected(panda, panda_path):
    assert panda.dof == 7 and panda.joint_names == [f"panda_joint{k}" for k in range(1, 8)]
    assert panda.locked_joints == ("panda_finger_joint1", "panda_finger_joint2")
    assert (panda.base_link, panda.tip_link, panda.source) == ("panda_link0", "panda_hand", str(panda_path))
    np.testing.assert_array_equal(panda.effort_limits, [87, 87, 87, 87, 12, 12, 12])


@pytest.mark.parametrize("method", METHODS)
def test_panda_matches_pinocchio(panda, panda_reference, method):
    compare(panda, panda_reference, method)


@pytest.mark.parametrize("method", METHODS)
def test_panda_with_tilted_gravity_matches_pinocchio(panda_path, panda_reference, method):
    model = urdf.load_urdf_file(panda_path, tip_link="panda_hand").with_gravity([1.5, -2.0, -9.0])  # a wall mount
    compare(model, panda_reference, method, seed=1)


@pytest.mark.parametrize("method", METHODS)
def test_ur5_matches_pinocchio(method):
    path = robot_file(UR5)
    ours = urdf.load_urdf_file(path, tip_link="tool0")
    assert ours.dof == 6 and ours.base_link == "world"
    compare(ours, pin.buildModelFromUrdf(str(path)), method, seed=2)


# ---------------------------------------------------------------------------------------------- random chains
def fmt(values) -> str:
    """Numbers at full (round-trip) precision, so both readers see the same values."""
    return " ".join(repr(float(v)) for v in np.atleast_1d(values))


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random rotation (QR of a Gaussian matrix, det +1)."""
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q @ np.diag(np.sign(np.diag(R)))
    return Q if np.linalg.det(Q) > 0 else -Q


def random_inertial(rng: np.random.Generator) -> str:
    """An <inertial> with a random origin (xyz and rpy) and a valid tensor with off-diagonal terms."""
    mass = rng.uniform(0.3, 4.0)
    a, b, c = rng.uniform(0.02, 0.3, 3) ** 2
    R = random_rotation(rng)
    I = R @ (mass / 5.0 * np.diag([b + c, a + c, a + b])) @ R.T  # a solid ellipsoid, turned
    values = dict(ixx=I[0, 0], ixy=I[0, 1], ixz=I[0, 2], iyy=I[1, 1], iyz=I[1, 2], izz=I[2, 2])
    attributes = " ".join(f'{k}="{fmt(v)}"' for k, v in values.items())
    return (
        f'<inertial><origin xyz="{fmt(rng.uniform(-0.2, 0.2, 3))}" rpy="{fmt(rng.uniform(-np.pi, np.pi, 3))}"/>'
        f'<mass value="{fmt(mass)}"/><inertia {attributes}/></inertial>'
    )


def random_origin(rng: np.random.Generator) -> str:
    return f'<origin xyz="{fmt(rng.uniform(-0.4, 0.4, 3))}" rpy="{fmt(rng.uniform(-np.pi, np.pi, 3))}"/>'


def random_chain_urdf(rng: np.random.Generator, dof: int = 8) -> str:
    """A serial chain mixing revolute and prismatic joints (both present), random unit axes, rpy origins,
    a fixed link mid-chain, a fixed sensor subtree off the chain, and a massive tool after the last joint."""
    kinds = ["revolute", "prismatic"] + [rng.choice(["revolute", "prismatic"]) for _ in range(dof - 2)]
    rng.shuffle(kinds)
    parts = ['<link name="base"/>']
    parent = "base"
    for k, kind in enumerate(kinds, start=1):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        child = f"link{k}"
        parts.append(f'<link name="{child}">{random_inertial(rng)}</link>')
        parts.append(
            f'<joint name="joint{k}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>{random_origin(rng)}'
            f'<axis xyz="{fmt(axis)}"/><limit effort="{10 * k}" lower="-10" upper="10" velocity="5"/></joint>'
        )
        parent = child
        if k == dof // 2:  # a rigid extension mid-chain: folds into link k
            parts.append(f'<link name="{child}_ext">{random_inertial(rng)}</link>')
            parts.append(
                f'<joint name="{child}_ext_joint" type="fixed"><parent link="{child}"/>'
                f'<child link="{child}_ext"/>{random_origin(rng)}</joint>'
            )
            parent = f"{child}_ext"
        if k == 2:  # a sensor hanging off the chain
            parts.append(f'<link name="sensor">{random_inertial(rng)}</link>')
            parts.append(
                f'<joint name="sensor_joint" type="fixed"><parent link="{child}"/><child link="sensor"/>'
                f"{random_origin(rng)}</joint>"
            )
    parts.append(f'<link name="tool">{random_inertial(rng)}</link>')
    parts.append(
        f'<joint name="tool_joint" type="fixed"><parent link="{parent}"/><child link="tool"/>'
        f"{random_origin(rng)}</joint>"
    )
    return '<?xml version="1.0"?>\n<robot name="random_chain">\n' + "\n".join(parts) + "\n</robot>\n"


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("method", METHODS)
def test_random_revolute_prismatic_chain_matches_pinocchio(seed, method):
    text = random_chain_urdf(np.random.default_rng(seed))
    ours = urdf.load_urdf_string(text, tip_link="tool")
    assert ours.dof == 8 and {j.kind_name for j in ours.joints} == {"revolute", "prismatic"}
    ours = ours.with_gravity(np.random.default_rng(100 + seed).normal(size=3) * 5.0)
    compare(ours, pin.buildModelFromXML(text), method, seed=seed)


# ---------------------------------------------------------------------------------------------- payload
PAYLOAD_MASS = 1.7
PAYLOAD_COM = np.array([0.02, -0.03, 0.08])  # in the payload link's inertial frame
PAYLOAD_RPY = np.array([0.3, -0.4, 0.9])
PAYLOAD_SIX = np.array([0.004, 0.0003, -0.0002, 0.005, 0.0004, 0.003])
MOUNT_XYZ, MOUNT_RPY = np.array([0.01, 0.0, 0.05]), np.array([0.0, 0.2, -0.6])


def with_payload_link(text: str, tip: str) -> str:
    """The URDF with the payload as an extra link on a fixed joint below the tip link."""
    payload = (
        f'<link name="payload"><inertial><origin xyz="{fmt(PAYLOAD_COM)}" rpy="{fmt(PAYLOAD_RPY)}"/>'
        f'<mass value="{fmt(PAYLOAD_MASS)}"/><inertia ixx="{fmt(PAYLOAD_SIX[0])}" ixy="{fmt(PAYLOAD_SIX[1])}" '
        f'ixz="{fmt(PAYLOAD_SIX[2])}" iyy="{fmt(PAYLOAD_SIX[3])}" iyz="{fmt(PAYLOAD_SIX[4])}" '
        f'izz="{fmt(PAYLOAD_SIX[5])}"/>'
        "</inertial></link>"
        f'<joint name="payload_joint" type="fixed"><parent link="{tip}"/><child link="payload"/>'
        f'<origin xyz="{fmt(MOUNT_XYZ)}" rpy="{fmt(MOUNT_RPY)}"/></joint>'
    )
    head, tail = text.rsplit("</robot>", 1)
    return head + payload + "</robot>" + tail


def with_equivalent_payload(model):
    """model.with_payload with the payload link's inertial re-expressed in the tip frame, by hand."""
    from robot_dynamics.spatial import rpy_matrix

    R_mount, R_inertial = rpy_matrix(MOUNT_RPY), rpy_matrix(PAYLOAD_RPY)
    ixx, ixy, ixz, iyy, iyz, izz = PAYLOAD_SIX
    I = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    R = R_mount @ R_inertial
    return model.with_payload(PAYLOAD_MASS, R_mount @ PAYLOAD_COM + MOUNT_XYZ, R @ I @ R.T)


@pytest.mark.parametrize("method", METHODS)
def test_panda_payload_equals_the_payload_merged_into_the_urdf(panda_path, method):
    text = panda_path.read_text()
    merged_text = with_payload_link(text, "panda_hand")
    merged = urdf.load_urdf_string(merged_text, tip_link="panda_hand")
    bare = urdf.load_urdf_string(text, tip_link="panda_hand")
    carrying = with_equivalent_payload(bare)
    q, qd, qdd = states(carrying, np.random.default_rng(5))
    a, b = carrying.inverse_dynamics(q, qd, qdd, method=method), merged.inverse_dynamics(q, qd, qdd, method=method)
    for name in ("inertia", "coriolis", "gravity"):
        assert_close(np.asarray(getattr(a, name)), np.asarray(getattr(b, name)), 1e-12, f"payload {name}")
    assert_close(
        np.asarray(carrying.mass_matrix(q, method=method)),
        np.asarray(merged.mass_matrix(q, method=method)),
        1e-12,
        "payload D",
    )
    compare(carrying, reference_model(pin.buildModelFromXML(merged_text), carrying.locked_joints), method, seed=6)
    assert bare.payload is None  # with_payload left it as it was
    compare(bare, reference_model(pin.buildModelFromXML(text), bare.locked_joints), method, seed=7)
    compare(
        carrying.with_payload(0.0), reference_model(pin.buildModelFromXML(text), bare.locked_joints), method, seed=7
    )


@pytest.mark.parametrize("method", METHODS)
def test_random_chain_payload_equals_the_payload_merged_into_the_urdf(method):
    text = random_chain_urdf(np.random.default_rng(11))
    carrying = with_equivalent_payload(urdf.load_urdf_string(text, tip_link="tool"))
    compare(carrying, pin.buildModelFromXML(with_payload_link(text, "tool")), method, seed=8)
