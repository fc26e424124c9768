"""Corrupt bags (test/corrupt_bags.py): each refused by every tool that reads bags with one line in the user's terms.

`robot-dynamics process`, `replay` and `sim --trajectory` on every case: exit code 2, one line on stderr that names
the bag and says what the case says is wrong with it, none of the libraries' own wording (rosbags', Python's), no
traceback, and nothing left behind (neither the output nor its staged copy). Each run is a child of
test/refusal_server.py, killed if still running after 10 s (a hang fails the test; nothing is timed).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from bagutil import TWO_LINK
from corrupt_bags import CASES, make
from refusal_server import DEADLINE, Server

# What rosbags, sqlite, struct and Python say that a user should never have to read.
LIBRARY_WORDS = (
    "NoneType",
    "not subscriptable",
    "object is not",
    "unpack requires",
    "buffer of",
    "KeyError",
    "codec can't decode",
    "ssize_t",
    "ord() expected",
    "please report issue",
    "maximum recursion",
    "invalid literal",
    "Invalid bag metadata",
    "Traceback",
    "Errno",
)


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Path]]:
    folder = tmp_path_factory.mktemp("corrupt_bags")
    return folder, {name: make(name, folder) for name in CASES}


@pytest.fixture(scope="module")
def server(bags) -> Iterator[Server]:
    s = Server(None, bags[0])
    yield s
    s.close()


def assert_refused_in_user_terms(answer: dict, bag: Path, needle: str, prefix: str) -> str:
    stderr = answer["stderr"]
    assert answer["code"] is not None, f"{bag.name}: still running after {DEADLINE:g} s (a hang)"
    assert answer["code"] == 2, f"{bag.name}: exit code {answer['code']}\n{stderr[-3000:]}"
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, f"{bag.name}: {len(lines)} lines on stderr\n{stderr[-3000:]}"
    line = lines[0]
    assert line.startswith(prefix) and str(bag) in line, line
    assert needle in line, f"{needle!r} is not in {line}"
    jargon = [w for w in LIBRARY_WORDS if w in line]
    assert not jargon, f"library wording {jargon} in: {line}"
    return line


@pytest.mark.parametrize("name", CASES)
def test_process_refuses_a_corrupt_bag_in_one_line_and_leaves_nothing(server, bags, name):
    folder, paths = bags
    out = folder / f"out_{name}"
    argv = ["process", str(paths[name]), "--model", str(TWO_LINK), "-o", str(out), "--csv", str(folder / "x.csv")]
    answer = server.ask(tool="cli", argv=argv)
    assert_refused_in_user_terms(answer, paths[name], CASES[name][2], "robot-dynamics process: error: ")
    assert not out.exists() and not list(folder.glob(f".{out.name}*")) and not (folder / "x.csv").exists()


@pytest.mark.parametrize("name", CASES)
def test_replay_refuses_a_corrupt_bag_in_one_line(server, bags, name):
    _, paths = bags
    answer = server.ask(tool="cli", argv=["replay", str(paths[name]), "--rate", "1000"])  # damage part-way: soon
    assert_refused_in_user_terms(answer, paths[name], CASES[name][2], "robot-dynamics replay: error: ")


def test_sim_refuses_a_corrupt_trajectory_bag_in_one_line(server, bags):
    pytest.importorskip("mujoco")  # pinned in requirements.txt; the sim is an optional extra of the package
    folder, paths = bags
    for bag in paths.values():
        argv = ["sim", "--trajectory", str(bag), "--no-files", "--export-mjcf", str(folder / "m.xml")]
        answer = server.ask(tool="cli", argv=argv)
        assert_refused_in_user_terms(answer, bag, "", "robot-dynamics sim: error: ")  # its own reader: own words
