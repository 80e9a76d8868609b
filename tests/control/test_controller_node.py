# SPDX-License-Identifier: Apache-2.0
"""``coordinated_controller`` as a process: a bad parameter is one line and exit status 2."""

import subprocess
import sys

import pytest

pytest.importorskip('ffm_dynamics_msgs', reason='needs the built workspace (make build)')


@pytest.mark.parametrize('param, named', [
    ('ee_position_target:=[1.0, 2.0]', 'ee_position_target'),
    ('base_attitude_target:=[0.0, 0.0, 0.0, 0.0]', 'base_attitude_target'),
    ('k_base:=-1.0', 'k_base'),
])
def test_a_bad_parameter_is_one_line_and_exit_2(param, named):
    done = subprocess.run([sys.executable, '-m', 'ffm_dynamics.controller_node', '--ros-args',
                           '-p', param], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stdout + done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('coordinated_controller: ')
    assert f"'{named}'" in lines[0]
