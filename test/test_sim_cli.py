"""`robot-dynamics sim` refuses bad input with one line and exit code 2, before anything starts; --export-mjcf."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from robot_dynamics import cli

pytest.importorskip("mujoco")

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["/no/such/robot.urdf"], "no such file: /no/such/robot.urdf"),
        (["--kp", "-1", "--kd", "1"], "--kp values must be finite and ≥ 0"),
        (["--kp", "1", "2", "3", "--kd", "1"], "--kp needs 1 or 2 values, got 3"),
        (["--kp", "100"], "give both --kp and --kd"),
        (["--bandwidth", "0"], "the bandwidth must be a number > 0"),
        (["--bandwidth", "nan"], "the bandwidth must be a number > 0"),
        (["--cases", "pd,nope"], "unknown case 'nope'"),
        (["--mass-scale", "-1"], "the mass scale must be > 0"),
        (["--payload", "0"], "--payload must be a mass > 0 kg"),
        (["--trajectory", "/no/such/bag"], "no such bag: /no/such/bag"),
        (["--node-params", "/no/params.yaml"], "no such node parameter file"),
        (["--sim-model", "urdf"], "a DH file has no URDF"),
        (["--plot", "/no/folder/x.png"], "the folder /no/folder does not exist"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main(["sim", *args, "--no-files" if "--plot" not in args else "--csv=x.csv"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and err.startswith("robot-dynamics sim: error: ") and message in err


def test_a_model_file_that_does_not_load(tmp_path: Path) -> None:
    bad = tmp_path / "arm.yaml"
    bad.write_text("name: arm\nconvention: standard\njoints: []\n")
    done = subprocess.run(
        [sys.executable, "-m", "robot_dynamics", "sim", str(bad), "--no-files"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.count("\n") == 1 and done.stderr.startswith(f"robot-dynamics sim: error: {bad}")


def test_export_mjcf_writes_what_mujoco_loads(tmp_path: Path) -> None:
    import mujoco

    out = tmp_path / "arm.xml"
    assert cli.main(["sim", "--export-mjcf", str(out), "--no-files"]) == 0
    m = mujoco.MjModel.from_xml_path(str(out))
    assert (m.nv, m.opt.timestep) == (2, 1e-3) and [m.joint(i).name for i in range(m.njnt)] == ["joint1", "joint2"]
