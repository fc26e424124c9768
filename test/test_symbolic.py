"""Closed forms (robot_dynamics.symbolic): the lecture's slides exactly, generated code against the numeric core."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
import sys
import tempfile
import textwrap
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

sympy = pytest.importorskip("sympy")

import robot_dynamics  # noqa: E402
from robot_dynamics import ModelError, load_model  # noqa: E402
from robot_dynamics.cli import main  # noqa: E402
from robot_dynamics.dynamics import explicit  # noqa: E402
from robot_dynamics.model import RigidBody  # noqa: E402
from robot_dynamics.symbolic import ClosedForm, derive, render  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from chains import random_model, random_state  # noqa: E402

CONFIG = Path(__file__).resolve().parent.parent / "config"
TWO_LINK = CONFIG / "two_link_arm.yaml"
PUMA = CONFIG / "puma560.yaml"
TOLERANCE = 1e-10


# ---------------------------------------------------------------------------------------------- the lecture
def lecture(s: dict) -> dict[str, sympy.Expr]:
    """The two-link closed form of docs/model.md#two-link-arm, coefficient by coefficient, in the form's own symbols."""
    m1, m2, L1, L2, r, g = (s[k] for k in ("m1", "m2", "L1", "L2", "r", "g"))
    q1, q2, qd1, qd2, qdd1, qdd2 = (s[k] for k in ("q1", "q2", "qd1", "qd2", "qdd1", "qdd2"))
    c1, c2, s2, c12 = sympy.cos(q1), sympy.cos(q2), sympy.sin(q2), sympy.cos(q1 + q2)
    R = sympy.Rational
    slide = {
        "D11": (m1 / 3 + m2) * L1**2 + m2 * L2**2 / 3 + m2 * L1 * L2 * c2 + r**2 * (m1 + m2) / 4,
        "D12": m2 * L2**2 / 3 + m2 * r**2 / 4 + m2 * L1 * L2 * c2 / 2,
        "D22": m2 * L2**2 / 3 + m2 * r**2 / 4,
        "h111": sympy.Integer(0),
        "h112": -R(1, 2) * m2 * L1 * L2 * s2,
        "h121": -R(1, 2) * m2 * L1 * L2 * s2,
        "h122": -R(1, 2) * m2 * L1 * L2 * s2,
        "h211": R(1, 2) * m2 * L1 * L2 * s2,
        "h212": sympy.Integer(0),
        "h221": sympy.Integer(0),
        "h222": sympy.Integer(0),
        "C1": m1 * g * L1 * c1 / 2 + m2 * g * L1 * c1 + m2 * g * L2 * c12 / 2,
        "C2": m2 * g * L2 * c12 / 2,
    }
    slide["D21"] = slide["D12"]
    slide["tau1"] = (
        slide["D11"] * qdd1
        + slide["D12"] * qdd2
        - m2 * L1 * L2 * s2 * qd1 * qd2
        - m2 * L1 * L2 * s2 * qd2**2 / 2
        + slide["C1"]
    )
    # docs/model.md#the-h2-slide: one slide writes h_2 with θ̇2²; the correct term (final τ2 slide, h_211) has θ̇1².
    slide["tau2"] = slide["D12"] * qdd1 + slide["D22"] * qdd2 + m2 * L1 * L2 * s2 * qd1**2 / 2 + slide["C2"]
    return slide


def coefficient(form: ClosedForm, name: str) -> sympy.Expr:
    """D11, h212, C2 … of a form, by the lecture's 1-based name."""
    index = [int(ch) - 1 for ch in name[1:]]
    if name[0] == "D":
        return form.D[index[0], index[1]]
    if name[0] == "h":
        return form.h[index[0], index[1], index[2]]
    return form.C[index[0]]


def is_zero(expr: sympy.Expr) -> bool:
    """sympy's simplification of the expression is 0."""
    return sympy.simplify(sympy.expand_trig(sympy.expand(expr))) == 0


@pytest.fixture(scope="module")
def lecture_form() -> ClosedForm:
    return derive(TWO_LINK, symbolic=True)


def test_two_link_torques_are_the_lectures_exactly(lecture_form):
    slide = lecture(lecture_form.symbols)
    assert is_zero(lecture_form.tau[0] - slide["tau1"])
    assert is_zero(lecture_form.tau[1] - slide["tau2"])


@pytest.mark.parametrize(
    "name", ["D11", "D12", "D21", "D22", "h111", "h112", "h121", "h122", "h211", "h212", "h221", "h222", "C1", "C2"]
)
def test_each_two_link_coefficient_matches_its_slide(lecture_form, name):
    assert is_zero(coefficient(lecture_form, name) - lecture(lecture_form.symbols)[name])


def test_zero_coefficients_come_out_as_exact_zeros(lecture_form):
    for name in ("h111", "h212", "h221", "h222"):
        assert coefficient(lecture_form, name) == 0  # no simplification needed: the normal form is unique


def test_h2_has_theta1_dot_squared_not_the_slide_typo(lecture_form):
    s = lecture_form.symbols
    h2 = lecture_form.coriolis[1]
    assert sympy.Poly(h2, s["qd1"], s["qd2"]).monoms() == [(2, 0)]
    assert is_zero(h2 - s["m2"] * s["L1"] * s["L2"] * sympy.sin(s["q2"]) * s["qd1"] ** 2 / 2)


def test_torques_are_grouped_as_on_the_slides(lecture_form):
    s = lecture_form.symbols
    factors = [factor for factor, _ in lecture_form.terms(0)]
    assert factors == [s["qdd1"], s["qdd2"], s["qd1"] * s["qd2"], s["qd2"] ** 2, 1]
    assert [factor for factor, _ in lecture_form.terms(1)] == [s["qdd1"], s["qdd2"], s["qd1"] ** 2, 1]
    # the readable form already shows cos(θ1 + θ2), as the lecture writes c12
    assert lecture_form.C[1].has(sympy.cos(s["q1"] + s["q2"]))


def test_symbols_name_everything_used(lecture_form):
    names = {"q1", "q2", "qd1", "qd2", "qdd1", "qdd2", "L1", "L2", "m1", "m2", "r", "g"}
    assert set(lecture_form.symbols) == names
    free = set().union(*(e.free_symbols for e in lecture_form.tau))
    assert free <= set(lecture_form.symbols.values())
    assert lecture_form.values == {"L1": 0.5, "L2": 0.4, "m1": 3.0, "m2": 2.0, "r": 0.03, "g": 9.81}


def test_slender_drops_exactly_the_r_squared_terms(lecture_form):
    slender = derive(TWO_LINK, symbolic=True, slender=True)
    s = slender.symbols
    assert all(not e.has(s["r"]) for e in slender.tau)
    for i in range(2):
        assert is_zero(slender.tau[i] - lecture_form.tau[i].subs(s["r"], 0))
    assert slender.slender and "slender" in render(slender, "text")


def test_symbolic_form_at_the_files_values_is_the_numeric_form(lecture_form):
    numeric = derive(TWO_LINK)
    assert not numeric.symbolic and set(numeric.symbols) == {"q1", "q2", "qd1", "qd2", "qdd1", "qdd2"}
    values = {lecture_form.symbols[k]: v for k, v in lecture_form.values.items()}
    rng = np.random.default_rng(3)
    for _ in range(5):
        state = dict(zip((*numeric.q, *numeric.qd, *numeric.qdd), rng.uniform(-2, 2, 6)))
        for a, b in zip(lecture_form.tau, numeric.tau):
            assert float(a.subs(values).subs(state)) == pytest.approx(float(b.subs(state)), abs=1e-12)


def test_coriolis_coefficients_are_the_christoffel_symbols_of_D(lecture_form):
    """h_icd = ½ (∂D_ic/∂q_d + ∂D_id/∂q_c − ∂D_cd/∂q_i): the lecture's h from U_jcd, checked against D alone."""
    f = lecture_form
    n = f.dof
    for i in range(n):
        for c in range(n):
            for d in range(n):
                christoffel = (
                    sympy.diff(f.D[i, c], f.q[d]) + sympy.diff(f.D[i, d], f.q[c]) - sympy.diff(f.D[c, d], f.q[i])
                ) / 2
                assert is_zero(f.h[i, c, d] - christoffel)
    assert f.D == f.D.T


def test_latex_reads_like_the_slides(lecture_form):
    tex = render(lecture_form, "latex", coefficients=True)
    assert "\\tau_{1} &=" in tex and "\\ddot{q}_{1}" in tex and "\\dot{q}_{1} \\dot{q}_{2}" in tex
    assert "h_{212} &= 0" in tex and "\\cos{\\left(q_{1} + q_{2} \\right)}" in tex


def test_text_lists_the_coefficients_on_request(lecture_form):
    plain = render(lecture_form, "text")
    full = render(lecture_form, "text", coefficients=True)
    assert "h_122 =" not in plain and "h_122 = -L1*L2*m2*sin(q2)/2" in full
    assert "D_12 =" in full and "C_2 = L2*g*m2*cos(q1 + q2)/2" in full


# ---------------------------------------------------------------------------------------------- generated code
def python_torques(form: ClosedForm):
    """The generated Python module's torques function."""
    namespace: dict = {}
    exec(compile(render(form, "python"), f"<{form.name}>", "exec"), namespace)
    return namespace["torques"]


def c_torques(form: ClosedForm, tmp_path: Path):
    """The generated C, compiled with the machine's compiler and loaded with ctypes, as f(q, qd, qdd) → 4 arrays."""
    compiler = shutil.which("gcc") or shutil.which("cc")
    if compiler is None:
        pytest.skip("no C compiler")
    folder = Path(tempfile.mkdtemp(dir=tmp_path))
    source, library = folder / "torques.c", folder / "libtorques.so"
    source.write_text(render(form, "c"))
    subprocess.run(
        [compiler, "-std=c99", "-O1", "-Wall", "-Werror", "-shared", "-fPIC", str(source), "-o", str(library), "-lm"],
        check=True,
        capture_output=True,
    )
    lib = ctypes.CDLL(str(library))
    n = form.dof
    used = [name for name in form.values if any(e.has(form.symbols[name]) for e in form.tau)]
    params = np.array([form.values[name] for name in used], dtype=float)
    if used:  # the file's values are also in the library, in the same order
        defaults = (ctypes.c_double * len(used)).in_dll(lib, "torques_default_params")
        assert list(defaults) == list(params)

    def torques(q, qd, qdd):
        outs = [np.zeros(n) for _ in range(4)]
        ins = [np.ascontiguousarray(x, dtype=float) for x in (q, qd, qdd)] + ([params] if used else [])
        pointer = ctypes.POINTER(ctypes.c_double)
        lib.torques(*(a.ctypes.data_as(pointer) for a in ins + outs))
        return outs

    return torques


def assert_agrees_with_core(model, torques, states: int = 25, seed: int = 0) -> None:
    """(tau, inertia, coriolis, gravity) of generated code = the numeric core, explicit and fast, to 1e-10."""
    rng = np.random.default_rng(seed)
    for _ in range(states):
        q, qd, qdd = random_state(rng, model.dof)
        tau, inertia, coriolis, gravity = (np.asarray(x, dtype=float) for x in torques(q, qd, qdd))
        for method in ("explicit", "fast"):
            core = model.inverse_dynamics(q, qd, qdd, method=method)
            scale = max(1.0, float(np.max(np.abs(core.total))))
            for ours, theirs in ((inertia, core.inertia), (coriolis, core.coriolis), (gravity, core.gravity)):
                np.testing.assert_allclose(ours, theirs, rtol=0, atol=TOLERANCE * scale)
            np.testing.assert_allclose(tau, core.inertia + core.coriolis + core.gravity, rtol=0, atol=TOLERANCE * scale)


URDF_CHAIN = """<?xml version="1.0"?>
<robot name="urdf_chain">
  <link name="base"/>
  <link name="a"><inertial><origin xyz="0.05 0.02 0.1" rpy="0.3 -0.2 0.1"/><mass value="2.5"/>
    <inertia ixx="0.02" ixy="0.001" ixz="-0.002" iyy="0.025" iyz="0.0015" izz="0.018"/></inertial></link>
  <link name="b"><inertial><origin xyz="0.2 0 0.01" rpy="0 0 0"/><mass value="1.2"/>
    <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.012" iyz="0" izz="0.011"/></inertial></link>
  <link name="bracket"><inertial><origin xyz="0 0.03 0" rpy="0 0 0"/><mass value="0.3"/>
    <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0003"/></inertial></link>
  <link name="c"><inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="0.7"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.0005"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/><limit effort="80" lower="-3" upper="3" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/>
    <origin xyz="0.1 0 0.2" rpy="1.5707963267948966 0 0.4"/><axis xyz="0.3 0.5 0.8"/></joint>
  <joint name="fix" type="fixed"><parent link="b"/><child link="bracket"/><origin xyz="0.4 0 0" rpy="0 0.2 0"/></joint>
  <joint name="j3" type="prismatic"><parent link="bracket"/><child link="c"/>
    <origin xyz="0 0.05 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit effort="50" lower="0" upper="0.5" velocity="1"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def puma_form() -> ClosedForm:
    return derive(PUMA)


@pytest.fixture(scope="module")
def urdf_path(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("urdf") / "urdf_chain.urdf"
    path.write_text(URDF_CHAIN)
    return path


CODE_CASES = ["two-link numeric", "two-link symbolic", "puma560", "urdf chain", "random RobotModel"]


@pytest.fixture(scope="module")
def code_cases(puma_form: ClosedForm, urdf_path: Path) -> dict[str, tuple[object, ClosedForm]]:
    """label → (the model for the core, its closed form), derived once for the module."""
    chain = random_model(np.random.default_rng(11), 3, prismatic_share=0.5)
    return {
        "two-link numeric": (load_model(TWO_LINK), derive(TWO_LINK)),
        "two-link symbolic": (load_model(TWO_LINK), derive(TWO_LINK, symbolic=True)),
        "puma560": (load_model(PUMA), puma_form),
        "urdf chain": (load_model(urdf_path), derive(urdf_path)),
        "random RobotModel": (chain, derive(chain)),
    }


@pytest.mark.parametrize("case", CODE_CASES)
def test_generated_python_agrees_with_the_core(case, code_cases):
    model, form = code_cases[case]
    assert_agrees_with_core(model, python_torques(form), seed=CODE_CASES.index(case))


@pytest.mark.parametrize("case", CODE_CASES)
def test_generated_c_agrees_with_the_core(case, code_cases, tmp_path):
    model, form = code_cases[case]
    assert_agrees_with_core(model, c_torques(form, tmp_path), seed=100 + CODE_CASES.index(case))


def test_urdf_text_and_a_chosen_sub_chain(urdf_path):
    whole = derive(URDF_CHAIN)  # URDF text, as load_model takes it
    assert whole.dof == 3 and whole.name == "<robot_description>"
    part = load_model(urdf_path, tip_link="b")
    assert_agrees_with_core(part, python_torques(derive(part)), states=5)


TRIPLE_QUOTE = '"' * 3
ODD_NAME = (
    f"name: 'odd */ name {TRIPLE_QUOTE} \\ end'\n"  # a C comment's end, a docstring's end and a backslash
    "parameters: {m: 1.0}\n"
    "gravity: [0, 0, -9.81]\n"
    "joints:\n"
    "  - {type: revolute, a: 0.3, alpha: pi/2, link: {mass: m, com: [0.1, 0, 0]}}\n"
)


def test_any_model_name_makes_valid_code(tmp_path):
    path = tmp_path / "odd.yaml"
    path.write_text(ODD_NAME)
    form = derive(path, symbolic=True)
    assert "*/" in form.name and TRIPLE_QUOTE in form.name and "\\" in form.name
    assert_agrees_with_core(load_model(path), python_torques(form), states=3)
    assert_agrees_with_core(load_model(path), c_torques(form, tmp_path), states=3)


def test_symbolic_python_takes_the_parameters_as_keywords(tmp_path):
    form = derive(TWO_LINK, symbolic=True)
    torques = python_torques(form)
    heavy = load_model(TWO_LINK)
    q, qd, qdd = np.array([0.3, -0.5]), np.array([1.0, 2.0]), np.array([-1.0, 0.5])
    assert torques(q, qd, qdd)[0] == pytest.approx(heavy.inverse_dynamics(q, qd, qdd).total, abs=1e-12)
    doubled = torques(q, qd, qdd, m1=6.0, m2=4.0)[0]  # every term is linear in the masses
    assert doubled == pytest.approx(2 * heavy.inverse_dynamics(q, qd, qdd).total, abs=1e-12)


def test_symbolic_puma_code_agrees_with_the_core():
    form = derive(PUMA, symbolic=True)
    assert_agrees_with_core(load_model(PUMA), python_torques(form), states=10, seed=7)


def test_code_uses_cse_and_stays_small(puma_form):
    code = render(puma_form, "python")
    assert "x0 = " in code and len(code) < 40_000


# ---------------------------------------------------------------------------------------------- other DH files
MODIFIED_WITH_PRISMATIC = """
    name: rpr
    convention: modified
    parameters: {L1: 0.4, L3: 0.25, m1: 2.0, m2: 1.5, m3: 0.8, r: 0.02, e: 0.1}
    gravity: [0, 0, -9.81]
    joints:
      - {name: j1, type: revolute, a: 0, alpha: 0, d: 0.2,
         link: {mass: m1, com: [L1/2, 0, 0], cylinder: {length: L1, radius: r, axis: x}}}
      - {name: j2, type: prismatic, a: L1, alpha: -pi/2, theta: pi/2,
         link: {mass: m2, com: [0, 0, -e], box: {size: [0.05, 0.05, 2*e]}}}
      - {name: j3, type: revolute, a: 0, alpha: pi/2, d: e,
         link: {mass: m3, com: [L3/2, 0, 0], rod: {length: L3, axis: x}}}
"""


def test_modified_dh_with_a_prismatic_joint_symbolic_and_numeric(tmp_path):
    path = tmp_path / "rpr.yaml"
    path.write_text(textwrap.dedent(MODIFIED_WITH_PRISMATIC))
    model = load_model(path)
    for symbolic in (False, True):
        form = derive(path, symbolic=symbolic)
        assert_agrees_with_core(model, python_torques(form), states=10, seed=int(symbolic))
    form = derive(path, symbolic=True)
    assert form.symbols["q2"] in form.D.free_symbols  # a prismatic joint's q enters polynomially
    assert not form.D.has(sympy.sin(form.symbols["q2"]))


# ---------------------------------------------------------------------------------------------- the Puma 560 file
# Corke, mdl_puma560 (robotics-toolbox-matlab): masses, centres of mass and diagonal inertias about them.
CORKE_PUMA = [
    (0.0, [0, 0, 0], [0, 0.35, 0]),
    (17.4, [-0.3638, 0.006, 0.2275], [0.13, 0.524, 0.539]),
    (4.8, [-0.0203, -0.0141, 0.070], [0.066, 0.086, 0.0125]),
    (0.82, [0, 0.019, 0], [1.8e-3, 1.3e-3, 1.8e-3]),
    (0.34, [0, 0, 0], [0.3e-3, 0.4e-3, 0.3e-3]),
    (0.09, [0, 0, 0.032], [0.15e-3, 0.15e-3, 0.04e-3]),
]


def test_puma_file_reproduces_the_published_model_exactly():
    """The file's two repairs (link 1 and 3, see its header) change no D, h or C at any configuration."""
    model = load_model(PUMA)
    bodies = [RigidBody.of(m, com, np.diag(I)) for m, com, I in CORKE_PUMA]  # not validated: two are unphysical
    published = replace(
        model.chain,
        pseudo_inertia=np.array([b.pseudo_inertia() for b in bodies]),
        mass=np.array([b.mass for b in bodies]),
        com=np.array([b.com for b in bodies]),
    )
    geometry = [
        (0, np.pi / 2, 0),
        (0.4318, 0, 0),
        (0.0203, -np.pi / 2, 0.15005),
        (0, np.pi / 2, 0.4318),
        (0, -np.pi / 2, 0),
        (0, 0, 0),
    ]
    q = np.zeros(6)
    for k, (a, alpha, d) in enumerate(geometry):  # the DH table as published, through the file's frames
        A = explicit.link_transforms(model.chain, q)[k]
        expected = np.array(
            [[1, 0, 0, a], [0, np.cos(alpha), -np.sin(alpha), 0], [0, np.sin(alpha), np.cos(alpha), d], [0, 0, 0, 1]]
        )
        np.testing.assert_allclose(A, expected, atol=1e-15)
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        for ours, theirs in zip(explicit.coefficients(model.chain, q), explicit.coefficients(published, q)):
            np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-13)


def test_puma_unseen_parameters_cancel_symbolically():
    """m1 (link 1 never moves its centre) and dI3 (the file's repair) appear in no torque: the derivation shows it."""
    form = derive(PUMA, symbolic=True)
    free = set().union(*(e.free_symbols for e in form.tau))
    assert form.symbols["m1"] not in free and form.symbols["dI3"] not in free
    assert {form.symbols[k] for k in ("a2", "a3", "d3", "d4", "m2", "m6", "g")} <= free


def test_puma_structure(puma_form):
    f = puma_form
    q1 = f.symbols["q1"]
    assert not f.D.has(q1) and not f.C.has(q1)  # joint 1 is vertical: nothing depends on its angle
    assert f.C[0] == 0 and f.C[5] == 0  # no gravity torque about the vertical axis, nor for the centred flange
    assert f.D == f.D.T


# ---------------------------------------------------------------------------------------------- errors
def same_error(path, **kwargs) -> None:
    """derive fails with exactly the message that loading the model for the core gives."""
    with pytest.raises(ModelError) as core:
        load_model(path)
    with pytest.raises(ModelError) as ours:
        derive(path, **kwargs)
    assert str(ours.value) == str(core.value)


BAD_DH = {
    "negative mass": "gravity: [0, 0, -9.81]\njoints:\n  - {type: revolute, a: 1, link: {mass: -1}}\n",
    "unknown name": "gravity: [0, 0, -9.81]\njoints:\n  - {type: revolute, a: L9, link: {mass: 1}}\n",
    "bad yaml": "gravity: [0, 0\n",
    "no joints": "gravity: [0, 0, -9.81]\njoints: []\n",
    "bad type": "gravity: [0, 0, -9.81]\njoints:\n  - {type: spherical, link: {mass: 1}}\n",
}


@pytest.mark.parametrize("symbolic", [False, True])
@pytest.mark.parametrize("case", sorted(BAD_DH))
def test_bad_dh_files_fail_as_in_the_core(tmp_path, case, symbolic):
    path = tmp_path / "bad.yaml"
    path.write_text(BAD_DH[case])
    same_error(path, symbolic=symbolic)


def test_bad_urdf_and_missing_files_fail_as_in_the_core(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'><parent link='a'/></joint></robot>")
    same_error(bad)
    same_error(tmp_path / "missing.yaml")
    same_error(tmp_path / "missing.urdf")


def test_symbolic_and_slender_need_a_dh_file(urdf_path):
    with pytest.raises(ModelError, match="DH file"):
        derive(urdf_path, symbolic=True)
    with pytest.raises(ModelError, match="DH file"):
        derive(urdf_path, slender=True)
    model = load_model(TWO_LINK)
    with pytest.raises(ModelError, match="DH file path"):
        derive(model, symbolic=True)
    with pytest.raises(ModelError, match="DH file path"):
        derive(model, slender=True)
    with pytest.raises(ModelError, match="no cylinder"):
        derive(PUMA, slender=True)
    with pytest.raises(ModelError, match="file path or a RobotModel"):
        derive(42)  # type: ignore[arg-type]


def test_a_parameter_named_like_a_joint_variable_is_refused(tmp_path):
    path = tmp_path / "clash.yaml"
    path.write_text(
        "parameters: {q1: 0.5}\ngravity: [0, 0, -9.81]\njoints:\n  - {type: revolute, a: q1, link: {mass: 1}}\n"
    )
    assert derive(path).dof == 1  # numerically the name is harmless
    with pytest.raises(ModelError, match="'q1' is also the name of a joint variable"):
        derive(path, symbolic=True)


def test_render_refuses_unknown_formats(lecture_form):
    with pytest.raises(ModelError, match="unknown format"):
        render(lecture_form, "fortran")
    with pytest.raises(ModelError, match="text and latex"):
        render(lecture_form, "c", coefficients=True)


def test_a_payload_on_a_loaded_model_enters_the_closed_form():
    model = load_model(TWO_LINK).with_payload(1.5, (0.02, 0.01, 0.0))
    assert_agrees_with_core(model, python_torques(derive(model)), states=5)


# ---------------------------------------------------------------------------------------------- the command
def test_cli_prints_the_lectures_grouping(capsys):
    assert main(["derive", str(TWO_LINK), "--symbolic"]) == 0
    out = capsys.readouterr().out
    assert "tau1:" in out and "qd1*qd2    -L1*L2*m2*sin(q2)" in out and "L2*g*m2*cos(q1 + q2)/2" in out


def test_cli_writes_code_to_a_file(tmp_path, capsys):
    target = tmp_path / "two_link.py"
    assert main(["derive", str(TWO_LINK), "--format", "python", "-o", str(target)]) == 0
    namespace: dict = {}
    exec(target.read_text(), namespace)
    q = np.array([0.2, 0.4])
    expected = robot_dynamics.load_model(TWO_LINK).inverse_dynamics(q, q, q).total
    assert namespace["torques"](q, q, q)[0] == pytest.approx(expected, abs=1e-12)
    assert capsys.readouterr().out == ""


@pytest.mark.parametrize(
    "argv, message",
    [
        (["config/puma560.yaml", "--slender"], "no cylinder link"),
        (["missing.yaml"], "no such file"),
        (["{urdf}", "--symbolic"], "need a DH file"),
        (["{two_link}", "-o", "/nonexistent/dir/out.txt"], "cannot write"),
    ],
)
def test_cli_errors_are_one_line_with_exit_code_2(argv, message, capsys, urdf_path, monkeypatch):
    monkeypatch.chdir(CONFIG.parent)
    argv = [a.format(urdf=urdf_path, two_link=TWO_LINK) for a in argv]
    assert main(["derive", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("robot-dynamics derive: error:") and message in err


def test_cli_chooses_a_urdf_sub_chain(urdf_path, capsys):
    assert main(["derive", str(urdf_path), "--tip-link", "b", "--coefficients"]) == 0
    out = capsys.readouterr().out
    assert "2 joints" in out and "h_222 =" in out and "tau3" not in out
    assert main(["derive", str(urdf_path), "--tip-link", "b", "--symbolic"]) == 2
    assert "for DH files" in capsys.readouterr().err
