"""ament_python package robot_dynamics; also installs with pip into a plain venv."""

import re
import subprocess
import sys
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup
from setuptools.command.develop import develop
from setuptools.command.install import install

PACKAGE = "robot_dynamics"
# One version, in robot_dynamics/__init__.py (package.xml states it too; a test checks that they agree).
VERSION = re.search(
    r'^__version__ = "([^"]+)"', Path(__file__).with_name(PACKAGE).joinpath("__init__.py").read_text(), re.M
).group(1)
# The bag writer's bulk paths are checked against this rosbags release; any other one works, message by message.
ROSBAGS = "rosbags==0.11.9"


def warm_numba_cache(where: str) -> None:
    """Compile the kernels of the package just installed at `where` into numba's disk cache (robot_dynamics.warm),
    so that the node's first start does not compile them. A failure leaves the compiling to that first start."""
    subprocess.run([sys.executable, "-m", "robot_dynamics.warm"], cwd=where, check=False)


class InstallAndWarm(install):
    def run(self) -> None:
        super().run()
        warm_numba_cache(self.install_lib)


class DevelopAndWarm(develop):  # colcon build --symlink-install
    def run(self) -> None:
        super().run()
        warm_numba_cache(self.install_dir)


setup(
    name=PACKAGE,
    version=VERSION,
    packages=find_packages(exclude=["test", "test.*", "bench"]),
    package_data={PACKAGE: ["config/*.yaml", "config/*.urdf"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml") + glob("config/*.urdf"))),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.launch.py"))),
    ],
    python_requires=">=3.10",
    install_requires=["numpy", "numba", "PyYAML"],
    extras_require={
        "ros": [ROSBAGS, "ruamel.yaml.clib", "matplotlib"],
        "tools": [ROSBAGS, "ruamel.yaml.clib", "matplotlib", "sympy"],
        "sim": ["mujoco"],
    },
    zip_safe=False,
    cmdclass={"install": InstallAndWarm, "develop": DevelopAndWarm},
    maintainer="robot_dynamics developers",
    maintainer_email="dev@robot-dynamics.local",
    description="Feedforward joint torques with the Lagrange–Euler model: a ROS 2 node, bag tools, closed forms.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "inverse_dynamics_node = robot_dynamics.ros.executable:main",
            "robot-dynamics = robot_dynamics.cli:main",
        ],
    },
)
