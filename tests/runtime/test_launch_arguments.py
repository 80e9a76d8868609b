# SPDX-License-Identifier: Apache-2.0
"""The launch files' rules (ffm_dynamics.runtime.launch_arguments), without ROS: what each
kind of argument takes, one line per argument that does not, and what a node's end tells the
launch. The launch files themselves: tests/package/test_launch_files.py (read as source)."""

import pytest

from ffm_dynamics.core.robot import ROBOTS
from ffm_dynamics.runtime.launch_arguments import (
    KINDS,
    ROBOT_CHOICES,
    exit_failure,
    problems,
)


def test_each_kind_takes_what_it_says(tmp_path):
    existing = tmp_path / "params.yaml"
    existing.write_text("{}\n")
    kinds = {"r": "number", "f": "bool", "p": "file"}
    taken = [{"r": "0.05", "f": "true", "p": str(existing)},
             {"r": "-3", "f": "False", "p": str(existing)},
             {"r": "1e-2", "f": "TRUE", "p": str(existing)}]
    for values in taken:
        assert problems(values, kinds) == [], values


def test_each_argument_not_taken_is_one_line_naming_it_and_what_is_allowed(tmp_path):
    kinds = {"circle_radius": "number", "feed_forward": "bool", "params_file": "file"}
    values = {"circle_radius": "abc", "feed_forward": "maybe",
              "params_file": str(tmp_path / "missing.yaml")}
    assert problems(values, kinds) == [
        "circle_radius:=abc: a number", "feed_forward:=maybe: true or false",
        f"params_file:={tmp_path / 'missing.yaml'}: an existing file"]
    # A folder is not a parameter file.
    assert problems({"params_file": str(tmp_path)}, {"params_file": "file"}) == [
        f"params_file:={tmp_path}: {KINDS['file']}"]
    with pytest.raises(ValueError, match="kind 'colour'"):
        problems({"x": "red"}, {"x": "colour"})


def test_a_node_that_ends_cleanly_ends_the_launch_one_that_failed_says_so():
    assert exit_failure("sim_node-1", 0) is None
    for code in (1, 2, -11):
        line = exit_failure("dynamics_node-2", code)
        assert line.startswith(f"dynamics_node-2 ended with status {code}") and "\n" not in line


def test_the_robot_choices_are_the_robots_by_name():
    assert ROBOT_CHOICES.split(", ") == list(ROBOTS)
