"""ament_python package robot_dynamics; also installs with pip into a plain venv."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "robot_dynamics"

setup(
    name=PACKAGE,
    version="0.1.0",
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
        "ros": ["rosbags", "matplotlib"],
        "tools": ["rosbags", "matplotlib", "sympy"],
        "sim": ["mujoco"],
    },
    zip_safe=False,
    maintainer="robot_dynamics developers",
    maintainer_email="dev@robot-dynamics.local",
    description="Feedforward joint torques with the Lagrange–Euler model: a ROS 2 node, bag tools, closed forms.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "inverse_dynamics_node = robot_dynamics.ros.node:main",
            "robot-dynamics = robot_dynamics.cli:main",
        ],
    },
)
