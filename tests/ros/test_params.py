# SPDX-License-Identifier: Apache-2.0
"""The parameter tables: one validator, parameter files read by rclpy, the table rows.

What rclpy itself does with a declaration (types, ranges, read-only, every parameter with a
value over the parameter services) is tested over DDS in tests/nodes/test_parameter_dump.py.
"""

import math
from pathlib import Path

import pytest
import yaml
from rclpy.parameter import Parameter

from ffm_dynamics.core.robot import TIP_RULE, example_urdf
from ffm_dynamics.nodes.controller_node import CONTROLLER_NODE_PARAMETERS
from ffm_dynamics.nodes.param_tables import TABLES
from ffm_dynamics.ros.params import (
    DYNAMICS_NODE_PARAMETERS,
    ROBOT_DEFAULT,
    ParameterError,
    check,
    check_changes,
    ee_frames_origin,
    markdown,
    name_defaults_apply,
    robot_from_values,
    values_from_file,
)

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "config" / "ffm_dynamics.yaml"
ROWS = {spec.name: spec for spec in DYNAMICS_NODE_PARAMETERS}


@pytest.mark.parametrize("node", sorted(TABLES))
def test_every_default_is_allowed_by_its_own_row_and_names_are_unique(node):
    table = TABLES[node]
    assert len({spec.name for spec in table}) == len(table)
    for spec in table:
        assert check(spec, spec.default) == spec.default, spec.name


@pytest.mark.parametrize("node", sorted(TABLES))
def test_the_generated_table_says_what_each_row_says(node):
    lines = markdown(TABLES[node]).splitlines()[2:]
    assert len(lines) == len(TABLES[node])
    for spec, line in zip(TABLES[node], lines):
        cells = [c.strip() for c in line.strip("|").split(" | ")]
        assert cells[0] == f"`{spec.name}`" and cells[1] == spec.type.name.lower()
        assert cells[4] == ("yes" if spec.read_only else "no")
        if spec.range is not None:
            assert cells[3] == f"[{spec.range[0]}, {spec.range[1]}]"


REFUSALS = [
    ("sigma_c2", 1, "a value of type double"),
    ("sigma_c2", math.nan, "a finite number"),
    ("stale_timeout", 0.0, "out of range"),
    ("thread_priority", 120, "out of range"),
    ("tick_mode", "sometimes", "one of joint_state, timer"),
    ("base_com", (0.0, 1.0), "3 numbers"),
    ("base_inertia", (1.0, 2.0), "3 (diagonal) or 9"),
    ("locked_joints", ("default", "panda_joint1"), "alone"),
    ("locked_joints", ("",), "[none] locks none"),
    ("locked_joints", None, "[none] locks none"),
]


@pytest.mark.parametrize("name, value, allowed", REFUSALS,
                         ids=[f"{r[0]}={r[1]!r}" for r in REFUSALS])
def test_a_refused_value_names_its_parameter_and_what_is_allowed(name, value, allowed):
    with pytest.raises(ParameterError) as info:
        check(ROWS[name], value)
    assert info.value.name == name and allowed in info.value.reason
    assert str(info.value).startswith(f"parameter '{name}': ")


ARRAY_REFUSALS = [
    ("sim_node", "base_orientation", (0.0, 0.0, 0.0, 0.0), "non-zero quaternion"),
    ("sim_node", "base_orientation", (0.0, 0.0, 1.0), "non-zero quaternion"),
    ("sim_node", "com_velocity", (0.0, math.inf, 0.0), "3 finite numbers"),
    ("coordinated_controller", "base_attitude_target", (0.0, 0.0, 0.0, 0.0), "[nan] to hold"),
    ("coordinated_controller", "ee_position_target", (1.0, 2.0), "[nan] to hold"),
    ("coordinated_controller", "ee_orientation_target", (math.nan, 0.0, 0.0, 1.0),
     "[nan] to hold"),
]


@pytest.mark.parametrize("node, name, value, allowed", ARRAY_REFUSALS,
                         ids=[f"{r[1]}={r[2]!r}" for r in ARRAY_REFUSALS])
def test_the_sim_and_controller_array_rules_name_what_is_allowed(node, name, value, allowed):
    row = next(spec for spec in TABLES[node] if spec.name == name)
    with pytest.raises(ParameterError) as info:
        check(row, value)
    assert info.value.name == name and allowed in info.value.reason


def test_the_config_file_s_controller_section_is_allowed():
    values = values_from_file(CONFIG, "coordinated_controller", CONTROLLER_NODE_PARAMETERS)
    given = yaml.safe_load(CONFIG.read_text())["coordinated_controller"]["ros__parameters"]
    assert all(values[name] == value for name, value in given.items())


def test_run_time_changes_get_the_start_up_verdict():
    refused = check_changes(DYNAMICS_NODE_PARAMETERS, [Parameter("lambda_j", value=math.inf)])
    assert not refused.successful and refused.reason.startswith("parameter 'lambda_j'")
    allowed = check_changes(DYNAMICS_NODE_PARAMETERS, [Parameter("lambda_j", value=0.02)])
    assert allowed.successful


def _params_file(tmp_path, sections):
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(sections))
    return path


def test_the_config_file_gives_its_values_and_the_defaults_fill_in(tmp_path):
    values = values_from_file(CONFIG, "ffm_dynamics", DYNAMICS_NODE_PARAMETERS)
    given = yaml.safe_load(CONFIG.read_text())["/**"]["ros__parameters"]
    for name, value in given.items():
        assert values[name] == (tuple(value) if isinstance(value, list) else value), name
    partial = _params_file(tmp_path, {"/**": {"ros__parameters": {"sigma_c2": 0.05}}})
    values = values_from_file(partial, "ffm_dynamics", DYNAMICS_NODE_PARAMETERS)
    assert values["sigma_c2"] == 0.05
    assert values["locked_joints"] == ROBOT_DEFAULT and values["tick_rate"] == 500.0


def test_the_node_s_own_section_overrides_the_wildcard_and_others_do_not_apply(tmp_path):
    path = _params_file(tmp_path, {
        "/**": {"ros__parameters": {"sigma_c2": 0.05, "tick_rate": 100.0}},
        "ffm_dynamics": {"ros__parameters": {"sigma_c2": 0.06}},
        "sim_node": {"ros__parameters": {"tick_rate": 7.0}}})
    values = values_from_file(path, "ffm_dynamics", DYNAMICS_NODE_PARAMETERS)
    assert (values["sigma_c2"], values["tick_rate"]) == (0.06, 100.0)


@pytest.mark.parametrize("entry, name", [({"sigma_c2": 1}, "sigma_c2"),
                                         ({"tick_mode": "sometimes"}, "tick_mode"),
                                         ({"locked_joints": []}, "locked_joints")])
def test_a_bad_value_in_a_file_is_refused_by_name(tmp_path, entry, name):
    path = _params_file(tmp_path, {"/**": {"ros__parameters": entry}})
    with pytest.raises(ParameterError) as info:
        values_from_file(path, "ffm_dynamics", DYNAMICS_NODE_PARAMETERS)
    assert info.value.name == name


def test_a_file_without_the_node_s_section_is_not_a_parameter_file_for_it(tmp_path):
    path = _params_file(tmp_path, {"sim_node": {"ros__parameters": {"robot": "ur5"}}})
    with pytest.raises(ValueError, match="no section"):
        values_from_file(path, "ffm_dynamics", DYNAMICS_NODE_PARAMETERS)


@pytest.mark.parametrize("locked, arm_joints", [(("default",), 7), (("none",), 9),
                                                (("panda_joint7", "panda_finger_joint1",
                                                  "panda_finger_joint2"), 6)])
def test_locked_joints_sentinels(locked, arm_joints):
    """The panda has 7 arm joints and 2 fingers; its default locks the fingers."""
    values = {spec.name: spec.default for spec in DYNAMICS_NODE_PARAMETERS}
    values["locked_joints"] = locked
    assert robot_from_values(values).n == arm_joints


@pytest.mark.parametrize("name, value", [
    ("ee_frames", ("no_such_frame",)), ("locked_joints", ("no_such_joint",)),
    ("urdf_path", "/nonexistent.urdf"), ("robot_description", "<robot"),
    ("base_inertia", (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0))])
def test_a_robot_the_core_cannot_build_is_refused_naming_the_parameter(name, value):
    values = {spec.name: spec.default for spec in DYNAMICS_NODE_PARAMETERS}
    values[name] = value
    with pytest.raises(ParameterError) as info:
        robot_from_values(values)
    assert info.value.name == name


def _defaults(**changes):
    values = {spec.name: spec.default for spec in DYNAMICS_NODE_PARAMETERS}
    values.update(changes)
    return values


def test_a_robot_s_name_defaults_apply_only_to_that_robot():
    """With ``robot`` left at panda, a description received of another robot locks none of
    the panda's fingers and takes the tip of its chain; a description of the panda (its URDF
    robot name) takes the panda's defaults, as the simulator's does."""
    values = _defaults()
    xarm7 = robot_from_values(values, example_urdf("xarm7").read_text())
    assert xarm7.ee_frames == ("link_eef",) and xarm7.n == 7
    assert not name_defaults_apply(values, example_urdf("xarm7").read_text())
    assert ee_frames_origin(values, example_urdf("xarm7").read_text()) == TIP_RULE
    panda = robot_from_values(values, example_urdf("panda").read_text())
    assert panda.ee_frames == ("panda_hand_tcp",) and panda.n == 7
    assert ee_frames_origin(values) == "the defaults of robot 'panda'"
    baxter = robot_from_values(_defaults(robot="baxter"), example_urdf("baxter").read_text())
    assert baxter.ee_frames == ("left_gripper", "right_gripper") and baxter.n == 14


def test_where_the_tips_do_not_decide_one_line_lists_the_candidates():
    """The ur5's last link carries two frames side by side (ee_link, tool0); the panda's
    unlocked fingers make two tips that seven joints cannot serve."""
    for urdf, words in ((example_urdf("ur5"), ("candidate frames: ee_link, tool0",)),
                        (example_urdf("panda"), ("2 tips", "need 12 arm joints", "has 9"))):
        with pytest.raises(ParameterError) as info:
            robot_from_values(_defaults(urdf_path=str(urdf)))
        assert info.value.name == "ee_frames"
        assert all(w in str(info.value) for w in words) and "\n" not in str(info.value)
    picked = robot_from_values(_defaults(urdf_path=str(example_urdf("ur5")),
                                         ee_frames=("tool0",)))
    assert picked.ee_frames == ("tool0",)
