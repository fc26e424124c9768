"""The package as ROS and pip see it: a colcon build's install tree, package.xml, and a ROS-free core."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SKIP = {".venv", ".git", "build", "install", "log", "__pycache__", ".pytest_cache", ".hypothesis"}


def copy_sources(destination: Path) -> None:
    """The checkout without virtualenvs, build trees and caches (colcon writes an egg-info into the source)."""
    shutil.copytree(
        ROOT,
        destination,
        symlinks=True,
        ignore=lambda _dir, names: [n for n in names if n in SKIP or n.endswith(".egg-info")],
    )


WORKSPACE = ["--base-paths", "src", "--build-base", "build", "--install-base", "install"]
# What `colcon test` runs here: a quick subset (the CDR codec and the ROS-free conventions, a few seconds), so that
# this test checks the mechanism — colcon finds pytest, runs the package's tests against its install, reports
# them — without running the whole suite a second time.
COLCON_TEST_SUBSET = "test_cdr or test_conventions"


def colcon(work: Path, *args: str) -> subprocess.CompletedProcess[str]:
    exe = shutil.which("colcon", path=str(Path(sys.executable).parent)) or shutil.which("colcon") or "colcon"
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    return subprocess.run(
        [exe, "--log-base", "log", *args], cwd=work, env=env, capture_output=True, text=True, timeout=600
    )


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory) -> Path:
    work = tmp_path_factory.mktemp("colcon")
    copy_sources(work / "src" / "robot_dynamics")
    result = colcon(work, "build", *WORKSPACE)
    assert result.returncode == 0, result.stdout + result.stderr
    return work / "install" / "robot_dynamics"


def test_colcon_test_runs_the_packages_tests_against_its_install(colcon_install):
    import xml.etree.ElementTree as ET

    work = colcon_install.parent.parent
    result = colcon(
        work, "test", *WORKSPACE, "--packages-select", "robot_dynamics", "--pytest-args", "-k", COLCON_TEST_SUBSET
    )
    assert result.returncode == 0, result.stdout + result.stderr
    suites = ET.parse(work / "build" / "robot_dynamics" / "pytest.xml").getroot()
    suite = suites if suites.tag == "testsuite" else suites.find("testsuite")
    counts = {k: int(suite.get(k, 0)) for k in ("tests", "failures", "errors", "skipped")}
    assert counts["tests"] >= 30 and counts["failures"] == counts["errors"] == counts["skipped"] == 0, counts
    names = {case.get("classname", "") for case in suite.iter("testcase")}
    assert any("test_cdr" in n for n in names) and any("test_conventions" in n for n in names), names
    summary = colcon(work, "test-result", "--test-result-base", "build")
    assert summary.returncode == 0 and f"{counts['tests']} tests, 0 errors, 0 failures" in summary.stdout, (
        summary.stdout
    )


def test_colcon_build_installs_share_config_and_the_ament_index_marker(colcon_install):
    share = colcon_install / "share" / "robot_dynamics"
    assert (share / "package.xml").is_file()
    assert (share / "config" / "two_link_arm.yaml").is_file()
    assert (share / "launch" / "inverse_dynamics.launch.py").is_file()
    assert (colcon_install / "share" / "ament_index" / "resource_index" / "packages" / "robot_dynamics").is_file()


def test_colcon_build_puts_executables_where_ros2_run_looks(colcon_install):
    for name in ("inverse_dynamics_node", "robot-dynamics"):
        executable = colcon_install / "lib" / "robot_dynamics" / name
        assert executable.is_file() and os.access(executable, os.X_OK), name


def test_colcon_build_compiles_the_kernels_into_numbas_cache(colcon_install):
    """The install step warms numba's disk cache (robot_dynamics.warm): the node's first start loads, not compiles."""
    site = next((colcon_install / "lib").glob("python3*/site-packages"))
    kernels = site / "robot_dynamics" / "dynamics" / "kernels" / "__pycache__"
    cached = {p.name.split(".")[0] for p in kernels.glob("*.nbi")}
    assert {"terms", "configuration", "trees"} <= cached, sorted(cached)
    assert (kernels / "sources.sha256").is_file(), "the cache guard left no stamp"
    rowwise = list((site / "robot_dynamics" / "__pycache__").glob("rowwise.*.nbi"))
    assert rowwise, "the CDR decoder's and the screens' loops were not cached"


def test_colcon_build_compiles_the_nodes_kernels_ahead(colcon_install):
    """The install step also builds the extension module with which the node does not import numba."""
    site = next((colcon_install / "lib").glob("python3*/site-packages"))
    code = "from robot_dynamics.dynamics.kernels import ahead; print(ahead.load() is not None)"
    result = subprocess.run(
        [sys.executable, "-c", code], env={**os.environ, "PYTHONPATH": str(site)}, cwd=site, capture_output=True,
        text=True, timeout=120,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "True", "no up-to-date _ahead module in the install"


def test_the_installed_package_finds_its_default_model(colcon_install):
    site = next((colcon_install / "lib").glob("python3*/site-packages"))
    code = "import robot_dynamics as r; m = r.load_model(r.default_model_path()); print(m.dof, m.joint_names)"
    result = subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, "PYTHONPATH": str(site)},
        cwd=site,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "2 ['joint1', 'joint2']"


def test_package_xml_is_format_3_and_declares_its_dependencies():
    from catkin_pkg.package import parse_package

    package = parse_package(str(ROOT / "package.xml"))
    assert package.package_format == 3 and package.name == "robot_dynamics"
    assert package.get_build_type() == "ament_python"
    run = {d.name for d in package.exec_depends}
    assert {
        "rclpy",
        "sensor_msgs",
        "std_msgs",
        "trajectory_msgs",
        "diagnostic_msgs",
        "python3-numpy",
        "python3-yaml",
    } <= run
    assert {"python3-pytest"} <= {d.name for d in package.test_depends}


def test_one_version_and_the_rosbags_the_fast_writer_needs_declared_for_pip_and_colcon_alike():
    import re

    from catkin_pkg.package import parse_package

    import robot_dynamics
    from robot_dynamics.bags.bagfile import BULK_TESTED_ROSBAGS

    package = parse_package(str(ROOT / "package.xml"))
    assert package.version == robot_dynamics.__version__
    (rosbags,) = [d for d in package.exec_depends if d.name == "python3-rosbags-pip"]
    setup_text = (ROOT / "setup.py").read_text()
    pinned = re.search(r'ROSBAGS = "rosbags==([^"]+)"', setup_text).group(1)
    assert rosbags.version_eq == pinned == BULK_TESTED_ROSBAGS[-1]
    requirements = (ROOT / "requirements.txt").read_text()
    assert f"rosbags=={pinned}" in requirements.split()


def test_the_core_imports_no_ros_module():
    code = (
        "import sys, numpy as np, robot_dynamics as r\n"
        "m = r.load_model(r.default_model_path())\n"
        "m.inverse_dynamics(np.zeros(2), np.zeros(2), np.zeros(2)); m.coefficients(np.zeros(2))\n"
        "import robot_dynamics.dynamics.explicit, robot_dynamics.dynamics.fast, robot_dynamics.sources.urdf\n"
        "bad = sorted(n for n in sys.modules if n.split('.')[0] in "
        "('rclpy', 'rosidl_runtime_py', 'sensor_msgs', 'std_msgs', 'pinocchio'))\n"
        "print(bad)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"
