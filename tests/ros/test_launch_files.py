"""The launch files, read as source (``launch`` and ``launch_ros`` are not available as wheels).

What can break without ROS 2 installed is checked: every launch file is installed, every node
it starts is an installed console script of this package, every parameter it sets is one
that node declares, the default parameter file it names is installed, and its docstring's
usage line lists exactly the launch arguments it declares.
"""

import ast
import re
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory

from ffm_dynamics.controller_node import PARAMETERS as CONTROLLER_PARAMETERS
from ffm_dynamics.params import DYNAMICS_PARAMETERS, ROBOT_PARAMETERS
from ffm_dynamics.sim_node import PARAMETERS as SIM_PARAMETERS

SOURCE = Path(__file__).resolve().parents[2] / "ros_ws" / "src" / "ffm_dynamics" / "launch"
LAUNCH_FILES = sorted(SOURCE.glob("*.launch.py"))
DECLARED = {
    "dynamics_node": {row[0] for row in ROBOT_PARAMETERS + DYNAMICS_PARAMETERS},
    "sim_node": {row[0] for row in ROBOT_PARAMETERS + SIM_PARAMETERS},
    "coordinated_controller": {row[0] for row in ROBOT_PARAMETERS + CONTROLLER_PARAMETERS},
}


def _calls(tree, name):
    return [node for node in ast.walk(tree) if isinstance(node, ast.Call)
            and getattr(node.func, "id", None) == name]


def _assigned(tree):
    """Names bound once by a plain assignment, to their values."""
    return {node.targets[0].id: node.value for node in ast.walk(tree)
            if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name)}


def _keywords(call):
    return {kw.arg: kw.value for kw in call.keywords}


def test_there_are_launch_files_and_all_are_installed():
    assert {p.name for p in LAUNCH_FILES} >= {"ffm_dynamics.launch.py", "sim_demo.launch.py"}
    installed = Path(get_package_share_directory("ffm_dynamics")) / "launch"
    for path in LAUNCH_FILES:
        assert (installed / path.name).read_text() == path.read_text()


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_nodes_are_installed_console_scripts_given_parameters_they_declare(path):
    tree = ast.parse(path.read_text())
    nodes = _calls(tree, "Node")
    assert nodes
    lib = Path(get_package_prefix("ffm_dynamics")) / "lib" / "ffm_dynamics"
    for call in nodes:
        kw = _keywords(call)
        assert ast.literal_eval(kw["package"]) == "ffm_dynamics"
        executable = ast.literal_eval(kw["executable"])
        assert (lib / executable).is_file(), executable
        params = kw["parameters"]
        if isinstance(params, ast.Name):  # a list built once for several nodes
            params = _assigned(tree)[params.id]
        names = [ast.literal_eval(key) for node in ast.walk(params)
                 if isinstance(node, ast.Dict) for key in node.keys]
        assert names and set(names) <= DECLARED[executable], (executable, names)


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_the_default_parameter_file_is_installed_and_the_usage_line_is_true(path):
    text = path.read_text()
    tree = ast.parse(text)
    share = Path(get_package_share_directory("ffm_dynamics"))
    for call in _calls(tree, "PathJoinSubstitution"):
        parts = [ast.literal_eval(e) for e in call.args[0].elts[1:]]
        assert (share.joinpath(*parts)).is_file(), parts
    declared = {ast.literal_eval(call.args[0]) for call in _calls(tree, "DeclareLaunchArgument")}
    usage = ast.get_docstring(tree).split("\n\n")[1]
    assert f"ros2 launch ffm_dynamics {path.name}" in usage
    assert set(re.findall(r"\[(\w+):=", usage)) == declared
