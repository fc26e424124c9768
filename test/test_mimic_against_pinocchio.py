"""Random URDF chains with mimic joints on and off the chain against Pinocchio: every term, the mass matrix and the
tip Jacobian, in the fast kernel and the explicit form.

Each random robot has a chain of revolute and prismatic joints, some of which follow earlier ones; a chain joint
that follows a joint off the chain (which becomes an input); branches whose joints follow chain joints, one of
them below a fixed and a locked joint; and joints that follow a locked joint (held at their offset). The reference
is Pinocchio's ordinary model driven along the mimic relations and projected by Gᵀ (test_example_robots.py), and
Pinocchio's own mimic model where it builds one.
"""

from __future__ import annotations

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio", reason="Pinocchio (pip install pin) is the reference for these tests")

from test_against_pinocchio import assert_close, fmt, random_inertial, random_origin  # noqa: E402
from test_example_robots import Xml, driven, reference  # noqa: E402

from robot_dynamics.sources import urdf  # noqa: E402

TOL = 1e-9


def random_mimic_urdf(rng: np.random.Generator, pinocchio_mimic: bool = False) -> str:
    """See the module docstring; the tip is `tool`, after the chain's last joint. `pinocchio_mimic`: only what
    Pinocchio's mimic model takes — a follower below the joint it follows, with a configuration of the same size
    (no continuous joints), and no mimic of a mimic."""
    continuous = not pinocchio_mimic
    parts = ['<link name="base"/>']

    def add(name: str, kind: str, parent: str, child: str, mimic: str = "") -> None:
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        if mimic:
            mimic = (
                f'<mimic joint="{mimic}" multiplier="{fmt(rng.uniform(-2, 2))}" '
                f'offset="{fmt(rng.uniform(-0.3, 0.3))}"/>'
            )
        parts.append(f'<link name="{child}">{random_inertial(rng)}</link>')
        axis_xml = f'<axis xyz="{fmt(axis)}"/>' if kind != "fixed" else ""
        if kind in ("revolute", "prismatic"):  # urdfdom requires limits for these
            axis_xml += '<limit effort="50" lower="-10" upper="10" velocity="5"/>'
        parts.append(
            f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f"{random_origin(rng)}{axis_xml}{mimic}</joint>"
        )

    def kind() -> str:
        shares = [0.5, 0.3, 0.2] if continuous else [0.6, 0.4, 0.0]
        return str(rng.choice(["revolute", "prismatic", "continuous"], p=shares))

    add("j1", "revolute", "base", "l1")
    add("j2", "prismatic", "l1", "l2")
    add("off", kind(), "l2", "off_link")  # off the chain; j4 follows it, so it is an input
    add("j3", kind(), "l2", "l3", mimic="j1")
    add("j4", kind(), "l3", "l4", mimic="" if pinocchio_mimic else "off")
    add("j5", kind(), "l4", "l5")
    add("j6", kind(), "l5", "l6", mimic="j5")
    add("tool_joint", "fixed", "l6", "tool")
    add("b1", kind(), "l3", "b1_link", mimic="j2")  # a branch following the chain
    add("b2", kind(), "b1_link", "b2_link", mimic="j1" if pinocchio_mimic else "b1")  # a mimic of a mimic
    add("held", kind(), "l4", "held_link")  # locked at 0
    add("held_fixed", "fixed", "held_link", "held_fixed_link")
    add("b3", kind(), "held_fixed_link", "b3_link", mimic="j2" if pinocchio_mimic else "j5")  # below held joints
    add("b4", kind(), "l5", "b4_link", mimic="" if pinocchio_mimic else "held")  # follows a locked joint
    return '<?xml version="1.0"?>\n<robot name="random_mimic">\n' + "\n".join(parts) + "\n</robot>\n"


def states(ours, rng: np.random.Generator, count: int = 4):
    span = np.where([j.kind_name == "prismatic" for j in ours.joints], 0.3, np.pi)
    q = rng.uniform(-1, 1, (count, ours.dof)) * span
    return q, rng.uniform(-3, 3, (count, ours.dof)), rng.uniform(-6, 6, (count, ours.dof))


@pytest.mark.parametrize("pinocchio_mimic", [False, True])
@pytest.mark.parametrize("seed", range(4))
def test_random_mimic_trees_match_pinocchio(tmp_path, seed, pinocchio_mimic):
    rng = np.random.default_rng(seed)
    text = random_mimic_urdf(rng, pinocchio_mimic)
    path = tmp_path / "random_mimic.urdf"
    path.write_text(text)
    ours = urdf.load_urdf_string(text, tip_link="tool").with_gravity(rng.normal(size=3) * 5.0)
    branches = {(b.joint.name, b.parent) for b in ours.branches}
    if pinocchio_mimic:
        assert ours.joint_names == ["j1", "j2", "j4", "j5"] and ours.locked_joints == ("off", "held", "b4")
        assert set(ours.mimic_joints) == {"j3", "j6", "b1", "b2", "b3"}
        assert branches == {("b1", "j3"), ("b2", "b1"), ("b3", "j4")}
        models = [pin.buildModelFromXML(text), pin.buildModelFromXML(text, mimic=True)]
    else:
        assert ours.joint_names == ["j1", "j2", "j5", "off"] and ours.locked_joints == ("held", "b4")
        assert set(ours.mimic_joints) == {"j3", "j4", "j6", "b1", "b2", "b3"}
        assert branches == {("off", "j2"), ("b1", "j3"), ("b2", "b1"), ("b3", "j4")}
        models = [pin.buildModelFromXML(text)]  # Pinocchio's mimic model refuses a mimic of a mimic
    xml = Xml(path)
    q, qd, qdd = states(ours, rng)
    for pm in models:
        pm.gravity.linear = ours.gravity
        ref = reference(pm, xml, ours, q, qd, qdd)
        for method in ("fast", "explicit"):
            terms = ours.inverse_dynamics(q, qd, qdd, method=method)
            for name in ("total", "inertia", "coriolis", "gravity"):
                assert_close(getattr(terms, name), ref[name], TOL, f"seed {seed} {method} {name}")
            assert_close(ours.mass_matrix(q, method=method), ref["mass_matrix"], TOL, f"{method} D")
        G, position = driven(pm, xml, ours)
        data, frame = pm.createData(), pm.getFrameId("tool")
        for k in range(len(q)):
            J = pin.computeFrameJacobian(pm, data, position(q[k]), frame, pin.LOCAL_WORLD_ALIGNED) @ G
            assert_close(ours.tip_jacobian(q[k]), J, TOL, "tip Jacobian")
            pin.framesForwardKinematics(pm, data, position(q[k]))
            assert_close(ours.tip_pose(q[k]), data.oMf[frame].homogeneous, TOL, "tip pose")


def test_the_wrench_term_of_a_mimic_tree_is_the_projected_jacobians(tmp_path):
    """Jᵀw with J = J_full G: the kernel's term against Pinocchio's frame Jacobian, both wrench frames."""
    rng = np.random.default_rng(40)
    text = random_mimic_urdf(rng)
    path = tmp_path / "random_mimic.urdf"
    path.write_text(text)
    pm = pin.buildModelFromXML(text)
    G, position = driven(pm, Xml(path), urdf.load_urdf_string(text, tip_link="tool"))
    data, frame = pm.createData(), pm.getFrameId("tool")
    force, torque = np.array([3.0, -1.0, 2.0]), np.array([0.2, 0.5, -0.4])
    for frame_name in ("base", "tip"):
        ours = urdf.load_urdf_string(text, tip_link="tool").with_wrench(force, torque, frame_name)
        q, qd, qdd = states(ours, rng, 3)
        terms = ours.inverse_dynamics(q, qd, qdd)
        for k in range(len(q)):
            qp = position(q[k])
            J = pin.computeFrameJacobian(pm, data, qp, frame, pin.LOCAL_WORLD_ALIGNED) @ G
            R = data.oMf[frame].rotation if frame_name == "tip" else np.eye(3)
            w = np.concatenate([R @ force, R @ torque])
            assert_close(terms.external[k], J.T @ w, TOL, f"Jᵀw ({frame_name} frame)")
        assert_close(ours.inverse_dynamics(q, qd, qdd, method="explicit").external, terms.external, 1e-12, "explicit")
