"""Command-line outputs and values that cannot work are refused up front: one line, exit code 2, nothing written."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from bagutil import trajectory_states, write_bag

import robot_dynamics
from robot_dynamics.cli import main

TWO_LINK = robot_dynamics.default_model_path()


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (
            ["--plot", "{tmp}/missing/x.png"],
            "cannot write the plot .*missing/x.png: the folder .*missing does not exist",
        ),
        (["--plot", "{tmp}"], "it is a folder"),
    ],
)
def test_demo_refuses_a_plot_it_could_not_write_before_it_starts(tmp_path, capsys, arguments, message):
    arguments = [a.replace("{tmp}", str(tmp_path)) for a in arguments]
    assert main(["demo", "--offline", *arguments]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert re.search(message, err), err
    assert not (tmp_path / "missing").exists()


@pytest.mark.parametrize("option", ["--rate", "--duration"])
@pytest.mark.parametrize("value", ["0", "-1", "fast"])
def test_demo_refuses_rates_and_durations_that_are_not_positive(option, value, capsys):
    with pytest.raises(SystemExit) as info:
        main(["demo", "--offline", option, value])
    assert info.value.code == 2
    assert f"argument {option}" in capsys.readouterr().err


def test_process_refuses_a_plot_or_csv_folder_that_does_not_exist_and_leaves_no_bag(tmp_path, capsys):
    bag = write_bag(tmp_path / "in", trajectory_states(["joint1", "joint2"], 20), "mcap")
    for option in ("--plot", "--csv"):
        target = tmp_path / "nowhere" / "x.out"
        code = main(["process", str(bag), "--model", str(TWO_LINK), "-o", str(tmp_path / "out"), option, str(target)])
        assert code == 2
        assert "does not exist" in capsys.readouterr().err
        assert not (tmp_path / "out").exists() and not (tmp_path / "nowhere").exists()
        assert not list(Path(tmp_path).glob(".*incomplete"))


def test_the_demo_shows_the_rate_of_a_period_that_had_inputs_throughout():
    """The first and the last diagnostics period with inputs hold only part of a second of them (the stream starts
    and ends inside them): with three or more, the demo shows one from the middle."""
    from robot_dynamics.demo_live import Received

    r = Received()
    assert r.steady_diagnostics() is None
    r.diagnostics = "idle"
    assert r.steady_diagnostics() == "idle"
    for k, expected in enumerate(["p0", "p1", "p1", "p2", "p3"]):  # the only one, the last of two, then the middle
        r.busy_diagnostics.append(f"p{k}")
        assert r.steady_diagnostics() == expected
