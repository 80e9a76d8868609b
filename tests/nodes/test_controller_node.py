# SPDX-License-Identifier: Apache-2.0
"""``coordinated_controller``: a bad parameter is one line and exit status 2 (as a process);
the law's input read from the dynamics node's messages (in-process)."""

import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip('ffm_dynamics_msgs', reason='needs the built workspace (make build)')

from rclpy.serialization import deserialize_message  # noqa: E402

from ffm_dynamics.core import SUGGESTED_THRESHOLDS, DynamicsCore, load_robot  # noqa: E402
from ffm_dynamics.nodes.controller_node import reduced_state  # noqa: E402
from ffm_dynamics.runtime.cdr_out import OutputWriter  # noqa: E402
from ffm_dynamics_msgs.msg import ReducedDynamics, SelfMotion  # noqa: E402


@pytest.mark.parametrize('param, named', [
    ('ee_position_target:=[1.0, 2.0]', 'ee_position_target'),
    ('base_attitude_target:=[0.0, 0.0, 0.0, 0.0]', 'base_attitude_target'),
    ('k_base:=-1.0', 'k_base'),
])
def test_a_bad_parameter_is_one_line_and_exit_2(param, named):
    done = subprocess.run([sys.executable, '-m', 'ffm_dynamics.nodes.controller_node',
                           '--ros-args', '-p', param], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stdout + done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('coordinated_controller: ')
    assert f"'{named}'" in lines[0]


@pytest.mark.parametrize('name', ['panda', 'baxter'])
def test_the_law_reads_from_the_messages_what_it_reads_from_the_tick(name):
    # In-process: the dynamics node's output bytes, decoded as the controller's subscriptions
    # decode them, then the controller's reading of the messages, for one EE (r = 1) and two
    # (r = 2); float64 throughout, so equal to the tick's arrays exactly but for the
    # quaternions (rotation -> quaternion -> rotation: round-off, 1e-15).
    robot = load_robot(name, base_mass=100.0, base_inertia=[10.0, 10.0, 10.0])
    core = DynamicsCore(robot, **SUGGESTED_THRESHOLDS['panda'])
    rng = np.random.default_rng(5)
    quat = rng.normal(size=4)
    q = np.concatenate((rng.normal(size=3), quat / np.linalg.norm(quat),
                        rng.normal(size=robot.n)))
    v = rng.normal(size=6 + robot.n)
    tick = core.step(q, v)
    writer = OutputWriter(robot.joint_names, robot.base_frame)
    self_motion = deserialize_message(writer.self_motion(tick, 1), SelfMotion)
    reduced = deserialize_message(writer.reduced_dynamics(tick, 1, 'world', q[0:7], v[0:6]),
                                  ReducedDynamics)
    state = reduced_state(reduced, self_motion)
    assert state.m == robot.m
    np.testing.assert_array_equal(state.gamma_ext, tick.gamma_ext)
    for mine, theirs in (('m_breve', 'm_breve'), ('c_breve', 'c_breve'), ('c_c', 'c_c'),
                         ('v_c', 'v_c'), ('nu_e_oplus', 'nu_e_oplus'),
                         ('ee_positions', 'ee_positions_com'), ('mu_k', 'mu_k_matrix'),
                         ('zeta', 'zetas')):
        np.testing.assert_array_equal(getattr(state, mine), getattr(tick, theirs),
                                      err_msg=mine)
    np.testing.assert_array_equal(state.w_b, v[3:6])
    np.testing.assert_allclose(state.ee_rotations, tick.ee_rotations, atol=1e-15)
    r_wb = tick.gamma[0:3, 0:3]  # R_cb = R_wb
    np.testing.assert_allclose(state.base_rotation, r_wb, atol=1e-15)
