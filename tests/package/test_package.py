# SPDX-License-Identifier: Apache-2.0
"""The package travels: no link out of it, its parameter file installed from inside it, and
every runtime dependency declared in package.xml by its rosdep key."""

import ast
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

PACKAGE = Path(__file__).resolve().parents[2] / "ros_ws" / "src" / "ffm_dynamics"
# Python imports that are not ROS packages, to their rosdep keys (rosdistro's
# rosdep/python.yaml: system packages, or pip ones where Ubuntu has none).
ROSDEP_KEYS = {"numpy": "python3-numpy", "scipy": "python3-scipy",
               "matplotlib": "python3-matplotlib", "yaml": "python3-yaml",
               "pinocchio": "pinocchio", "mujoco": "python3-mujoco-pip",
               "rosbags": "python3-rosbags-pip"}
# Needed at run time, with no rosdep key: package.xml says how to install it.
WITHOUT_KEY = {"example-robot-data": "pip install example-robot-data"}


def _imports():
    """Top-level names the package's modules import (relative imports left out)."""
    names = set()
    for path in (PACKAGE / "ffm_dynamics").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and not node.level:
                names.add(node.module.split(".")[0])
    return names - set(sys.stdlib_module_names) - {"ffm_dynamics"}


def test_no_link_leads_out_of_the_package():
    for path in PACKAGE.rglob("*"):
        if path.is_symlink():
            assert path.resolve().is_relative_to(PACKAGE), f"{path} -> {path.resolve()}"


def test_the_parameter_file_is_the_packages_and_installed():
    source = PACKAGE / "config" / "ffm_dynamics.yaml"
    assert source.is_file() and not source.is_symlink()
    installed = Path(get_package_share_directory("ffm_dynamics")) / "config" / source.name
    assert installed.read_text() == source.read_text()


def test_every_runtime_import_is_an_exec_depend_by_its_rosdep_key():
    root = ElementTree.parse(PACKAGE / "package.xml").getroot()
    declared = {e.text for e in root.iter("exec_depend")}
    for name in sorted(_imports()):
        assert ROSDEP_KEYS.get(name, name) in declared, name
    text = (PACKAGE / "package.xml").read_text()
    for name, install in WITHOUT_KEY.items():
        assert name not in declared and install in text, name
