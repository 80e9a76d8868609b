# SPDX-License-Identifier: Apache-2.0
"""The launch files, read as source (``launch`` and ``launch_ros`` are not available as wheels).

What can break without ROS 2 installed is checked: every launch file is installed, every node
it starts is an installed console script of this package, every parameter it sets is one
that node declares, the default parameter file it names is installed, its docstring's usage
line lists exactly the launch arguments it declares, each with a description, and the input
topics are remapped by launch arguments (``ros2 launch`` takes no ``--ros-args -r``).
"""

import ast
import re
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory

from ffm_dynamics.core.robot import ROBOTS
from ffm_dynamics.nodes.controller_node import CONTROLLER_NODE_PARAMETERS
from ffm_dynamics.nodes.sim_node import SIM_NODE_PARAMETERS
from ffm_dynamics.ros.params import DYNAMICS_NODE_PARAMETERS
from ffm_dynamics.runtime.launch_arguments import KINDS, ROBOT_CHOICES

SOURCE = Path(__file__).resolve().parents[2] / "ros_ws" / "src" / "ffm_dynamics" / "launch"
LAUNCH_FILES = sorted(SOURCE.glob("*.launch.py"))
# use_sim_time: every rclpy node declares it.
DECLARED = {
    "dynamics_node": {spec.name for spec in DYNAMICS_NODE_PARAMETERS} | {"use_sim_time"},
    "sim_node": {spec.name for spec in SIM_NODE_PARAMETERS} | {"use_sim_time"},
    "coordinated_controller": {spec.name for spec in CONTROLLER_NODE_PARAMETERS}
    | {"use_sim_time"},
}
# The arguments a user of each launch file has, beyond those the node needs.
ARGUMENTS = {
    "ffm_dynamics.launch.py": {"params_file", "namespace", "robot", "joint_states_topic",
                               "base_state_topic", "use_sim_time"},
    "sim_demo.launch.py": {"params_file", "robot", "joint_states_topic", "base_state_topic",
                           "use_sim_time"},
    "control_demo.launch.py": {"params_file", "robot", "circle_radius", "circle_period",
                               "feed_forward", "use_sim_time"},
}
# The nodes' relative input (dynamics_node) or output (sim_node) topics.
TOPICS = {"joint_states": "joint_states_topic", "base_state": "base_state_topic"}


def _calls(tree, name):
    return [node for node in ast.walk(tree) if isinstance(node, ast.Call)
            and getattr(node.func, "id", None) == name]


def _assigned(tree):
    """Names bound once by a plain assignment, to their values."""
    return {node.targets[0].id: node.value for node in ast.walk(tree)
            if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name)}


def _keywords(call):
    return {kw.arg: kw.value for kw in call.keywords}


# The names a launch file's f-string descriptions may format, by their values.
FORMATTED = {"ROBOT_CHOICES": ROBOT_CHOICES}


def _text(node):
    """A description: a string literal, or an f-string of literals and FORMATTED names."""
    if isinstance(node, ast.JoinedStr):
        return "".join(FORMATTED[ast.unparse(part.value)]
                       if isinstance(part, ast.FormattedValue) else ast.literal_eval(part)
                       for part in node.values)
    return ast.literal_eval(node)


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


def _configuration(node):
    """The launch argument a ``LaunchConfiguration('name')`` call reads, else None."""
    if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "LaunchConfiguration":
        return ast.literal_eval(node.args[0])
    return None


def _resolved(tree, node):
    return _assigned(tree).get(node.id, node) if isinstance(node, ast.Name) else node


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_every_argument_is_described_and_the_expected_ones_are_there(path):
    tree = ast.parse(path.read_text())
    arguments = {}
    for call in _calls(tree, "DeclareLaunchArgument"):
        description = _keywords(call).get("description")
        assert description is not None, ast.literal_eval(call.args[0])
        text = _text(description)
        arguments[ast.literal_eval(call.args[0])] = text
        assert len(text.split()) >= 3, (call.args[0], text)
    assert set(arguments) == ARGUMENTS[path.name]
    assert all(name in arguments["robot"] for name in ROBOTS), arguments["robot"]
    assert "--ros-args -r" not in ast.get_docstring(tree)


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_each_node_has_its_topics_remapped_by_the_launch_arguments(path):
    tree = ast.parse(path.read_text())
    for call in _calls(tree, "Node"):
        if "joint_states_topic" not in ARGUMENTS[path.name]:
            # A closed loop of its own (control_demo): its topics keep their names.
            assert "remappings" not in _keywords(call)
            continue
        remappings = _resolved(tree, _keywords(call)["remappings"])
        pairs = {ast.literal_eval(pair.elts[0]): _configuration(_resolved(tree, pair.elts[1]))
                 for pair in remappings.elts}
        assert pairs == TOPICS, (ast.literal_eval(_keywords(call)["executable"]), pairs)


def test_use_sim_time_reaches_the_nodes_and_in_the_demos_the_simulators_clock():
    for path in LAUNCH_FILES:
        tree = ast.parse(path.read_text())
        for call in _calls(tree, "Node"):
            executable = ast.literal_eval(_keywords(call)["executable"])
            params = _resolved(tree, _keywords(call)["parameters"])
            values = {ast.literal_eval(k): _configuration(_resolved(tree, v))
                      for d in ast.walk(params) if isinstance(d, ast.Dict)
                      for k, v in zip(d.keys, d.values)}
            key = "publish_clock" if executable == "sim_node" else "use_sim_time"
            assert values[key] == "use_sim_time", (path.name, executable, values)


def test_the_demo_node_takes_its_model_from_the_simulators_description():
    tree = ast.parse((SOURCE / "sim_demo.launch.py").read_text())
    node = next(c for c in _calls(tree, "Node")
                if ast.literal_eval(_keywords(c)["executable"]) == "dynamics_node")
    values = {ast.literal_eval(k): v for d in ast.walk(_keywords(node)["parameters"])
              if isinstance(d, ast.Dict) for k, v in zip(d.keys, d.values)}
    assert ast.literal_eval(values["robot_description_topic"]) == "/robot_description"


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_every_node_has_a_name_and_a_namespace_so_its_parameters_win_over_the_file(path):
    """launch_ros writes a ``Node``'s parameter dicts to a file of their own, under the
    node's full name when it has a name and a namespace, else under ``/**``; rclpy ranks
    ``/**`` below a node's section that a parameter file has after its ``/**`` (as
    config/ffm_dynamics.yaml has), so there the launch file's values would be lost
    (tests/nodes/test_parameter_precedence.py)."""
    for call in _calls(ast.parse(path.read_text()), "Node"):
        keywords = _keywords(call)
        assert {"name", "namespace"} <= set(keywords), ast.literal_eval(keywords["executable"])


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_the_arguments_are_checked_before_the_first_node_and_node_ends_are_handled(path):
    """``guards(CHECKED)`` (ffm_dynamics.ros.launch_guards) comes before every Node: it raises
    for an argument that cannot be taken before any node starts, and ends the launch when a
    node ends. CHECKED covers the parameter file, use_sim_time and every argument a Node's
    parameters convert (``ParameterValue(..., value_type=...)``), each with a known kind."""
    tree = ast.parse(path.read_text())
    checked = ast.literal_eval(_assigned(tree)["CHECKED"])
    assert set(checked.values()) <= set(KINDS)
    assert set(checked) <= ARGUMENTS[path.name]
    converted = {_configuration(call.args[0]) for call in _calls(tree, "ParameterValue")
                 if "value_type" in _keywords(call)}
    assert {"params_file", "use_sim_time"} | converted <= set(checked), (converted, checked)
    (description,) = _calls(tree, "LaunchDescription")
    entities = description.args[0].elts
    first_node = next(i for i, e in enumerate(entities)
                      if isinstance(e, ast.Call) and getattr(e.func, "id", None) == "Node")
    guarded = [i for i, e in enumerate(entities) if isinstance(e, ast.Starred)
               and ast.unparse(e.value) == "guards(CHECKED)"]
    assert guarded and guarded[0] < first_node, ast.unparse(description)
