# SPDX-License-Identifier: Apache-2.0
"""Names in a node's own section of a parameter file that the node does not declare."""

from ffm_dynamics.ros.params import DYNAMICS_NODE_PARAMETERS, params_files, unknown_parameters

DECLARED = [spec.name for spec in DYNAMICS_NODE_PARAMETERS] + ["use_sim_time"]


def _file(tmp_path, text, name="params.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_params_files_are_those_of_the_ros_arguments_in_order():
    argv = ["dynamics_node", "--params-file", "not_ros.yaml", "--ros-args", "-p", "a:=1",
            "--params-file", "one.yaml", "-r", "x:=y", "--", "--params-file", "app.yaml",
            "--ros-args", "--params-file", "two.yaml"]
    assert params_files(argv) == ["one.yaml", "two.yaml"]
    assert params_files(["dynamics_node", "--ros-args", "--params-file"]) == []


def test_a_typo_in_the_nodes_section_is_named_with_the_closest_declared_name(tmp_path):
    path = _file(tmp_path, "ffm_dynamics:\n  ros__parameters:\n    sigma_c22: 0.05\n"
                           "    sigma_c3: 0.01\n")
    (unknown,) = unknown_parameters([path], "/ffm_dynamics", DECLARED)
    assert (unknown.name, unknown.path, unknown.section, unknown.closest) == \
        ("sigma_c22", path, "ffm_dynamics", "sigma_c2")
    assert str(unknown) == (f"unknown parameter 'sigma_c22' in section ffm_dynamics of {path}, "
                            "ignored: did you mean 'sigma_c2'?")


def test_only_the_nodes_own_sections_are_read_each_name_once(tmp_path):
    """``/**`` of a file shared by several nodes holds the others' parameters: not typos."""
    first = _file(tmp_path, "/**:\n  ros__parameters:\n    k_base: 1.0\n"
                            "/ffm_dynamics:\n  ros__parameters:\n    tick_rat: 100.0\n"
                            "    markers:\n      rate: 1.0\n"
                            "sim_node:\n  ros__parameters:\n    sigma_c22: 1.0\n", "a.yaml")
    second = _file(tmp_path, "/ns/ffm_dynamics:\n  ros__parameters:\n    executer: lean\n"
                             "ffm_dynamics:\n  ros__parameters:\n    tick_rat: 200.0\n"
                             "    use_sim_time: true\n", "b.yaml")
    found = unknown_parameters([first, second], "/ffm_dynamics", DECLARED)
    assert [(u.name, u.path, u.closest) for u in found] == [
        ("tick_rat", first, "tick_rate"), ("markers.rate", first, "markers_rate")]
    (namespaced,) = unknown_parameters([second], "/ns/ffm_dynamics", DECLARED)
    assert (namespaced.name, namespaced.closest) == ("executer", "executor")


def test_a_qos_override_is_known_once_rclpy_has_declared_it(tmp_path):
    """The history, depth and reliability overrides of a node's topics are declared by rclpy
    (ffm_dynamics.ros.qos_overrides); an override of another policy is ignored: unknown."""
    path = _file(tmp_path, "ffm_dynamics:\n  ros__parameters:\n    qos_overrides:\n"
                           "      /joint_states:\n        subscription:\n"
                           "          depth: 10\n          durability: transient_local\n")
    declared = [*DECLARED, *(f"qos_overrides./joint_states.subscription.{policy}"
                             for policy in ("history", "depth", "reliability"))]
    # The overrides are read apart, once the topics are made (warn_unknown, overrides).
    assert unknown_parameters([path], "/ffm_dynamics", DECLARED) == []
    (unknown,) = unknown_parameters([path], "/ffm_dynamics", declared, overrides=True)
    assert unknown.name == "qos_overrides./joint_states.subscription.durability"
    assert unknown.closest and unknown.closest.startswith("qos_overrides./joint_states.")


def test_a_name_close_to_none_says_so_and_an_unreadable_file_is_left_to_rcl(tmp_path):
    path = _file(tmp_path, "ffm_dynamics:\n  ros__parameters:\n    zzzz: 1\n")
    (unknown,) = unknown_parameters([path, str(tmp_path / "missing.yaml"),
                                     _file(tmp_path, "[not, sections]", "list.yaml")],
                                    "/ffm_dynamics", DECLARED)
    assert unknown.closest is None and "no declared parameter is close to it" in str(unknown)
