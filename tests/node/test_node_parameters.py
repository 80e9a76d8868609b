"""Every bad parameter stops start-up with one line naming it, and a non-zero exit."""

import pytest

from helpers.node_driver import dynamics_node_command
from helpers.processes import Process

BAD = [
    (["-p", "sigma_c3:=0.5"], "'sigma_c2'", "sigma_c3"),
    (["-p", "lambda_j:=0.0"], "'lambda_j'", "> 0"),
    (["-p", "lambda_j:=-1.0"], "'lambda_j'", "out of range"),
    (["-p", "robot:=r2d2"], "'robot'", "panda"),
    (["-p", "ee_frame:=no_such_frame"], "'ee_frame'", "panda_hand_tcp"),
    (["-p", "locked_joints:=[no_such_joint]"], "'locked_joints'", "panda_joint1"),
    (["-p", "urdf_path:=/nonexistent.urdf"], "'urdf_path'", "not found"),
    (["-p", "tick_mode:=sometimes"], "'tick_mode'", "timer"),
    (["-p", "base_inertia:=[1.0, 2.0]"], "'base_inertia'", "3 (diagonal)"),
    (["-p", "sigma_c2:=1"], "'sigma_c2'", "DOUBLE"),
    (["-p", "stale_timeout:=0.0"], "'stale_timeout'", "out of range"),
]


@pytest.mark.parametrize("args, name, allowed", BAD, ids=[b[0][1] for b in BAD])
def test_bad_parameter_fails_start_up_with_its_name(args, name, allowed):
    process = Process(dynamics_node_command(*args))
    code = process.wait(timeout=60)
    lines = [line for line in process.output.splitlines() if "parameter" in line]
    assert code != 0, process.output
    assert len(lines) == 1, process.output
    assert name in lines[0] and allowed in lines[0], lines[0]
    assert "Traceback" not in process.output
