"""Malformed model and parameter files (the corpus of test/malformed.py): each refused with one line, exit code 2.

For every file, and every entry point that reads it — the library (`robot_dynamics.load_model`; for a params file
the node setup `process` does), the node (`inverse_dynamics_node --ros-args -p model_file:=FILE`) and the
`robot-dynamics` tools (`process --model/--params`, `derive`, `demo --offline --model`, `sim ... --export-mjcf`):
exit code 2, exactly one line on stderr, that line names the file and says what the case says (the field and the
problem), and no traceback. Each run is a child process forked by test/refusal_server.py (the package imported
once) and killed if it is still running after 10 s: a hang fails the test, nothing is timed. A sample of the files
also goes through the real executables as subprocesses, to show that the forked entry points are what a user runs.

The node's own reading of a params file is rcl's (the C parser, before any Python code runs), so params files are
checked here through `process`, which reads them as the node's parameters with the package's own reader.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from conftest_ros import RosEnv, ros_env  # noqa: F401 (fixture)
from malformed import CASES, J0, MODEL_CASES, Case, dh
from refusal_server import DEADLINE, Server

from robot_dynamics.ros.processes import node_executable


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Every case written into one folder (params cases with the model files they name)."""
    path = tmp_path_factory.mktemp("malformed")
    for case in CASES:
        case.write(path)
    return path


@pytest.fixture(scope="module")
def server(ros_env: RosEnv, folder: Path) -> Iterator[Server]:
    s = Server(ros_env.env, folder)
    yield s
    s.close()


def assert_refused(case: Case, folder: Path, code: int | None, stderr: str, prefix: str = "") -> None:
    """Exit code 2 and exactly one line on stderr: the prefix, the file's name, the case's field and problem."""
    assert code is not None, f"{case.id}: still running after {DEADLINE:g} s (a hang)"
    lines = stderr.strip().splitlines()
    assert "Traceback" not in stderr, f"{case.id}: a traceback\n{stderr[-3000:]}"
    assert code == 2, f"{case.id}: exit code {code}\n{stderr[-3000:]}"
    assert len(lines) == 1, f"{case.id}: {len(lines)} lines on stderr\n{stderr[-3000:]}"
    line = lines[0]
    assert line.startswith(prefix), line
    assert str(case.blamed_path(folder)) in line, f"{case.id}: the file is not named: {line}"
    for needle in case.needles:
        assert needle in line, f"{case.id}: {needle!r} is not in {line}"


def model_argument(case: Case, folder: Path, model_flag: str, params_flag: str) -> list[str]:
    path = str(folder / case.filename)
    return [params_flag, path] if case.kind == "params" else [model_flag, path]


def ids(cases: list[Case]) -> list[str]:
    return [c.id for c in cases]


def test_the_corpus_has_at_least_50_files_of_each_kind_together():
    assert len(CASES) >= 50 and len({c.id for c in CASES}) == len(CASES)
    assert {c.kind for c in CASES} == {"dh", "urdf", "params"}


# ---------------------------------------------------------------------------------------------- every file
@pytest.mark.parametrize("case", CASES, ids=ids(CASES))
def test_the_library_refuses_the_file_with_one_line(server, folder, case):
    tool = "params" if case.kind == "params" else "library"
    answer = server.ask(tool=tool, path=str(folder / case.filename))
    assert_refused(case, folder, answer["code"], answer["stderr"])


@pytest.mark.parametrize("case", MODEL_CASES, ids=ids(MODEL_CASES))
def test_the_node_refuses_the_model_file_with_one_line(server, folder, case):
    answer = server.ask(tool="node", argv=["--ros-args", "-p", f"model_file:={folder / case.filename}"])
    assert_refused(case, folder, answer["code"], answer["stderr"], "inverse_dynamics_node: error: ")


@pytest.mark.parametrize("case", CASES, ids=ids(CASES))
def test_robot_dynamics_process_refuses_the_file_with_one_line(server, folder, case):
    argv = ["process", str(folder / "no_bag"), *model_argument(case, folder, "--model", "--params")]
    answer = server.ask(tool="cli", argv=[*argv, "-o", str(folder / "out")])
    assert_refused(case, folder, answer["code"], answer["stderr"], "robot-dynamics process: error: ")
    assert not (folder / "out").exists()


TOOLS = {
    "derive": lambda path, folder: ["derive", path],
    "demo": lambda path, folder: ["demo", "--offline", "--model", path, "--plot", str(folder / "demo.png")],
    "sim": lambda path, folder: ["sim", path, "--export-mjcf", str(folder / "sim.xml"), "--no-files"],
}


@pytest.mark.parametrize("tool", TOOLS)
def test_derive_demo_and_sim_refuse_every_model_file_with_one_line(server, folder, tool):
    if tool == "sim":
        pytest.importorskip("mujoco")  # pinned in requirements.txt; the sim is an optional extra of the package
    for case in MODEL_CASES:
        answer = server.ask(tool="cli", argv=TOOLS[tool](str(folder / case.filename), folder))
        assert_refused(case, folder, answer["code"], answer["stderr"], f"robot-dynamics {tool}: error: ")


def test_derive_symbolic_refuses_a_power_it_would_expand_without_end(server, folder):
    """Fine as floats ((0.5 - 0.5 + 1)**1e10 = 1), but with L1 a symbol sympy would expand it for ever."""
    case = Case("dh_symbolic_power", "dh", dh(a="'(L1 - 0.5 + 1)**10**10'"), (f"{J0}.a", "exponent beyond"))
    path = case.write(folder)
    assert server.ask(tool="library", path=str(path))["code"] == 0  # the numeric model loads
    answer = server.ask(tool="cli", argv=["derive", "--symbolic", str(path)])
    assert_refused(case, folder, answer["code"], answer["stderr"], "robot-dynamics derive: error: ")


# ---------------------------------------------------------------------------------------------- the real executables
SAMPLE = ["dh_a_nan", "dh_g_power_tower", "dh_a_sqrt_negative", "dh_nested_lists", "dh_not_utf8", "urdf_tau_overflows"]
PARAMS_SAMPLE = ["params_gravity_nan", "params_laughs", "params_companion_sqrt"]
BY_ID = {c.id: c for c in CASES}


def run(command: list[str], env: dict[str, str], cwd: Path) -> tuple[int | None, str]:
    try:
        result = subprocess.run(command, env=env, cwd=cwd, capture_output=True, text=True, timeout=DEADLINE)
    except subprocess.TimeoutExpired:
        return None, ""
    return result.returncode, result.stderr


@pytest.fixture(scope="module")
def executables(ros_env, folder) -> dict[tuple[str, str], tuple[int | None, str]]:
    """(program, case id) → (exit code, stderr) of the node and `robot-dynamics process` as subprocesses."""
    jobs = {}
    for case_id in SAMPLE:
        path = str(folder / BY_ID[case_id].filename)
        jobs[("node", case_id)] = [*node_executable(), "--ros-args", "-p", f"model_file:={path}"]
    for case_id in SAMPLE + PARAMS_SAMPLE:
        argv = model_argument(BY_ID[case_id], folder, "--model", "--params")
        out = str(folder / f"out_{case_id}")
        jobs[("process", case_id)] = [sys.executable, "-m", "robot_dynamics", "process", "no_bag", *argv, "-o", out]
    with ThreadPoolExecutor(max_workers=2) as pool:  # two cores: the start-up of each is mostly CPU
        futures = {key: pool.submit(run, command, ros_env.env, folder) for key, command in jobs.items()}
        return {key: future.result() for key, future in futures.items()}


@pytest.mark.parametrize("case_id", SAMPLE)
def test_the_node_executable_refuses_a_sample_of_the_files(executables, folder, case_id):
    code, stderr = executables[("node", case_id)]
    assert_refused(BY_ID[case_id], folder, code, stderr, "inverse_dynamics_node: error: ")


@pytest.mark.parametrize("case_id", SAMPLE + PARAMS_SAMPLE)
def test_the_process_command_refuses_a_sample_of_the_files(executables, folder, case_id):
    code, stderr = executables[("process", case_id)]
    assert_refused(BY_ID[case_id], folder, code, stderr, "robot-dynamics process: error: ")


def test_a_problem_is_quoted_as_one_line_named_and_cut():
    """text.one_line: what every refusal above quotes from a parser or a library."""
    from robot_dynamics.text import one_line

    assert one_line(ValueError("bad\n   value\tat 3")) == "bad value at 3"
    assert one_line(KeyError()) == "KeyError"  # an exception without text is named by its type
    assert one_line("x" * 20, limit=8) == "xxxxxxx…"
    assert one_line("compiling\n  step 2\nerror: no cc\n\n", last=True) == "error: no cc"
