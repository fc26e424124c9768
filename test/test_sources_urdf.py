"""The URDF reader: frames, inertials, folding of fixed and locked parts, chain choice, and every error it raises."""

from __future__ import annotations

import re

import numpy as np
import pytest

from robot_dynamics.errors import ModelError
from robot_dynamics.sources import urdf
from robot_dynamics.spatial import PRISMATIC, REVOLUTE

# ---------------------------------------------------------------------------------------------- URDF text helpers


def fmt(values) -> str:
    """Numbers as URDF writes them, at full (round-trip) precision."""
    return " ".join(repr(float(v)) for v in np.atleast_1d(values))


def link(name: str, mass: float | None = None, com=(0, 0, 0), rpy=(0, 0, 0), inertia=(0, 0, 0, 0, 0, 0)) -> str:
    """A <link>, with an <inertial> if a mass is given; inertia is (ixx, ixy, ixz, iyy, iyz, izz) as in URDF."""
    if mass is None:
        return f'<link name="{name}"/>'
    six = dict(zip(("ixx", "ixy", "ixz", "iyy", "iyz", "izz"), inertia))
    attributes = " ".join(f'{k}="{fmt(v)}"' for k, v in six.items())
    return (
        f'<link name="{name}"><inertial><origin xyz="{fmt(com)}" rpy="{fmt(rpy)}"/>'
        f'<mass value="{fmt(mass)}"/><inertia {attributes}/></inertial>'
        '<visual><origin xyz="9 9 9" rpy="1 2 3"/></visual></link>'  # a visual origin must be ignored
    )


def joint(name: str, kind: str, parent: str, child: str, xyz=(0, 0, 0), rpy=(0, 0, 0), axis=(0, 0, 1), extra="") -> str:
    """A <joint> with an origin and (for moving kinds) an axis."""
    axis_xml = f'<axis xyz="{fmt(axis)}"/>' if axis is not None else ""
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{fmt(xyz)}" rpy="{fmt(rpy)}"/>{axis_xml}{extra}</joint>'
    )


def robot(*parts: str) -> str:
    """A <robot> document."""
    return '<?xml version="1.0"?>\n<robot name="test">\n' + "\n".join(parts) + "\n</robot>\n"


def load(text: str, **kwargs):
    """Read a URDF string."""
    return urdf.load_urdf_string(text, **kwargs)


def box_inertia(mass: float, x: float, y: float, z: float) -> tuple[float, ...]:
    """A solid box's six URDF values about its centre."""
    return (mass * (y * y + z * z) / 12, 0.0, 0.0, mass * (x * x + z * z) / 12, 0.0, mass * (x * x + y * y) / 12)


def tensor(six) -> np.ndarray:
    """URDF's six values as the symmetric tensor, signs as written."""
    ixx, ixy, ixz, iyy, iyz, izz = six
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=float)


def rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def rpy_rotation(rpy) -> np.ndarray:
    """URDF's fixed-axis roll-pitch-yaw, built independently of spatial.rpy_matrix: Rz(y) Ry(p) Rx(r)."""
    return rz(rpy[2]) @ ry(rpy[1]) @ rx(rpy[0])


def homogeneous(R, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def rpy_of(R: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw of a rotation (away from pitch = ±π/2)."""
    return np.array([np.arctan2(R[2, 1], R[2, 2]), -np.arcsin(R[2, 0]), np.arctan2(R[1, 0], R[0, 0])])


def merged(parts) -> tuple[float, np.ndarray, np.ndarray]:
    """Bodies (mass, com, tensor about com), all in one frame, joined by hand: parallel-axis about the joint COM."""
    m = sum(p[0] for p in parts)
    c = sum(p[0] * np.asarray(p[1]) for p in parts) / m
    I = np.zeros((3, 3))
    for mass, com, inertia in parts:
        d = np.asarray(com) - c
        I += inertia + mass * (d @ d * np.eye(3) - np.outer(d, d))
    return m, c, I


def six_of(I: np.ndarray) -> tuple[float, ...]:
    return (I[0, 0], I[0, 1], I[0, 2], I[1, 1], I[1, 2], I[2, 2])


def random_states(rng, n: int, count: int = 5):
    return rng.uniform(-2, 2, (count, n)), rng.uniform(-3, 3, (count, n)), rng.uniform(-5, 5, (count, n))


def assert_same_dynamics(a, b, seed: int = 0) -> None:
    """Two models give the same terms and mass matrix (explicit form) at random states."""
    q, qd, qdd = random_states(np.random.default_rng(seed), a.dof)
    ta, tb = a.inverse_dynamics(q, qd, qdd, method="explicit"), b.inverse_dynamics(q, qd, qdd, method="explicit")
    for name in ("inertia", "coriolis", "gravity"):
        np.testing.assert_allclose(getattr(ta, name), getattr(tb, name), rtol=1e-11, atol=1e-11, err_msg=name)
    np.testing.assert_allclose(a.mass_matrix(q, method="explicit"), b.mass_matrix(q, method="explicit"), atol=1e-12)


def assert_same_body(a, b) -> None:
    assert a.mass == pytest.approx(b.mass, rel=1e-13, abs=1e-15)
    np.testing.assert_allclose(a.com, b.com, atol=1e-13)
    np.testing.assert_allclose(a.inertia, b.inertia, atol=1e-13)


SIX = (0.03, -0.004, 0.002, 0.05, 0.001, 0.04)  # a valid tensor with off-diagonal terms


def two_link(extra_first: str = "", extra_second: str = "") -> str:
    """base → (j1, revolute z) → l1 → (j2, revolute y) → l2."""
    return robot(
        link("base", 2.0, inertia=SIX),
        link("l1", 1.0, (0.1, 0, 0), inertia=SIX),
        link("l2", 0.5, (0, 0.2, 0), inertia=SIX),
        joint("j1", "revolute", "base", "l1", xyz=(0, 0, 0.3), extra=extra_first + '<limit effort="40" velocity="1"/>'),
        joint("j2", "revolute", "l1", "l2", xyz=(0.5, 0, 0), axis=(0, 1, 0), extra=extra_second),
    )


# ---------------------------------------------------------------------------------------------- frames


def test_joint_origin_rpy_is_the_fixed_axis_convention():
    xyz, rpy = (0.1, -0.2, 0.3), (0.3, -0.5, 1.1)
    model = load(robot(link("a"), link("b", 1.0, inertia=SIX), joint("j", "revolute", "a", "b", xyz, rpy)))
    (j,) = model.joints
    np.testing.assert_allclose(j.before, homogeneous(rpy_rotation(rpy), xyz), atol=1e-15)
    np.testing.assert_array_equal(j.after, np.eye(4))
    assert j.kind == REVOLUTE and model.joint_names == ["j"]


def test_roll_of_a_quarter_turn_takes_y_to_z():
    model = load(robot(link("a"), link("b", 1.0, inertia=SIX), joint("j", "revolute", "a", "b", rpy=(np.pi / 2, 0, 0))))
    np.testing.assert_allclose(model.joints[0].before[:3, :3] @ [0, 1, 0], [0, 0, 1], atol=1e-15)


def test_tip_pose_follows_origins_and_axes():
    """T_tip = O1 · Rot(a1, q1) · O2 · Trans(a2 q2) · O_tip with every origin carrying an rpy."""
    o1, o2, ot = ((0.1, 0.2, 0.3), (0.2, -0.4, 0.6)), ((0.0, 0.5, 0.1), (-1.0, 0.3, 0.2)), ((0.05, 0, 0.1), (0, 0, 0.7))
    a1, a2 = np.array([1.0, 2.0, -2.0]), np.array([0.0, 3.0, 4.0])  # not unit: the reader normalises
    model = load(
        robot(
            link("a"),
            link("b", 1.0, inertia=SIX),
            link("c", 1.0, inertia=SIX),
            link("t"),
            joint("j1", "continuous", "a", "b", *o1, axis=a1),
            joint("j2", "prismatic", "b", "c", *o2, axis=a2),
            joint("jt", "fixed", "c", "t", *ot, axis=None),
        )
    )
    assert [j.kind for j in model.joints] == [REVOLUTE, PRISMATIC]
    np.testing.assert_allclose(model.joints[0].axis, a1 / 3.0, atol=1e-15)
    np.testing.assert_allclose(model.joints[1].axis, a2 / 5.0, atol=1e-15)
    q = np.array([0.7, 0.25])
    u = a1 / 3.0
    K = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    rot = homogeneous(np.eye(3) + np.sin(q[0]) * K + (1 - np.cos(q[0])) * K @ K, np.zeros(3))
    slide = homogeneous(np.eye(3), a2 / 5.0 * q[1])
    O = [homogeneous(rpy_rotation(rpy), xyz) for xyz, rpy in (o1, o2, ot)]
    expected = O[0] @ rot @ O[1] @ slide @ O[2]
    np.testing.assert_allclose(model.tip_pose(q), expected, atol=1e-14)
    np.testing.assert_allclose(model.chain.tip, O[2], atol=1e-15)


def test_default_axis_is_x():
    model = load(robot(link("a"), link("b", 1.0, inertia=SIX), joint("j", "revolute", "a", "b", axis=None)))
    np.testing.assert_array_equal(model.joints[0].axis, [1.0, 0.0, 0.0])


# ---------------------------------------------------------------------------------------------- inertials


def test_inertial_rpy_rotates_the_tensor_and_places_the_com():
    rpy, com = (0.4, -0.9, 2.1), (0.05, -0.1, 0.2)
    model = load(robot(link("a"), link("b", 1.5, com, rpy, SIX), joint("j", "revolute", "a", "b")))
    body = model.bodies[0]
    R = rpy_rotation(rpy)
    assert body.mass == 1.5
    np.testing.assert_allclose(body.com, com, atol=1e-15)
    np.testing.assert_allclose(body.inertia, R @ tensor(SIX) @ R.T, atol=1e-15)


def test_quarter_turn_of_the_inertial_frame_swaps_the_moments():
    six = box_inertia(2.0, 0.1, 0.4, 0.2)
    model = load(robot(link("a"), link("b", 2.0, rpy=(0, 0, np.pi / 2), inertia=six), joint("j", "revolute", "a", "b")))
    np.testing.assert_allclose(np.diag(model.bodies[0].inertia), [six[3], six[0], six[5]], atol=1e-15)


def test_urdf_products_of_inertia_keep_their_sign():
    """ixy is the tensor element (−∫xy dm): RigidBody.inertia holds the tensor, so the sign is not flipped."""
    model = load(robot(link("a"), link("b", 1.0, inertia=SIX), joint("j", "revolute", "a", "b")))
    I = model.bodies[0].inertia
    assert I[0, 1] == I[1, 0] == SIX[1] and I[0, 2] == SIX[2] and I[1, 2] == SIX[4]


def test_rotated_inertial_equals_the_hand_rotated_tensor_written_out():
    rpy, com = (0.3, 0.2, -1.3), (0.1, 0.05, -0.02)
    R = rpy_rotation(rpy)
    hand = six_of(R @ tensor(SIX) @ R.T)
    a = load(two_link().replace(link("l2", 0.5, (0, 0.2, 0), inertia=SIX), link("l2", 0.5, com, rpy, SIX)))
    b = load(two_link().replace(link("l2", 0.5, (0, 0.2, 0), inertia=SIX), link("l2", 0.5, com, inertia=hand)))
    assert_same_body(a.bodies[1], b.bodies[1])
    assert_same_dynamics(a, b)


def test_parallel_axis_for_a_single_revolute_joint():
    """About a z axis through the link origin, D = I_zz(about COM, link axes) + m (x² + y²)."""
    rpy, com, m = (0.5, -0.3, 0.8), np.array([0.3, -0.2, 0.1]), 2.5
    model = load(robot(link("a"), link("b", m, com, rpy, SIX), joint("j", "revolute", "a", "b", rpy=(0.2, 0.1, 0))))
    R = rpy_rotation(rpy)
    izz = (R @ tensor(SIX) @ R.T)[2, 2]
    expected = izz + m * (com[0] ** 2 + com[1] ** 2)
    for q in (0.0, 1.0, -2.5):
        np.testing.assert_allclose(model.mass_matrix(np.array([q]), method="explicit"), [[expected]], rtol=1e-13)


def test_link_without_inertial_is_massless():
    model = load(
        robot(
            link("a"),
            link("b"),
            link("c", 1.0, inertia=SIX),
            joint("j1", "revolute", "a", "b"),
            joint("j2", "revolute", "b", "c", xyz=(0.3, 0, 0)),
        )
    )
    assert model.bodies[0].mass == 0.0 and not np.any(model.bodies[0].inertia)


# ---------------------------------------------------------------------------------------------- folding


def test_fixed_joints_fold_into_the_moving_link_like_a_pre_merged_urdf():
    """Fixed links mid-chain and after the last moving joint, each with rpy origins, equal a hand-merged file."""
    b1 = (1.0, np.array([0.1, 0.0, 0.02]), (0.1, 0.2, 0.3), SIX)
    b1f = (0.7, np.array([0.03, 0.04, 0.0]), (-0.5, 0.4, 1.0), (0.02, 0.001, -0.003, 0.03, 0.002, 0.025))
    b2 = (0.5, np.array([0.0, 0.2, 0.0]), (0.0, 0.0, 0.0), SIX)
    bt = (0.3, np.array([0.01, 0.0, 0.05]), (0.3, -0.2, 0.1), box_inertia(0.3, 0.05, 0.1, 0.02))
    of, o2, ot = (
        ((0.2, 0.1, 0.0), (0.3, -0.2, 0.5)),
        ((0.4, 0.0, 0.1), (0.1, 0.6, -0.3)),
        ((0.0, 0.1, 0.2), (0.5, 0.0, 0.2)),
    )
    folded = robot(
        link("base", 3.0, inertia=SIX),
        link("l1", b1[0], b1[1], b1[2], b1[3]),
        link("l1f", b1f[0], b1f[1], b1f[2], b1f[3]),
        link("l2", b2[0], b2[1], b2[2], b2[3]),
        link("tool", bt[0], bt[1], bt[2], bt[3]),
        joint("j1", "revolute", "base", "l1", xyz=(0, 0, 0.3), axis=(0, 0, 1)),
        joint("f1", "fixed", "l1", "l1f", *of, axis=None),
        joint("j2", "prismatic", "l1f", "l2", *o2, axis=(1, 0, 0)),
        joint("ft", "fixed", "l2", "tool", *ot, axis=None),
    )

    def in_frame(body, origin=None):
        """A body given in a child frame (origin = child pose), as (mass, com, tensor) in the parent frame."""
        m, com, rpy, six = body
        R = rpy_rotation(rpy)
        c, I = com, R @ tensor(six) @ R.T
        if origin is not None:
            Ro, po = rpy_rotation(origin[1]), np.array(origin[0])
            c, I = Ro @ c + po, Ro @ I @ Ro.T
        return m, c, I

    m1, c1, I1 = merged([in_frame(b1), in_frame(b1f, of)])
    m2, c2, I2 = merged([in_frame(b2), in_frame(bt, ot)])
    T_f, T_2 = homogeneous(rpy_rotation(of[1]), of[0]), homogeneous(rpy_rotation(o2[1]), o2[0])
    T = T_f @ T_2  # j2's origin seen from l1 once l1f is gone
    pre_merged = robot(
        link("base", 3.0, inertia=SIX),
        link("l1", m1, c1, inertia=six_of(I1)),
        link("l2", m2, c2, inertia=six_of(I2)),
        link("tool"),
        joint("j1", "revolute", "base", "l1", xyz=(0, 0, 0.3), axis=(0, 0, 1)),
        joint("j2", "prismatic", "l1", "l2", T[:3, 3], rpy_of(T[:3, :3]), axis=(1, 0, 0)),
        joint("ft", "fixed", "l2", "tool", *ot, axis=None),
    )
    a, b = load(folded), load(pre_merged)
    assert a.joint_names == b.joint_names == ["j1", "j2"]
    assert a.tip_link == b.tip_link == "tool"
    for x, y in zip(a.bodies, b.bodies):
        assert_same_body(x, y)
    for x, y in zip(a.joints, b.joints):
        np.testing.assert_allclose(x.before, y.before, atol=1e-14)
    np.testing.assert_allclose(a.chain.tip, b.chain.tip, atol=1e-15)
    assert_same_dynamics(a, b)


def hand_urdf(finger_kind: str = "prismatic", mimic: str = "f1", tip_children: str = "") -> str:
    """An arm whose hand carries two fingers (the second mimics the first) and a massless TCP frame."""
    return robot(
        link("base"),
        link("arm", 2.0, (0.2, 0, 0), inertia=SIX),
        link("hand", 0.8, (0, 0, 0.05), inertia=SIX),
        link("tcp"),
        link("left", 0.1, (0, 0.01, 0.02), (0.3, 0, 0), box_inertia(0.1, 0.01, 0.02, 0.04)),
        link("right", 0.1, (0, -0.01, 0.02), (0, 0, np.pi), box_inertia(0.1, 0.01, 0.02, 0.04)),
        joint("j1", "revolute", "base", "arm", xyz=(0, 0, 0.2)),
        joint("j2", "revolute", "arm", "hand", xyz=(0.4, 0, 0), axis=(0, 1, 0)),
        joint("tcp_joint", "fixed", "hand", "tcp", xyz=(0, 0, 0.1), axis=None),
        joint("f1", finger_kind, "hand", "left", xyz=(0, 0.02, 0.06), rpy=(0, 0, 0.2), axis=(0, 1, 0)),
        joint(
            "f2", finger_kind, "hand", "right", xyz=(0, -0.02, 0.06), axis=(0, -1, 0), extra=f'<mimic joint="{mimic}"/>'
        ),
        tip_children,
    )


def test_off_chain_subtrees_are_locked_at_zero_and_folded():
    model = load(hand_urdf(), tip_link="hand")
    assert model.locked_joints == ("f1", "f2")
    assert model.joint_names == ["j1", "j2"] and model.tip_link == "hand"
    np.testing.assert_array_equal(model.chain.tip, np.eye(4))
    fingers_as_fixed = hand_urdf().replace('type="prismatic"', 'type="fixed"')
    reference = load(fingers_as_fixed, tip_link="hand")
    assert reference.locked_joints == ()
    assert_same_body(model.bodies[1], reference.bodies[1])
    hand_only = load(hand_urdf(), tip_link="tcp")  # the same folding, with the TCP as the tip frame
    assert_same_body(model.bodies[1], hand_only.bodies[1])
    np.testing.assert_allclose(hand_only.chain.tip[:3, 3], [0, 0, 0.1])
    assert model.bodies[1].mass == pytest.approx(1.0)


def test_revolute_subtree_locked_at_zero_sits_at_its_origin():
    model = load(hand_urdf(finger_kind="revolute"), tip_link="tcp")
    reference = load(hand_urdf(finger_kind="fixed"), tip_link="tcp")
    assert model.locked_joints == ("f1", "f2")
    assert_same_body(model.bodies[1], reference.bodies[1])


def test_subtree_off_a_middle_link_folds_into_that_link():
    camera = link("camera", 0.2, (0.01, 0, 0), inertia=box_inertia(0.2, 0.05, 0.05, 0.05))
    text = two_link().replace(
        "</robot>", camera + joint("cam", "fixed", "l1", "camera", (0, 0.1, 0), (0, 0.5, 0), axis=None) + "</robot>"
    )
    model = load(text, tip_link="l2")
    assert model.bodies[0].mass == pytest.approx(1.2)
    assert model.bodies[1].mass == pytest.approx(0.5)


def test_links_on_the_fixed_base_do_not_matter():
    heavy_base = two_link().replace(link("base", 2.0, inertia=SIX), link("base", 50.0, (1, 2, 3), inertia=SIX))
    assert_same_dynamics(load(two_link()), load(heavy_base))
    pedestal = (
        link("world"),
        link("pedestal", 10.0, inertia=SIX),
        link("stand", 1.0, inertia=SIX),
        joint("w", "fixed", "world", "pedestal", axis=None),
        joint("s", "revolute", "pedestal", "stand", xyz=(1, 0, 0)),  # a moving side branch on the base: ignored
        joint("p", "fixed", "pedestal", "base", axis=None),
    )
    on_pedestal = load(two_link().replace("</robot>", "\n".join(pedestal) + "</robot>"), tip_link="l2")
    assert on_pedestal.base_link == "world" and on_pedestal.locked_joints == ()
    assert_same_dynamics(load(two_link()), on_pedestal)


def test_base_link_below_the_root_makes_everything_above_it_fixed_world():
    model = load(two_link(), base_link="l1")
    assert model.joint_names == ["j2"] and model.base_link == "l1" and model.tip_link == "l2"
    alone = load(
        robot(
            link("l1"),
            link("l2", 0.5, (0, 0.2, 0), inertia=SIX),
            joint("j2", "revolute", "l1", "l2", xyz=(0.5, 0, 0), axis=(0, 1, 0)),
        )
    )
    assert_same_dynamics(model, alone)


# ---------------------------------------------------------------------------------------------- chain choice and facts


def test_default_base_is_the_root_and_default_tip_the_single_leaf():
    model = load(two_link())
    assert (model.base_link, model.tip_link) == ("base", "l2")
    assert model.source == "<robot_description>"


def test_several_leaves_ask_for_tip_link():
    with pytest.raises(ModelError, match=r"3 leaf links \(tcp, left, right\); give tip_link"):
        load(hand_urdf())


def test_gravity_default_and_effort_limits():
    model = load(two_link(extra_second='<limit effort="0" velocity="1"/>'))
    np.testing.assert_array_equal(model.gravity, [0.0, 0.0, -9.81])
    np.testing.assert_array_equal(model.effort_limits, [40.0, np.inf])  # effort="0" means "not given"
    assert model.joints[0].effort_limit == 40.0


def test_joints_inside_transmission_and_gazebo_are_not_kinematic_joints():
    noise = (
        '<transmission name="t"><joint name="j1"><hardwareInterface>x</hardwareInterface></joint></transmission>'
        '<gazebo reference="l1"><link name="fake"/></gazebo>'
    )
    model = load(two_link().replace("</robot>", noise + "</robot>"))
    assert model.joint_names == ["j1", "j2"]


def test_file_source_is_the_path_and_encoding_declaration_is_honoured(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(
        two_link().replace('<?xml version="1.0"?>', '<?xml version="1.0" encoding="UTF-8"?>'), encoding="utf-8"
    )
    model = urdf.load_urdf_file(path)
    assert model.source == str(path)
    assert_same_dynamics(model, load(two_link()))
    with pytest.raises(ModelError, match=r"broken\.urdf: .*does not parse"):
        (tmp_path / "broken.urdf").write_text("<robot><link name='a'></robot>")
        urdf.load_urdf_file(tmp_path / "broken.urdf")


def test_missing_file():
    with pytest.raises(ModelError, match=r"nowhere\.urdf: cannot read the file"):
        urdf.load_urdf_file("/nonexistent/nowhere.urdf")


# ---------------------------------------------------------------------------------------------- errors


def bad_joint(joint_xml: str) -> str:
    """Two links joined by the given joint element."""
    return robot(link("a"), link("b", 1.0, inertia=SIX), joint_xml)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("this is not xml", r"<robot_description>: not a URDF: the XML does not parse"),
        ("", r"not a URDF: the XML does not parse"),
        ('<sdf version="1.6"><model name="m"/></sdf>', r"top-level element is <sdf>, expected <robot>"),
        ("<robot name='empty'/>", r"<robot> has no <link> elements"),
    ],
)
def test_not_a_urdf(text, message):
    with pytest.raises(ModelError, match=message):
        load(text)


def test_unknown_links_are_named_with_suggestions():
    with pytest.raises(ModelError, match=r"unknown tip_link 'gripper': known links: 'base', 'l1', 'l2'"):
        load(two_link(), tip_link="gripper")
    with pytest.raises(ModelError, match=r"unknown tip_link 'link2': did you mean 'l2'\? known links: 'base'"):
        load(two_link(), tip_link="link2")
    with pytest.raises(ModelError, match=r"unknown base_link 'zzz': known links: 'base', 'l1', 'l2'"):
        load(two_link(), base_link="zzz")


def test_joint_naming_an_undefined_link():
    with pytest.raises(ModelError, match=r"joint 'j': child link 'nope' is not defined"):
        load(bad_joint(joint("j", "revolute", "a", "nope")))


def test_tip_not_below_base_is_a_broken_chain():
    with pytest.raises(ModelError, match=r"broken chain: tip link 'l1' is not a descendant of base link 'l2'"):
        load(two_link(), base_link="l2", tip_link="l1")
    with pytest.raises(ModelError, match=r"broken chain: tip link 'left' is not a descendant of base link 'tcp'"):
        load(hand_urdf(), base_link="tcp", tip_link="left")


def test_link_with_two_parents():
    text = two_link().replace("</robot>", joint("j3", "revolute", "base", "l2") + "</robot>")
    with pytest.raises(ModelError, match=r"link 'l2' has two parents: joint 'j2' .* and joint 'j3'"):
        load(text)


def test_cycle_and_second_tree():
    cycle = robot(
        link("r"),
        link("a"),
        link("b"),
        joint("ra", "fixed", "r", "a", axis=None),
        joint("x", "fixed", "b", "b", axis=None),
    )
    with pytest.raises(ModelError, match=r"the joints form a cycle through link\(s\) b$"):
        load(cycle)
    loop = robot(
        link("r"),
        link("a"),
        link("b"),
        joint("ab", "fixed", "a", "b", axis=None),
        joint("ba", "fixed", "b", "a", axis=None),
    )
    with pytest.raises(ModelError, match=r"cycle through link\(s\) a, b"):
        load(loop.replace(link("r"), ""))
    with pytest.raises(ModelError, match=r"several root links \(r, a\)"):
        load(robot(link("r"), link("a"), link("b"), joint("ab", "revolute", "a", "b")))


def test_no_moving_joints_between_base_and_tip():
    with pytest.raises(ModelError, match=r"no moving joints between base link 'hand' and tip link 'tcp'"):
        load(hand_urdf(), base_link="hand", tip_link="tcp")
    with pytest.raises(ModelError, match=r"no moving joints between base link 'l1' and tip link 'l1'"):
        load(two_link(), base_link="l1", tip_link="l1")


@pytest.mark.parametrize("kind", ["floating", "planar"])
def test_floating_and_planar_joints_on_the_chain(kind):
    text = two_link().replace('type="revolute"><parent link="l1"', f'type="{kind}"><parent link="l1"')
    with pytest.raises(ModelError, match=rf"joint 'j2' on the chain base → l2 is {kind}"):
        load(text)


@pytest.mark.parametrize("kind", ["floating", "planar"])
def test_floating_and_planar_joints_off_the_chain_cannot_be_locked(kind):
    with pytest.raises(ModelError, match=rf"joint 'f1' \({kind}\) hangs off the chain at link 'hand'"):
        load(hand_urdf(finger_kind=kind), tip_link="hand")
    load(
        hand_urdf(finger_kind=kind).replace('parent link="hand"', 'parent link="base"'), tip_link="hand"
    )  # on the base: fine


def projected(full, coordinates, q, qd, qdd):
    """A full model's terms and mass matrix driven along q_full = G q + b and projected: τ = Gᵀ τ_full, Gᵀ D G."""
    G = np.zeros((len(coordinates), len(q)))
    b = np.zeros(len(coordinates))
    for row, (d, a, offset) in enumerate(coordinates):
        G[row, d], b[row] = a, offset
    terms = full.inverse_dynamics(G @ q + b, G @ qd, G @ qdd)
    return G.T @ terms.total, G.T @ terms.gravity, G.T @ full.mass_matrix(G @ q + b) @ G


@pytest.mark.parametrize("method", ["fast", "explicit"])
def test_a_mimic_joint_on_the_chain_follows_its_joint(method):
    """j2 = 2 j1 − 0.3: one input; τ and D are the two-joint chain's, driven along the relation and projected."""
    model = load(two_link(extra_second='<mimic joint="j1" multiplier="2" offset="-0.3"/>'))
    assert model.joint_names == ["j1"] and model.mimic_joints == ("j2",)
    assert [j.name for j in model.chain_joints] == ["j1", "j2"]
    assert "mimic j2" in model.describe() and not model.is_chain
    full = load(two_link())
    rng = np.random.default_rng(4)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-2, 2, (3, 1))
        total, gravity, D = projected(full, [(0, 1.0, 0.0), (0, 2.0, -0.3)], q, qd, qdd)
        terms = model.inverse_dynamics(q, qd, qdd, method=method)
        np.testing.assert_allclose(terms.total, total, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(terms.gravity, gravity, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(model.mass_matrix(q, method=method), D, rtol=1e-12, atol=1e-12)
    with pytest.raises(ModelError, match="not one serial chain"):
        model.chain  # noqa: B018 — the property is the test


def test_an_off_chain_joint_that_mimics_a_chain_joint_moves_as_a_branch():
    """f2 follows j2 (multiplier −1.5): it moves with the chain, its finger a branch; the reference is the chain to
    the finger with f2 as a joint of its own, driven along the relation and projected."""
    text = hand_urdf(mimic="j2").replace('<mimic joint="j2"/>', '<mimic joint="j2" multiplier="-1.5"/>')
    model = load(text, tip_link="hand")
    assert model.joint_names == ["j1", "j2"] and model.locked_joints == ("f1",)
    (branch,) = model.branches
    assert branch.joint.name == "f2" and branch.parent == "j2" and branch.joint.mimic.multiplier == -1.5
    full = load(text.replace('<mimic joint="j2" multiplier="-1.5"/>', ""), tip_link="right")
    assert full.joint_names == ["j1", "j2", "f2"]
    rng = np.random.default_rng(5)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-1, 1, (3, 2))
        total, gravity, D = projected(full, [(0, 1.0, 0.0), (1, 1.0, 0.0), (1, -1.5, 0.0)], q, qd, qdd)
        for method in ("fast", "explicit"):
            terms = model.inverse_dynamics(q, qd, qdd, method=method)
            np.testing.assert_allclose(terms.total, total, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(terms.gravity, gravity, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(model.mass_matrix(q, method=method), D, rtol=1e-12, atol=1e-12)


def test_a_chain_joint_may_follow_a_joint_off_the_chain_which_becomes_an_input():
    """The tip is the right finger, whose joint follows the left one: the left finger's joint is the input."""
    text = hand_urdf(mimic="f1")
    model = load(text, tip_link="right")
    assert model.joint_names == ["j1", "j2", "f1"] and model.mimic_joints == ("f2",) and model.locked_joints == ()
    (branch,) = model.branches
    assert branch.joint.name == "f1" and branch.parent == "j2" and branch.joint.mimic is None
    full = load(text.replace('<mimic joint="f1"/>', ""), tip_link="right")
    locked_left = full.joint_names == ["j1", "j2", "f2"] and full.locked_joints == ("f1",)
    assert locked_left
    q, qd, qdd = np.array([0.3, -0.2, 0.01]), np.array([0.5, 1.0, -0.2]), np.array([1.0, -2.0, 3.0])
    # moving the left finger changes τ of j1 and j2 (it is not locked any more) and its own τ is both fingers'
    assert model.inverse_dynamics(q, qd, qdd).total.shape == (3,)
    D = model.mass_matrix(q)
    np.testing.assert_allclose(D, D.T, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(D) > 0)


def test_mimic_relations_compose_and_follow_held_joints():
    """A mimic of a mimic follows the last one's joint (relations composed); one of a locked joint sits at its
    offset, as does one of a fixed joint; one of a joint the file does not have is an input, with a warning."""
    arm = two_link(extra_second='<mimic joint="m" multiplier="3" offset="0.1"/>')
    arm = arm.replace(
        "</robot>",
        link("stub", 0.1, inertia=SIX)
        + joint("m", "revolute", "l1", "stub", extra='<mimic joint="j1" multiplier="-0.5" offset="0.2"/>')
        + "</robot>",
    )
    model = load(arm, tip_link="l2")
    (j2,) = [j for j in model.chain_joints if j.name == "j2"]
    assert j2.mimic.joint == "j1" and j2.mimic.multiplier == pytest.approx(-1.5)
    assert j2.mimic.offset == pytest.approx(0.7)
    assert [b.joint.name for b in model.branches] == ["m"]
    held_text = hand_urdf(mimic="f1").replace('<mimic joint="f1"/>', '<mimic joint="f1" offset="0.01"/>')
    held = load(held_text, tip_link="hand")
    assert held.locked_joints == ("f1", "f2") and not held.branches
    moved = load(
        hand_urdf(mimic="f1")
        .replace('<mimic joint="f1"/>', "")
        .replace('xyz="0.0 -0.02 0.06"', 'xyz="0.0 -0.03 0.06"'),
        tip_link="hand",
    )  # f2 held at 0.01 along its −y axis
    for a, b in zip(held.bodies, moved.bodies):
        assert_same_body(a, b)
    ghost = two_link(extra_second='<mimic joint="nobody"/>')
    model = load(ghost)
    assert model.joint_names == ["j1", "j2"]
    assert model.warnings == (
        "<robot_description>: joint 'j2' mimics 'nobody', which the file does not define: it "
        "is taken as an independent joint",
    )
    circle = two_link(extra_first='<mimic joint="j2"/>', extra_second='<mimic joint="j1"/>')
    with pytest.raises(ModelError, match=r"mimic joints follow each other in a circle: j1 → j2 → j1"):
        load(circle)


def test_urdf_dynamics_is_read_shown_and_used_only_when_asked():
    text = two_link(extra_first='<dynamics damping="0.5" friction="0.2"/>', extra_second='<dynamics damping="0.1"/>')
    model = load(text)
    assert [(j.damping, j.friction) for j in model.joints] == [(0.5, 0.2), (0.1, 0.0)]
    assert not model.friction.active
    assert "URDF <dynamics> of 2 joints not used (damping 0.5,0.1; friction 0.2,0)" in model.describe()
    used = model.with_urdf_friction(smoothing=0.01)
    assert used.friction.viscous.tolist() == [0.5, 0.1] and used.friction.coulomb.tolist() == [0.2, 0.0]
    assert "friction (URDF <dynamics>)" in used.describe() and "not used" not in used.describe()
    q, qd, qdd = np.array([0.1, 0.2]), np.array([0.3, -0.4]), np.zeros(2)
    np.testing.assert_allclose(
        used.inverse_dynamics(q, qd, qdd).friction, [0.5 * 0.3 + 0.2 * np.tanh(30.0), 0.1 * -0.4], rtol=1e-14
    )
    with pytest.raises(ModelError, match=r"URDF <dynamics>: friction coefficients must be ≥ 0"):
        load(two_link(extra_second='<dynamics damping="-1"/>')).with_urdf_friction()
    # a mimic joint's damping is reflected onto the joint it follows: a² · damping
    mimic = load(two_link(extra_second='<mimic joint="j1" multiplier="2"/><dynamics damping="0.1" friction="0.3"/>'))
    assert mimic.urdf_friction[0].tolist() == [pytest.approx(0.4)] and mimic.urdf_friction[1].tolist() == [0.6]


def test_unknown_joint_type():
    with pytest.raises(ModelError, match=r"joint 'j': unknown joint type 'hinge'"):
        load(bad_joint(joint("j", "hinge", "a", "b")))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (bad_joint('<joint name="j" type="revolute"><child link="b"/></joint>'), r"joint 'j': has no <parent> element"),
        (bad_joint('<joint name="j" type="revolute"><parent link="a"/></joint>'), r"joint 'j': has no <child> element"),
        (
            bad_joint('<joint name="j" type="revolute"><parent link="a"/><child/></joint>'),
            r"joint 'j': <child> has no 'link' attribute",
        ),
        (
            bad_joint('<joint type="revolute"><parent link="a"/><child link="b"/></joint>'),
            r"a <joint>: <joint> has no 'name' attribute",
        ),
        (
            bad_joint('<joint name="j"><parent link="a"/><child link="b"/></joint>'),
            r"joint 'j': <joint> has no 'type' attribute",
        ),
        (robot("<link/>"), r"a <link>: <link> has no 'name' attribute"),
        (
            robot(
                link("a"),
                '<link name="b"><inertial><mass/>'
                '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>',
            ),
            r"link 'b': <mass> has no 'value' attribute",
        ),
        (
            robot(
                '<link name="b"><inertial><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>'
            ),
            r"link 'b': <inertial> has no <mass>",
        ),
        (
            robot('<link name="b"><inertial><mass value="1"/></inertial></link>'),
            r"link 'b': <inertial> has no <inertia>",
        ),
        (
            robot(
                '<link name="b"><inertial><mass value="1"/>'
                '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0"/></inertial></link>'
            ),
            r"link 'b': <inertia> has no 'izz' attribute",
        ),
        (
            bad_joint(joint("j", "revolute", "a", "b", extra='<mimic multiplier="1"/>')),
            r"joint 'j': <mimic> has no 'joint' attribute",
        ),
    ],
)
def test_missing_required_attribute(text, message):
    with pytest.raises(ModelError, match=message):
        load(text)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            bad_joint(joint("j", "revolute", "a", "b").replace('xyz="0.0 0.0 0.0"', 'xyz="0 0 abc"', 1)),
            r"joint 'j': <origin xyz=\"0 0 abc\">: 'abc' is not a number",
        ),
        (
            bad_joint(joint("j", "revolute", "a", "b").replace('rpy="0.0 0.0 0.0"', 'rpy="0 0"')),
            r"joint 'j': <origin rpy=\"0 0\"> must be 3 numbers, got 2 values",
        ),
        (
            bad_joint(joint("j", "revolute", "a", "b", axis=None).replace("</joint>", '<axis xyz="0 1 nan"/></joint>')),
            r"<axis xyz=\"0 1 nan\">: 'nan' is not a finite number",
        ),
        (
            bad_joint(joint("j", "revolute", "a", "b", extra='<limit effort="lots"/>')),
            r"joint 'j': <limit effort=\"lots\">: 'lots' is not a number",
        ),
        (
            robot(link("a", 1.0, inertia=SIX).replace('<mass value="1.0"/>', '<mass value="heavy"/>')),
            r"link 'a': <mass value=\"heavy\">: 'heavy' is not a number",
        ),
        (
            robot(link("a", 1.0, inertia=SIX).replace('ixx="0.03"', 'ixx="1,5"')),
            r"link 'a': <inertia ixx=\"1,5\">: '1,5' is not a number",
        ),
        (
            robot(link("a", 1.0, inertia=SIX).replace('<origin xyz="0.0 0.0 0.0"', '<origin xyz="0 0 x"', 1)),
            r"link 'a': <origin xyz=\"0 0 x\">: 'x' is not a number",
        ),
    ],
)
def test_values_that_are_not_numbers(text, message):
    with pytest.raises(ModelError, match=message):
        load(text)


def test_negative_mass_names_the_link():
    text = two_link().replace(link("l2", 0.5, (0, 0.2, 0), inertia=SIX), link("l2", -0.5, (0, 0.2, 0), inertia=SIX))
    with pytest.raises(ModelError, match=r"<robot_description>: link 'l2' <inertial>: negative mass -0.5 kg"):
        load(text)


@pytest.mark.parametrize(
    ("six", "message"),
    [
        ((1.0, 0, 0, 1.0, 0, 3.0), r"link 'l2' <inertial>: inertia not physically valid: .*triangle inequality"),
        (
            (-1.0, 0, 0, 1.0, 0, 1.0),
            r"link 'l2' <inertial>: inertia not physically valid: a principal moment is negative",
        ),
        ((1.0, 2.0, 0, 1.0, 0, 1.0), r"link 'l2' <inertial>: inertia not physically valid"),
    ],
)
def test_unphysical_inertia_names_the_link_in_a_warning_and_strict_refuses_it(six, message):
    text = two_link().replace(link("l2", 0.5, (0, 0.2, 0), inertia=SIX), link("l2", 0.5, (0, 0.2, 0), inertia=six))
    model = load(text)
    (warning,) = model.warnings
    assert re.search(message, warning) and warning.endswith("loaded as given (strict_inertia refuses it)")
    with pytest.raises(ModelError, match="<robot_description>: " + message):
        load(text, strict_inertia=True)


def test_round_off_in_an_inertia_is_not_a_violation():
    """An exporter's ±1e-35 on a 1.3 kg point mass, −2e-22 beside 3e-6: zero within the body's scale."""
    for six in ((0.0, 2.4e-35, 0.0, 0.0, 0.0, 0.0), (3e-6, 0.0, 0.0, 3e-6, 2e-22, 1e-22)):
        text = two_link().replace(link("l2", 0.5, (0, 0.2, 0), inertia=SIX), link("l2", 1.3, (0, 0.2, 0), inertia=six))
        assert load(text, strict_inertia=True).warnings == ()


def test_unphysical_link_in_a_folded_subtree_is_caught_before_folding():
    """The hand's own inertia would hide the TCP's negative moment once summed: each link is checked on its own."""
    text = hand_urdf().replace(link("tcp"), link("tcp", 0.01, inertia=(-1e-4, 0, 0, 1e-4, 0, 1e-4)))
    (warning,) = load(text, tip_link="hand").warnings
    assert warning.startswith(
        "<robot_description>: link 'tcp' <inertial>: inertia not physically valid: a principal moment is negative"
    )


def test_zero_length_axis():
    with pytest.raises(ModelError, match=r"joint 'j2': <axis xyz> has zero length"):
        load(two_link().replace('<axis xyz="0.0 1.0 0.0"/>', '<axis xyz="0 0 0"/>'))
    with pytest.raises(ModelError, match=r"joint 'f1': <axis xyz> has zero length"):  # also on a locked joint
        text = hand_urdf().replace(
            '<child link="left"/>', '<child link="left"/><axis xyz="0 0 0"/>'
        )  # the first <axis> counts
        load(text, tip_link="hand")


def test_negative_effort_limit():
    with pytest.raises(ModelError, match=r"joint 'j2': <limit effort=\"-3\"> must be ≥ 0"):
        load(two_link(extra_second='<limit effort="-3" velocity="1"/>'))


def test_duplicate_names():
    with pytest.raises(ModelError, match=r"link 'l1' is defined twice"):
        load(two_link().replace("</robot>", link("l1") + "</robot>"))
    with pytest.raises(ModelError, match=r"joint 'j2' is defined twice"):
        load(two_link().replace("</robot>", link("l3") + joint("j2", "fixed", "l2", "l3", axis=None) + "</robot>"))


def test_errors_from_a_file_name_the_file(tmp_path):
    path = tmp_path / "bad_arm.urdf"
    path.write_text(two_link(extra_first='<mimic joint="j2"/>', extra_second='<mimic joint="j1"/>'))
    with pytest.raises(ModelError, match=r"bad_arm\.urdf: mimic joints follow each other in a circle") as info:
        urdf.load_urdf_file(path)
    assert info.value.source == str(path)
