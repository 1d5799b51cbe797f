# SPDX-License-Identifier: Apache-2.0
"""ament_python packaging: `colcon build` puts the executables in lib/railslip/ so that
`ros2 run railslip <exe>` finds them, and registers the package in the ament index.

Everything under config/ (subfolders included: config/suite/), launch/ and security/ is installed to
share/railslip/ with the same relative layout, so that the installed `suite` finds every scenario
and `ros2 launch railslip <file>` finds the launch files."""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "railslip"


def tree(folder: str) -> list[tuple[str, list[str]]]:
    """(share/railslip/<dir>, [files]) for every directory under ``folder``, recursively."""
    out = []
    for directory in sorted({p.parent for p in Path(folder).rglob("*")
                             if p.is_file() and "__pycache__" not in p.parts}):
        files = sorted(str(p) for p in directory.iterdir() if p.is_file())
        if files:
            out.append((f"share/{PACKAGE}/{directory.as_posix()}", files))
    return out


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["railslip_control*", "railslip_sim*", "railslip_msgs_py*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        *tree("config"),
        *tree("launch"),
        *tree("security"),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="railslip developers",
    maintainer_email="railslip@example.com",
    description="Adaptive wheel-slip control for railway traction drives (ROS 2 Jazzy)",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "controller = railslip_control.ros.controller_node:main",
            "simulator = railslip_sim.ros.simulator_node:main",
            "closed_loop = railslip_sim.ros.dds_experiment:main",
            "closed_loop_four_axle = railslip_sim.ros.four_axle_experiment:main",
            "offline_experiment = railslip_sim.scenarios.experiment:main",
            "recorder = railslip_msgs_py.ros.recorder_node:main",
            "play = railslip_msgs_py.ros.player_node:main",
            "evaluate = railslip_sim.evaluation.bag_evaluation:evaluate_main",
            "rerun = railslip_sim.ros.bag_rerun:rerun_main",
            "fit_adhesion = railslip_sim.tools.fit_adhesion:main",
            "suite = railslip_sim.evaluation.suite:main",
            "sweep = railslip_sim.evaluation.sweep:main",
            "closed_loop_can = railslip_sim.ros.can_experiment:main",
            "can_gateway = railslip_msgs_py.ros.can_gateway_node:main",
            "can_drive_sim = railslip_sim.gateways.can_drive_ecu:main",
            "ros2_control_adapter = railslip_msgs_py.ros.ros2_control_adapter:main",
        ],
    },
)
