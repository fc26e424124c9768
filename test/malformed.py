"""A corpus of malformed model and parameter files: DH (YAML), URDF and the node's params files.

Each case is the bytes of one file and what its one-line refusal must say: the field and the problem (the file's
name is checked by the tests for every case). Params cases may name a model file beside them (a companion:
`@DIR@` in their text is the folder they are written to). The cases are generated here rather than kept as files,
so each one reads as the one thing that is wrong with it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from string import Template

ROOT = Path(__file__).resolve().parent.parent
TWO_LINK = ROOT / "config" / "two_link_arm.yaml"


@dataclass(frozen=True)
class Case:
    id: str
    kind: str  # dh | urdf | params
    content: bytes
    needles: tuple[str, ...]  # each must appear in the one error line
    companions: dict[str, bytes] = field(default_factory=dict)  # file name → bytes, written beside the case
    blamed: str | None = None  # the file the line must name, when it is not the case's own (a params file's model)

    @property
    def filename(self) -> str:
        return f"{self.id}.urdf" if self.kind == "urdf" else f"{self.id}.yaml"

    def blamed_path(self, folder: Path) -> Path:
        """The file the refusal must name."""
        return folder / (self.blamed or self.filename)

    def write(self, folder: Path) -> Path:
        """The case and its companions written into `folder`; the case's path."""
        for name, data in self.companions.items():
            (folder / name).write_bytes(data.replace(b"@DIR@", str(folder).encode()))
        path = folder / self.filename
        path.write_bytes(self.content.replace(b"@DIR@", str(folder).encode()))
        return path


# ---------------------------------------------------------------------------------------------- DH files
DH = Template("""\
convention: $convention
parameters: $parameters
name: $name
gravity: $gravity
joints:
  - name: joint1
    type: $type
    a: $a
    alpha: $alpha
    d: $d
    theta: 0
    effort_limit: $effort
    link:
      mass: $mass
      com: $com
      $shape
  - name: joint2
    type: revolute
    a: 0.4
    link: {mass: 2.0, com: [-0.2, 0, 0], cylinder: {length: 0.4, radius: 0.03, axis: x}}
""")
DH_DEFAULTS = dict(
    name="arm",
    convention="standard",
    parameters="{L1: 0.5, m1: 3.0, g: 9.81}",
    gravity="[0, -g, 0]",
    type="revolute",
    a="L1",
    alpha="0",
    d="0",
    effort="50",
    mass="m1",
    com="[-L1/2, 0, 0]",
    shape="cylinder: {length: L1, radius: 0.03, axis: x}",
)


def dh(**fields: str) -> bytes:
    """The valid two-joint DH file with some fields replaced (their YAML text)."""
    return DH.substitute({**DH_DEFAULTS, **fields}).encode()


def nested(depth: int, opening: str, closing: str, inner: str = "0") -> str:
    return opening * depth + inner + closing * depth


# A billion laughs: lol9 stands for 9**9 strings, as shared objects (PyYAML builds aliases as references).
LAUGHS = (
    "{lol0: &l0 [lol, lol, lol, lol, lol, lol, lol, lol, lol], "
    + ", ".join(f"lol{k}: &l{k} [" + ", ".join([f"*l{k - 1}"] * 9) + "]" for k in range(1, 10))
    + "}"
)

J0 = "joints[0] (joint1)"
DH_CASES = [
    Case("dh_a_nan", "dh", dh(a=".nan"), (f"{J0}.a", "not a number (NaN)")),
    Case("dh_a_inf", "dh", dh(a=".inf"), (f"{J0}.a", "overflows")),
    Case("dh_a_minus_inf", "dh", dh(a="-.inf"), (f"{J0}.a", "overflows")),
    Case("dh_a_1e309", "dh", dh(a="1e309"), (f"{J0}.a", "overflows")),
    Case("dh_alpha_inf", "dh", dh(alpha=".inf"), (f"{J0}.alpha", "overflows")),
    Case("dh_d_expression_inf", "dh", dh(d="'1e308 * 10'"), (f"{J0}.d", "overflows")),
    Case("dh_a_inf_minus_inf", "dh", dh(a="'1e308*10 - 1e308*10'"), (f"{J0}.a", "overflows")),
    Case("dh_a_power_tower", "dh", dh(a="'10**10**10'"), (f"{J0}.a", "overflows")),
    Case("dh_g_power_tower", "dh", dh(parameters="{L1: 0.5, m1: 3.0, g: '9**9**9**9'}"), ("parameters.g", "overflows")),
    Case("dh_a_two_to_1024", "dh", dh(a="'2**1024'"), (f"{J0}.a", "overflows")),
    Case("dh_a_negative_power", "dh", dh(a="'0.1 ** -400'"), (f"{J0}.a", "overflows")),
    Case("dh_a_sqrt_negative", "dh", dh(a="'sqrt(-1)'"), (f"{J0}.a", "math domain error")),
    Case("dh_a_complex_root", "dh", dh(a="'(-8)**(1/3)'"), (f"{J0}.a", "complex value")),
    Case("dh_a_complex_literal", "dh", dh(a="'2j'"), (f"{J0}.a", "not plain arithmetic")),
    Case("dh_a_division_by_zero", "dh", dh(a="'1/0'"), (f"{J0}.a", "division by zero")),
    Case("dh_a_zero_to_negative", "dh", dh(a="'0 ** -1'"), (f"{J0}.a", "division by zero")),
    Case("dh_sin_of_huge", "dh", dh(theta="0", a="'sin(1e308 * 10)'"), (f"{J0}.a", "overflows")),
    Case("dh_two_arguments", "dh", dh(a="'sin(1, 2)'"), (f"{J0}.a", "not plain arithmetic")),
    Case("dh_unknown_function", "dh", dh(a="'exp(1)'"), (f"{J0}.a", "not plain arithmetic")),
    Case("dh_python_code", "dh", dh(a="\"__import__('os').system('true')\""), (f"{J0}.a", "not plain arithmetic")),
    Case("dh_lambda", "dh", dh(a="'(lambda: 1)()'"), (f"{J0}.a", "not plain arithmetic")),
    Case("dh_huge_literal_in_expression", "dh", dh(a="'1" + "0" * 5000 + "'"), (f"{J0}.a", "5001 characters")),
    Case("dh_huge_yaml_integer", "dh", dh(a="1" + "0" * 5000), ("not usable YAML", "4300 digits")),
    Case("dh_400_digit_integer", "dh", dh(a="1" + "0" * 400), (f"{J0}.a", "too large for a floating-point")),
    Case("dh_long_expression", "dh", dh(a="'" + "1+" * 1500 + "1'"), (f"{J0}.a", "characters (at most")),
    Case("dh_deep_parentheses", "dh", dh(a="'" + nested(400, "(", ")", "1") + "'"), (f"{J0}.a", "cannot read")),
    Case("dh_empty_expression", "dh", dh(a="'  '"), (f"{J0}.a", "cannot read")),
    Case("dh_a_list", "dh", dh(a="[1, 2]"), (f"{J0}.a", "expected a number or an expression, got list")),
    Case("dh_a_mapping", "dh", dh(a="{x: 1}"), (f"{J0}.a", "got dict")),
    Case("dh_a_bool", "dh", dh(a="true"), (f"{J0}.a", "got True")),
    Case("dh_a_date", "dh", dh(a="2001-01-01"), (f"{J0}.a", "got date")),
    Case("dh_a_binary", "dh", dh(a="!!binary aGVsbG8="), (f"{J0}.a", "got bytes")),
    Case(
        "dh_python_tag",
        "dh",
        dh(a="!!python/object/apply:os.system ['true']"),
        ("not valid YAML", "could not determine a constructor"),
    ),
    Case("dh_mass_nan", "dh", dh(mass=".nan"), (f"{J0}.link.mass", "not a number (NaN)")),
    Case("dh_mass_negative", "dh", dh(mass="-1"), ("negative mass -1",)),
    Case("dh_com_inf", "dh", dh(com="[.inf, 0, 0]"), (f"{J0}.link.com", "overflows")),
    Case("dh_com_four_values", "dh", dh(com="[0, 0, 0, 0]"), (f"{J0}.link.com", "a list of three values")),
    Case("dh_inertia_inf", "dh", dh(shape="inertia: [.inf, 0, 0, 1, 0, 1]"), (f"{J0}.link.inertia", "overflows")),
    Case(
        "dh_cylinder_overflows",
        "dh",
        dh(shape="cylinder: {length: 1e200, radius: 1e200, axis: x}"),
        (f"{J0}.link.cylinder", "overflows"),
    ),
    Case(
        "dh_tau_overflows",
        "dh",
        dh(mass="1e300", com="[1e300, 0, 0]", shape="point: {}"),
        ("τ is not finite", "joint1"),
    ),
    Case("dh_effort_limit_inf", "dh", dh(effort=".inf"), (f"{J0}.effort_limit", "overflows")),
    Case("dh_effort_limit_nan", "dh", dh(effort=".nan"), (f"{J0}.effort_limit", "not a number")),
    Case("dh_effort_limit_negative", "dh", dh(effort="-5"), (f"{J0}.effort_limit", "must be > 0")),
    Case("dh_gravity_nan", "dh", dh(gravity="[0, .nan, 0]"), ("gravity", "not a number (NaN)")),
    Case("dh_gravity_two_values", "dh", dh(gravity="[0, 0]"), ("gravity", "a list of three values")),
    Case("dh_gravity_laughs", "dh", dh(parameters=LAUGHS, gravity="*l9"), ("gravity", "a list of three values")),
    Case("dh_name_laughs", "dh", dh(parameters=LAUGHS, name="*l9"), ("name must be a name (text), got list",)),
    Case("dh_parameter_laughs", "dh", dh(parameters=LAUGHS), ("parameters.lol0", "expected a number")),
    Case(
        "dh_joint_name_laughs",
        "dh",
        dh().replace(b"  - name: joint1", b"  - name: &x [[[[1]]]]", 1),
        ("joints[0].name", "must be a name (text), got list"),
    ),
    Case("dh_self_containing_list", "dh", dh(gravity="&g [*g, 0, 0]"), ("gravity", "expected a number")),
    Case("dh_nested_lists", "dh", dh(a=nested(20_000, "[", "]")), ("nested too deeply",)),
    Case("dh_nested_mappings", "dh", dh(a=nested(20_000, "{a: ", "}")), ("nested too deeply",)),
    Case("dh_not_utf8", "dh", dh(name="'arm \xe9'").replace("é".encode(), b"\xe9"), ("not UTF-8", "0xe9", "line 3")),
    Case("dh_random_bytes", "dh", bytes(range(256)) * 4, ("not UTF-8",)),
    Case("dh_nul_byte", "dh", dh(name="'arm\x00'"), ("not valid YAML", "#x0000")),
    Case("dh_syntax_error", "dh", b"gravity: [0, 0\njoints: [\n", ("not valid YAML", "line")),
    Case("dh_tab_indentation", "dh", b"gravity: [0, 0, -9.81]\njoints:\n\t- {type: revolute}\n", ("not valid YAML",)),
    Case("dh_empty", "dh", b"", ("the file must be a mapping", "NoneType")),
    Case("dh_only_comment", "dh", b"# nothing here\n", ("the file must be a mapping",)),
    Case("dh_top_list", "dh", b"- 1\n- 2\n", ("the file must be a mapping", "list")),
    Case("dh_top_string", "dh", b"just words\n", ("the file must be a mapping", "str")),
    Case("dh_joints_empty", "dh", b"gravity: [0, 0, -9.81]\njoints: []\n", ("joints must be a non-empty list",)),
    Case("dh_joints_missing", "dh", b"gravity: [0, 0, -9.81]\n", ("missing field 'joints'",)),
    Case("dh_gravity_missing", "dh", b"joints: [{type: revolute, link: {mass: 1}}]\n", ("missing field 'gravity'",)),
    Case("dh_type_spherical", "dh", dh(type="spherical"), (f"{J0}.type", "'spherical'")),
    Case("dh_convention", "dh", dh(convention="craig"), ("convention must be", "'craig'")),
    Case(
        "dh_unknown_field",
        "dh",
        dh().replace(b"    theta: 0\n", b"    theta: 0\n    lenght: 1\n", 1),
        ("joints[0]: unknown field 'lenght'",),
    ),
    Case("dh_parameter_name", "dh", dh(parameters="{1abc: 1}"), ("parameters", "'1abc' is not a valid name")),
    Case(
        "dh_parameter_unknown_name",
        "dh",
        dh(parameters="{L1: L0, m1: 3.0, g: 9.81}"),
        ("parameters.L1", "unknown name 'L0'"),
    ),
    Case(
        "dh_parameter_nan",
        "dh",
        dh(parameters="{L1: 0.5, m1: 3.0, g: 9.81, unused: .nan}"),
        ("parameters.unused", "not a number (NaN)"),
    ),
    Case(
        "dh_duplicate_joint",
        "dh",
        dh().replace(b"  - name: joint2", b"  - name: joint1", 1),
        ("joints[1]", "duplicate joint names", "'joint1'"),
    ),
    Case(
        "dh_cylinder_axis",
        "dh",
        dh(shape="cylinder: {length: 1, radius: 0.1, axis: w}"),
        (f"{J0}.link.cylinder.axis", "'w'"),
    ),
    Case(
        "dh_long_name_unknown_field",
        "dh",
        dh().replace(b"    theta: 0\n", b"    theta: 0\n    ? " + b"x" * 70_000 + b"\n    : 1\n", 1),
        ("joints[0]: unknown field", "..."),
    ),
]


# ---------------------------------------------------------------------------------------------- URDF files
def link(
    name: str,
    mass: str = "1.0",
    inertia: str = 'ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"',
    origin: str = "0 0 0",
) -> str:
    return (
        f'<link name="{name}"><inertial><origin xyz="{origin}"/><mass value="{mass}"/>'
        f"<inertia {inertia}/></inertial></link>"
    )


def joint(
    name: str,
    parent: str,
    child: str,
    kind: str = "revolute",
    xyz: str = "0 0 0.3",
    axis: str = "0 0 1",
    effort: str = "10",
) -> str:
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/><limit effort="{effort}"/></joint>'
    )


def urdf(
    *, l1: dict[str, str] | None = None, j1: dict[str, str] | None = None, extra: str = "", prolog: str = ""
) -> bytes:
    """A valid base → l1 → l2 chain, with the first link's and joint's attributes replaced."""
    body = link("base") + link("l1", **(l1 or {})) + link("l2") + joint("j1", "base", "l1", **(j1 or {}))
    body += joint("j2", "l1", "l2", axis="0 1 0") + extra
    return f'{prolog}<robot name="arm">{body}</robot>'.encode()


ENTITIES = (
    '<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY a "aaaaaaaaaa">'
    + "".join(f'<!ENTITY {c} "' + f"&{p};" * 10 + '">' for c, p in zip("bcdefghij", "abcdefghi"))
    + "]>"
)

URDF_CASES = [
    Case("urdf_mass_nan", "urdf", urdf(l1={"mass": "nan"}), ("link 'l1'", "'nan' is not a finite number")),
    Case("urdf_mass_inf", "urdf", urdf(l1={"mass": "inf"}), ("link 'l1'", "'inf' is not a finite number")),
    Case("urdf_origin_1e309", "urdf", urdf(j1={"xyz": "1e309 0 0"}), ("joint 'j1'", "'1e309' is not a finite")),
    Case("urdf_axis_nan", "urdf", urdf(j1={"axis": "nan 0 1"}), ("joint 'j1'", "'nan' is not a finite number")),
    Case(
        "urdf_inertia_1e400",
        "urdf",
        urdf(l1={"inertia": 'ixx="1e400" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"'}),
        ("link 'l1'", "'1e400' is not a finite number"),
    ),
    Case("urdf_tau_overflows", "urdf", urdf(l1={"mass": "1e300", "origin": "1e300 0 0"}), ("τ is not finite",)),
    Case("urdf_effort_inf", "urdf", urdf(j1={"effort": "inf"}), ("joint 'j1'", "'inf' is not a finite number")),
    Case("urdf_effort_negative", "urdf", urdf(j1={"effort": "-1"}), ("joint 'j1'", "must be ≥ 0")),
    Case("urdf_effort_word", "urdf", urdf(j1={"effort": "lots"}), ("joint 'j1'", "'lots' is not a number")),
    Case("urdf_zero_axis", "urdf", urdf(j1={"axis": "0 0 0"}), ("joint 'j1'", "zero length")),
    Case("urdf_two_values", "urdf", urdf(j1={"xyz": "1 2"}), ("joint 'j1'", "must be 3 numbers, got 2")),
    Case("urdf_negative_mass", "urdf", urdf(l1={"mass": "-2"}), ("link 'l1'", "negative mass")),
    Case("urdf_floating", "urdf", urdf(j1={"kind": "floating"}), ("joint 'j1'", "floating")),
    Case("urdf_unknown_type", "urdf", urdf(j1={"kind": "telescopic"}), ("joint 'j1'", "unknown joint type")),
    Case("urdf_cycle", "urdf", urdf(extra=joint("j3", "l2", "base")), ("the joints form a cycle through link(s)",)),
    Case("urdf_unknown_link", "urdf", urdf(extra=joint("j3", "l2", "l9")), ("joint 'j3'", "'l9' is not defined")),
    Case("urdf_link_twice", "urdf", urdf(extra=link("l2")), ("link 'l2' is defined twice",)),
    Case("urdf_no_links", "urdf", b'<robot name="empty"/>', ("no <link> elements",)),
    Case("urdf_html", "urdf", b"<html><body>robot</body></html>", ("not a URDF", "<html>")),
    Case("urdf_truncated", "urdf", urdf()[:150], ("not a URDF", "does not parse")),
    Case("urdf_not_utf8", "urdf", urdf().replace(b'name="arm"', b'name="arm\xe9"'), ("not a URDF", "does not parse")),
    Case("urdf_random_bytes", "urdf", bytes(range(256)) * 4, ("not a URDF", "does not parse")),
    Case("urdf_empty", "urdf", b"", ("not a URDF", "does not parse")),
    Case(
        "urdf_billion_laughs",
        "urdf",
        urdf(prolog=ENTITIES).replace(b'name="arm"', b'name="&j;"'),
        ("not a URDF", "does not parse"),
    ),
    Case(
        "urdf_external_entity",
        "urdf",
        urdf(prolog='<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY x SYSTEM "file:///etc/passwd">]>').replace(
            b'name="arm"', b'name="&x;"'
        ),
        ("not a URDF", "does not parse"),
    ),
    Case("urdf_deep_nesting_unclosed", "urdf", urdf(extra="<a>" * 20_000), ("not a URDF", "does not parse")),
    Case("urdf_long_unknown_link", "urdf", urdf(extra=joint("j3", "l2", "q" * 70_000)), ("joint 'j3'", "…")),
]


# ---------------------------------------------------------------------------------------------- params files
def params(body: str, model: str | None = None) -> bytes:
    """A params file for the node: `body` (lines of ros__parameters) after model_file (default: the two-link arm)."""
    model_line = f"    model_file: {model or TWO_LINK}\n"
    return ("/**:\n  ros__parameters:\n" + model_line + "".join(f"    {line}\n" for line in body.splitlines())).encode()


COMPANION = {"companion.yaml": dh(a="'sqrt(-1)'")}
PARAMS_CASES = [
    Case("params_syntax_error", "params", b"/**:\n  ros__parameters: [\n", ("cannot read the parameters file",)),
    Case(
        "params_not_utf8",
        "params",
        params("tip_link: 'caf\xe9'").replace("é".encode(), b"\xe9"),
        ("cannot read the parameters file", "not UTF-8"),
    ),
    Case("params_nested_deep", "params", params("gravity: " + nested(20_000, "[", "]")), ("nested too deeply",)),
    Case(
        "params_nested_keys", "params", params("a: " + nested(100, "{b: ", "}")), ("nested more than 64 levels deep",)
    ),
    Case(
        "params_no_section",
        "params",
        b"somebody_else:\n  ros__parameters:\n    a: 1\n",
        ("has no parameters for node",),
    ),
    Case("params_top_list", "params", b"- 1\n- 2\n", ("is not a ROS 2 parameters file",)),
    Case("params_empty", "params", b"", ("is not a ROS 2 parameters file",)),
    Case("params_gravity_nan", "params", params("gravity: [0.0, .nan, 0.0]"), ("parameter gravity", "must be finite")),
    Case("params_gravity_1e309", "params", params("gravity: [0.0, 1.0e+309, 0.0]"), ("parameter gravity", "finite")),
    Case("params_mass_inf", "params", params("payload:\n  mass: .inf"), ("parameter payload.mass", "finite")),
    Case(
        "params_smoothing_nan",
        "params",
        params("friction:\n  smoothing: .nan"),
        ("parameter friction.smoothing", "finite"),
    ),
    Case(
        "params_force_two",
        "params",
        params("wrench:\n  force: [1.0, 2.0]"),
        ("parameter wrench.force", "3 numbers, got 2"),
    ),
    Case(
        "params_source_choice",
        "params",
        params("acceleration_source: sometimes"),
        ("parameter acceleration_source", "must be one of"),
    ),
    Case(
        "params_period_negative",
        "params",
        params("diagnostics_period: -1.0"),
        ("parameter diagnostics_period", "within"),
    ),
    Case(
        "params_integer_for_double", "params", params("max_input_age: 1"), ("parameter max_input_age", "strictly typed")
    ),
    Case("params_decimation_zero", "params", params("terms_decimation: 0"), ("parameter terms_decimation", "within")),
    Case("params_executor_number", "params", params("executor: 5"), ("parameter executor", "must be a string")),
    Case(
        "params_nested_list",
        "params",
        params("gravity: [[0.0], [0.0], [-9.81]]"),
        ("parameter gravity", "numbers, strings or booleans only"),
    ),
    Case(
        "params_qos_depth_word",
        "params",
        params("qos_overrides:\n  /joint_states:\n    subscription:\n      depth: abc"),
        ("parameter qos_overrides./joint_states.subscription.depth", "integer ≥ 0"),
    ),
    Case(
        "params_qos_reliability",
        "params",
        params("qos_overrides:\n  /effort_commands:\n    publisher:\n      reliability: mostly"),
        ("parameter qos_overrides./effort_commands.publisher.reliability", "must be one of"),
    ),
    Case("params_huge_integer", "params", params("terms_decimation: 1" + "0" * 5000), ("not usable YAML", "digits")),
    Case(
        "params_laughs",
        "params",
        (
            "/**:\n  ros__parameters:\n    model_file: "
            + str(TWO_LINK)
            + "\n"
            + "".join(
                f"    k{k}: &k{k} {{" + ", ".join(f"a{i}: *k{k - 1}" if k else f"a{i}: 1" for i in range(9)) + "}\n"
                for k in range(10)
            )
        ).encode(),
        ("more than 100000 parameters",),
    ),
    Case(
        "params_model_missing",
        "params",
        params("", model="@DIR@/nowhere.yaml"),
        ("model_file", "no such file"),
        blamed="nowhere.yaml",
    ),
    Case(
        "params_companion_sqrt",
        "params",
        params("", model="@DIR@/companion.yaml"),
        ("model_file", "joints[0] (joint1).a", "math domain error"),
        COMPANION,
        "companion.yaml",
    ),
    Case(
        "params_companion_not_urdf",
        "params",
        params("", model="@DIR@/companion.urdf"),
        ("model_file", "not a URDF"),
        {"companion.urdf": b"\xff\xfe garbage"},
        "companion.urdf",
    ),
    Case(
        "params_companion_tau",
        "params",
        params("", model="@DIR@/huge.yaml"),
        ("model_file", "τ is not finite"),
        {"huge.yaml": dh(mass="1e300", com="[1e300, 0, 0]", shape="point: {}")},
        "huge.yaml",
    ),
]

CASES = DH_CASES + URDF_CASES + PARAMS_CASES
MODEL_CASES = DH_CASES + URDF_CASES
