# SPDX-License-Identifier: Apache-2.0
"""Torque mode without ROS: the command rule, and what the applied torques do physically."""

import numpy as np
import pinocchio as pin
import pytest

from ffm_dynamics.sim import HOME_CONFIGURATIONS, Simulator
from ffm_dynamics.sim.commands import CommandError, CommandHold
from helpers.mujoco_physics import com_velocity, momentum

JOINTS = ('a', 'b', 'c')
MS = 1_000_000


def test_joint_torques_by_name_are_held_until_the_timeout():
    hold = CommandHold(JOINTS, timeout=0.05)
    hold.set_joints(('c', 'a'), (3.0, 1.0), stamp_ns=0, now_ns=0)
    hold.set_base((0.0, 0.0, 0.0), (0.1, 0.2, 0.3), stamp_ns=0, now_ns=0)
    applied = hold.current(50 * MS)
    np.testing.assert_array_equal(applied.joint_torques, (1.0, 0.0, 3.0))
    np.testing.assert_array_equal(applied.base_torque, (0.1, 0.2, 0.3))
    assert not applied.timed_out and applied.stamp_ns == 0
    late = hold.current(51 * MS)
    assert late.timed_out
    np.testing.assert_array_equal(late.joint_torques, 0.0)
    np.testing.assert_array_equal(late.base_torque, 0.0)


def test_each_command_times_out_on_its_own():
    hold = CommandHold(JOINTS, timeout=0.05)
    hold.set_joints(JOINTS, (1.0, 2.0, 3.0), stamp_ns=0, now_ns=0)
    hold.set_base((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), stamp_ns=40 * MS, now_ns=40 * MS)
    applied = hold.current(60 * MS)
    assert applied.timed_out
    np.testing.assert_array_equal(applied.joint_torques, 0.0)
    np.testing.assert_array_equal(applied.base_torque, (1.0, 0.0, 0.0))


def test_no_command_yet_is_zero_and_timed_out():
    applied = CommandHold(JOINTS, timeout=0.05).current(0)
    assert applied.timed_out and applied.stamp_ns is None
    np.testing.assert_array_equal(applied.joint_torques, 0.0)


@pytest.mark.parametrize('names, efforts, reason', [
    (('a', 'x'), (1.0, 2.0), 'joint_command_unknown_joint'),
    (('a', 'b'), (1.0,), 'joint_command_shape'),
    (('a',), (float('nan'),), 'joint_command_nan'),
])
def test_bad_joint_commands_are_refused_and_the_previous_one_stays(names, efforts, reason):
    hold = CommandHold(JOINTS, timeout=1.0)
    hold.set_joints(('b',), (5.0,), stamp_ns=0, now_ns=0)
    with pytest.raises(CommandError) as info:
        hold.set_joints(names, efforts, stamp_ns=MS, now_ns=MS)
    assert info.value.reason == reason
    hold.set_base((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), stamp_ns=0, now_ns=0)
    np.testing.assert_array_equal(hold.current(MS).joint_torques, (0.0, 5.0, 0.0))


def test_a_base_force_is_refused():
    hold = CommandHold(JOINTS, timeout=1.0)
    with pytest.raises(CommandError) as info:
        hold.set_base((0.0, 1e-9, 0.0), (1.0, 0.0, 0.0), stamp_ns=0, now_ns=0)
    assert info.value.reason == 'base_command_force'
    with pytest.raises(CommandError) as info:
        hold.set_base((0.0, 0.0, 0.0), (float('inf'), 0.0, 0.0), stamp_ns=0, now_ns=0)
    assert info.value.reason == 'base_command_nan'


def test_answered_needs_both_commands_from_that_state_or_later():
    hold = CommandHold(JOINTS, timeout=1.0)
    hold.set_joints(JOINTS, (0.0, 0.0, 0.0), stamp_ns=10, now_ns=10)
    assert not hold.answered(10)
    hold.set_base((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), stamp_ns=10, now_ns=10)
    assert hold.answered(10) and not hold.answered(11)


def _tilted(sim):
    quat = np.array([0.1, -0.2, 0.3, 0.9])
    sim.reset(HOME_CONFIGURATIONS['panda'], base_quaternion_xyzw=quat / np.linalg.norm(quat))
    return sim


def test_a_base_torque_changes_angular_momentum_at_r_wb_tau_and_no_linear_momentum(panda_bus):
    # A couple on the base: dL/dt = R_wb tau_b about every point, momentum p stays zero.
    # RK4 at 1 ms integrates the rigid-body motion to ~1e-12; R_wb turns during the 0.1 s,
    # so the torque is compared with its time average, taken by steps of 1 ms.
    sim = _tilted(Simulator(panda_bus))
    tau_b = np.array([0.3, -0.5, 0.2])
    sim.apply(np.zeros(sim.n), tau_b)
    expected = np.zeros(3)
    for _ in range(100):
        q, _ = sim.state()
        r_before = _rotation(q)
        sim.step()
        r_after = _rotation(sim.state()[0])
        expected += 0.5 * (r_before + r_after) @ tau_b * sim.timestep
    linear, angular = momentum(sim)
    # Trapezoid rule over the rotation: error ~ (w dt)^2 / 12 per step, w ~ 0.005 rad/s.
    np.testing.assert_allclose(angular, expected, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(linear, 0.0, atol=1e-12)


def test_joint_torques_are_internal_momentum_stays_zero(panda_bus):
    # Internal torques: total momentum conserved. With 0.2 N m the wrist reaches ~6 rad/s in
    # 0.2 s and RK4 at 1 ms keeps the momentum at ~1e-13 (its error grows as the speed^5:
    # 1 N m, 30 rad/s gives 1e-10), so 1e-11 is RK4's error with margin, not a loose bound.
    sim = _tilted(Simulator(panda_bus))
    sim.apply(np.linspace(-0.2, 0.2, sim.n), np.zeros(3))
    sim.step(200)
    linear, angular = momentum(sim)
    _, v = sim.state()
    assert np.abs(v[6:]).max() > 0.1  # the arm did move
    np.testing.assert_allclose(linear, 0.0, atol=1e-11)
    np.testing.assert_allclose(angular, 0.0, atol=1e-11)


def _rotation(q):
    return pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()


def test_reset_gives_the_com_velocity_asked_and_no_angular_momentum(panda_bus):
    # One 6x6 solve on a well-conditioned block: round-off of momenta ~100 kg m/s.
    sim = Simulator(panda_bus)
    v_c = np.array([0.01, -0.02, 0.03])
    quat = np.array([0.1, 0.2, 0.3, 0.9])
    sim.reset(HOME_CONFIGURATIONS['panda'], base_quaternion_xyzw=quat / np.linalg.norm(quat),
              com_velocity=v_c)
    linear, angular = momentum(sim)
    np.testing.assert_allclose(com_velocity(sim), v_c, rtol=1e-12)
    np.testing.assert_allclose(linear, sim.total_mass() * v_c, rtol=1e-12)
    np.testing.assert_allclose(angular, 0.0, atol=1e-12)
