"""Every URDF of example-robot-data that Pinocchio reads, loaded here with its deepest leaf as the tip, against
Pinocchio: every term and the mass matrix to 1e-9, mimic joints included, in the fast kernel and the explicit form.

The reference for a file with mimic joints is Pinocchio's own mimic model (`buildModelFromUrdf(path, mimic=True)`)
where Pinocchio 4.1 builds one (the PR2, Baxter, Tiago Pro and Panda files); for the files it refuses with
mimic=True ("the parent joint of the mimic joint is not in the kinematic tree"), its ordinary model, every mimic
joint driven along its relation and the torques projected by Gᵀ. Joints off our chain that nothing drives stay
at 0 with zero velocity and acceleration (a joint that follows one of them at its offset): exactly our locking.
The mimic relations, the deepest leaf and the projection are worked out here from the XML, not with our reader.
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio", reason="Pinocchio (pip install pin) is the reference for these tests")

from test_against_pinocchio import assert_close, robots_dir  # noqa: E402

from robot_dynamics import ModelError, ModelWarning  # noqa: E402
from robot_dynamics.sources import load_model  # noqa: E402

TOL = 1e-9
STATES = 3
# Loaded by Pinocchio, refused here: the reason is the error's text (README, "Real robots").
REFUSED = {
    "iris_description/robots/iris.urdf": "no moving joints between base link 'iris__base_link' and tip link",
}
# Load with a warning about a physically invalid inertia on the chain (each named link, and what is violated).
INERTIA_WARNINGS = {
    "alex_description/urdf/alex_psyonic_hands.urdf": [
        "RightPsyonicAbilityBaseLink",
        "Right_thumb_base",
        "LeftPsyonicAbilityBaseLink",
        "Left_thumb_base",
    ],
    "allegro_hand_description/urdf/allegro_left_hand.urdf": ["link_11.0"],
    "allegro_hand_description/urdf/allegro_right_hand.urdf": ["link_3.0"],
    "hyq_description/robots/hyq_no_sensors.urdf": ["lf_foot"],
    "pr2_description/urdf/pr2.urdf": ["sensor_mount_link", "double_stereo_link"],
    "romeo_description/urdf/romeo_laas_small.urdf": ["LShoulderYaw_link", "LElbowYaw_link"],
    "romeo_description/urdf/romeo_small.urdf": ["RShoulderYawLink", "RElbowYawLink"],
}
# Mimic joints of joints the file does not define: taken as independent joints, with a warning (as Pinocchio does).
UNDEFINED_LEADERS = {"alex_description/urdf/alex_psyonic_hands.urdf": 8}
MIMIC_MODEL = ("pr2.urdf", "baxter.urdf", "tiago_pro.urdf", "panda.urdf")  # Pinocchio builds these with mimic=True


def pinocchio_robots() -> list[str]:
    """Every URDF (relative to robots/) that Pinocchio reads and that has a moving joint."""
    root, found = robots_dir(), []
    for path in sorted(root.rglob("*.urdf")):
        try:
            model = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError):
            continue  # Pinocchio refuses it (ur3.urdf: no robot name)
        if model.nv:
            found.append(str(path.relative_to(root)))
    return found


ROBOTS = pinocchio_robots()


# ---------------------------------------------------------------------------------------------- the file, from its XML
class Xml:
    """What the test needs of a URDF, read with ElementTree: the tree, the deepest leaf and the mimic relations."""

    def __init__(self, path: Path) -> None:
        robot = ET.parse(path).getroot()
        self.joints = {j.get("name"): j for j in robot.findall("joint")}
        self.children: dict[str, list[ET.Element]] = {}
        children_links = set()
        for j in robot.findall("joint"):
            self.children.setdefault(j.find("parent").get("link"), []).append(j)
            children_links.add(j.find("child").get("link"))
        links = [link.get("name") for link in robot.findall("link")]
        self.root = next(name for name in links if name not in children_links)

    def deepest_leaf(self) -> str:
        """The leaf link with the most joints above it; the first in depth-first file order on a tie."""
        best, best_depth, stack = self.root, 0, [(self.root, 0)]
        while stack:
            link, depth = stack.pop()
            below = self.children.get(link, [])
            if not below and depth > best_depth:
                best, best_depth = link, depth
            stack.extend((j.find("child").get("link"), depth + 1) for j in reversed(below))
        return best

    def follows(self, name: str) -> tuple[str | None, float, float]:
        """(the joint it finally follows, multiplier, offset); (name, 1, 0) for a joint that is no mimic."""
        a, b, current = 1.0, 0.0, name
        while True:
            element = self.joints.get(current)
            mimic = None if element is None or element.get("type") == "fixed" else element.find("mimic")
            if mimic is None or mimic.get("joint") not in self.joints:
                return (current if element is not None and element.get("type") != "fixed" else None), a, b
            a, b = a * float(mimic.get("multiplier", 1.0)), a * float(mimic.get("offset", 0.0)) + b
            current = mimic.get("joint")


# ---------------------------------------------------------------------------------------------- the reference
def driven(pm, xml: Xml, ours):
    """(G, position): Pinocchio's joint rates from ours, v = G q̇, and its configuration for one of ours, q ↦ q_pin.

    A joint we have is ours; one that follows ours (through any mimic chain) moves along the relation; any other is
    held at 0, or at its offset if it follows a held joint; a Pinocchio mimic joint (nv = 0) is Pinocchio's."""
    ours_index = {name: d for d, name in enumerate(ours.joint_names)}
    G = np.zeros((pm.nv, ours.dof))
    placed: list[tuple[int, int, float, int, float]] = []  # (idx_q, nq, a, d, b) of each joint not at neutral
    for i in range(1, pm.njoints):
        joint = pm.joints[i]
        if joint.nv == 0:
            continue
        leader, a, b = xml.follows(pm.names[i])
        d = ours_index.get(leader, -1)
        if d >= 0:
            G[joint.idx_v, d] = a
            placed.append((joint.idx_q, joint.nq, a, d, b))
        elif leader is not None and leader != pm.names[i] and b != 0.0:
            placed.append((joint.idx_q, joint.nq, 0.0, 0, b))  # a follower of a held joint, at its offset
        # else held at 0: Pinocchio's neutral position (also right for a joint with nq > 2)

    def position(q: np.ndarray) -> np.ndarray:
        qp = pin.neutral(pm)
        for idx_q, nq, a, d, b in placed:
            angle = a * q[d] + b
            qp[idx_q : idx_q + nq] = (np.cos(angle), np.sin(angle)) if nq == 2 else angle
        return qp

    return G, position


def reference(pm, xml: Xml, ours, q, qd, qdd) -> dict[str, np.ndarray]:
    """Pinocchio's terms and mass matrix of our joints: the full model driven by ours, projected by Gᵀ."""
    data = pm.createData()
    G, position = driven(pm, xml, ours)
    out: dict[str, list[np.ndarray]] = {k: [] for k in ("total", "inertia", "coriolis", "gravity", "mass_matrix")}
    for state in zip(q, qd, qdd):
        qp, vp, ap = position(state[0]), G @ state[1], G @ state[2]
        tau = pin.rnea(pm, data, qp, vp, ap).copy()
        nle = pin.nonLinearEffects(pm, data, qp, vp).copy()
        g = pin.computeGeneralizedGravity(pm, data, qp).copy()
        M = pin.crba(pm, pm.createData(), qp).copy()  # fresh Data: with mimic joints, a second crba on the same
        M = np.triu(M) + np.triu(M, 1).T  # Data gave another matrix in Pinocchio 4.1 (its rnea agrees either way)
        for name, value in (("total", tau), ("inertia", tau - nle), ("coriolis", nle - g), ("gravity", g)):
            out[name].append(G.T @ value)
        out["mass_matrix"].append(G.T @ M @ G)
    return {k: np.array(v) for k, v in out.items()}


def pinocchio_model(path: Path):
    """Pinocchio's mimic model for the four files it builds one for, its ordinary model otherwise."""
    if path.name in MIMIC_MODEL:
        return pin.buildModelFromUrdf(str(path), mimic=True)
    return pin.buildModelFromUrdf(str(path))


# ---------------------------------------------------------------------------------------------- the tests
def test_the_files_are_found_and_the_lists_name_real_files():
    assert len(ROBOTS) >= 60, ROBOTS
    for name in (*REFUSED, *INERTIA_WARNINGS):
        assert name in ROBOTS, name


@pytest.mark.parametrize("relative", ROBOTS)
def test_every_robot_pinocchio_reads_loads_and_agrees(relative):
    path = robots_dir() / relative
    xml = Xml(path)
    tip = xml.deepest_leaf()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            ours = load_model(path, tip_link=tip)
        except ModelError as exc:
            assert relative in REFUSED, f"refused: {exc}"
            assert REFUSED[relative] in str(exc)
            return
    assert relative not in REFUSED, "loads now: take it off the README's list"
    inertia = [str(w.message) for w in caught if issubclass(w.category, ModelWarning) and "inertia" in str(w.message)]
    expected = INERTIA_WARNINGS.get(relative, [])
    assert len(inertia) == len(expected), inertia
    for link, text in zip(expected, inertia):
        assert f"link '{link}' <inertial>: inertia not physically valid" in text and "strict_inertia" in text
    undefined = [w for w in caught if "which the file does not define" in str(w.message)]
    assert len(undefined) == UNDEFINED_LEADERS.get(relative, 0) and len(caught) == len(inertia) + len(undefined)
    pm = pinocchio_model(path)
    pm.gravity.linear = ours.gravity
    rng = np.random.default_rng(len(relative))
    span = np.where([j.kind_name == "prismatic" for j in ours.joints], 0.05, 1.5)
    q = rng.uniform(-1, 1, (STATES, ours.dof)) * span
    qd, qdd = rng.uniform(-2, 2, (STATES, ours.dof)), rng.uniform(-4, 4, (STATES, ours.dof))
    ref = reference(pm, xml, ours, q, qd, qdd)
    for method in ("fast", "explicit"):
        terms = ours.inverse_dynamics(q, qd, qdd, method=method)
        for name in ("total", "inertia", "coriolis", "gravity"):
            assert_close(getattr(terms, name), ref[name], TOL, f"{relative} {method} {name}")
        assert_close(ours.mass_matrix(q, method=method), ref["mass_matrix"], TOL, f"{relative} {method} D")


def test_strict_inertia_refuses_what_otherwise_loads_with_a_warning():
    relative = "allegro_hand_description/urdf/allegro_left_hand.urdf"
    path = robots_dir() / relative
    with pytest.raises(
        ModelError,
        match=r"link 'link_11.0' <inertial>: inertia not physically valid: principal "
        r"moments .* break the triangle inequality",
    ):
        load_model(path, tip_link=Xml(path).deepest_leaf(), strict_inertia=True)


def test_round_off_is_not_a_violation():
    """iCub's head (±2.4e-35 kg·m² for 1.3 kg) and HyQ's base (−2e-22 beside 3e-6) are zero within round-off."""
    for relative, tip in (("icub_description/robots/icub.urdf", "head"),):
        path = robots_dir() / relative
        with warnings.catch_warnings():
            warnings.simplefilter("error", ModelWarning)
            model = load_model(path, tip_link=tip, strict_inertia=True)
        assert model.dof > 0
