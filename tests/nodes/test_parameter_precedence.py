# SPDX-License-Identifier: Apache-2.0
"""Which value a node gets when a parameter file and an override both give one (docs/usage.md).

rclpy (unlike rclcpp, which ranks a node's section above ``/**`` whatever their order) ranks
the sections of all ``--params-file`` and ``-p`` arguments in the order each section first
appears, later ones winning, and within one section the last value. ``-p name:=value``
is in ``/**``: config/ffm_dynamics.yaml's ``coordinated_controller`` section, after its
``/**``, wins over it. ``-p coordinated_controller:name:=value`` is in the node's section,
and so is a launch file's dict when the ``Node`` has a name and a namespace (launch_ros
writes it to a file of its own under the node's full name, else under ``/**``;
tests/package/test_launch_files.py checks that every ``Node`` has both). The controller runs in
its own process and its value is read back over its ``get_parameters`` service.
"""

import pytest
from rcl_interfaces.srv import GetParameters
from rclpy.parameter import parameter_value_to_python

from helpers.listener import Listener
from helpers.node_driver import CONFIG
from helpers.processes import Process, python_module

TIMEOUT = 60.0  # [s] start-up of a node process (imports, the model) on a busy VM
IN_FILE = 100.0  # k_base in the coordinated_controller section of config/ffm_dynamics.yaml
GIVEN = 50.0


def _override_file(tmp_path, section):
    path = tmp_path / "override.yaml"
    path.write_text(f"{section}:\n  ros__parameters:\n    k_base: {GIVEN}\n")
    return str(path)


CASES = {
    "p_in_wildcard_loses_to_the_files_node_section": (
        lambda tmp: ["-p", f"k_base:={GIVEN}"], IN_FILE),
    "p_with_the_node_name_wins": (
        lambda tmp: ["-p", f"coordinated_controller:k_base:={GIVEN}"], GIVEN),
    "launch_dict_under_the_full_node_name_wins": (
        lambda tmp: ["--params-file", _override_file(tmp, "/coordinated_controller")], GIVEN),
    "launch_dict_under_wildcard_loses": (
        lambda tmp: ["--params-file", _override_file(tmp, "/**")], IN_FILE),
}


def _k_base(command):
    process = Process(command)
    listener = Listener("precedence_probe")
    try:
        client = listener.node.create_client(GetParameters,
                                             "/coordinated_controller/get_parameters")
        (value,) = listener.call(client, GetParameters.Request(names=["k_base"]),
                                 TIMEOUT).values
    finally:
        listener.close()
        process.stop()
    return parameter_value_to_python(value)


@pytest.mark.parametrize("case", CASES)
def test_a_file_value_is_overridden_in_the_nodes_own_section(case, tmp_path):
    arguments, expected = CASES[case]
    command = python_module("ffm_dynamics.nodes.controller_node", "--ros-args",
                            "--params-file", CONFIG, *arguments(tmp_path))
    assert _k_base(command) == expected
