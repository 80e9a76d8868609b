# SPDX-License-Identifier: Apache-2.0
"""ament_python package ffm_dynamics: the core library, the nodes, launch files, tools."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "ffm_dynamics"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="ffm_dynamics maintainers",
    maintainer_email="maintainers@ffm-dynamics.dev",
    description="Reduced dynamics of a free-flying manipulator in real time.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "dynamics_node = ffm_dynamics.nodes.dynamics_node:main",
            "sim_node = ffm_dynamics.nodes.sim_node:main",
            "coordinated_controller = ffm_dynamics.nodes.controller_node:main",
            "ffm-replay = ffm_dynamics.bag.replay:main",
            "ffm-record = ffm_dynamics.bag.record:main",
            "ffm-analyze = ffm_dynamics.bag.analyze:main",
        ],
    },
)
