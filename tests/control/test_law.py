# SPDX-License-Identifier: Apache-2.0
"""The coordinated law without ROS, on the core's ticks: each property against physics or
Pinocchio, and the loop closed in-process around the MuJoCo simulator."""

import numpy as np
import pinocchio as pin
import pytest

from ffm_dynamics.control import (
    Gains,
    ReducedState,
    Target,
    attitude_error,
    circle_reference,
    coordinated_law,
    energy,
    potential,
)
from ffm_dynamics.core import SUGGESTED_THRESHOLDS, DynamicsCore, load_robot
from ffm_dynamics.sim import HOME_CONFIGURATIONS, Simulator
from helpers.mujoco_physics import momentum

GAINS = Gains(k_base=100.0, d_base=100.0, k_position=400.0, d_position=60.0,
              k_orientation=10.0, d_orientation=2.0, d_zeta=1.0)
NO_DAMPING = Gains(k_base=100.0, d_base=0.0, k_position=400.0, d_position=0.0,
                   k_orientation=10.0, d_orientation=0.0, d_zeta=0.0)
UNLIMITED = 1e300


@pytest.fixture(scope='module')
def panda():
    return load_robot('panda', base_mass=100.0, base_inertia=[10.0, 10.0, 10.0])


def _core(robot):
    return DynamicsCore(robot, **SUGGESTED_THRESHOLDS['panda'])


def reduced_state(tick, q, v):
    """The law's input from a core tick and the state it was computed at."""
    gamma_ext = np.vstack((tick.gamma, tick.z_a[None])) if tick.z_a.size else tick.gamma
    r_wb = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
    return ReducedState(gamma_ext, tick.m_breve, tick.c_breve, tick.c_c, tick.mu_k, tick.v_c,
                        v[3:6], tick.nu_e_oplus, tick.zeta, tick.ee_position_com,
                        tick.ee_rotation, r_wb)


def _random_state(model, rng):
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    q[3:7] = rng.normal(size=4)
    q[3:7] /= np.linalg.norm(q[3:7])
    return q, rng.normal(size=model.nv)


def _random_target(rng):
    return Target(pin.exp3(rng.normal(size=3)), rng.normal(size=3) * 0.3,
                  pin.exp3(rng.normal(size=3)), rng.normal(size=3), rng.normal(size=3))


def test_base_force_is_zero_to_round_off(panda):
    rng = np.random.default_rng(1)
    core = _core(panda)
    for _ in range(20):
        q, v = _random_state(panda.model, rng)
        tick = core.step(q, v)
        command = coordinated_law(reduced_state(tick, q, v), _random_target(rng), GAINS,
                                  feed_forward=True, effort_limit=np.full(7, UNLIMITED),
                                  base_torque_limit=UNLIMITED)
        # u[0:3] = R_cb^T f_c with f_c = 0: a sum of products whose every term is zero, so
        # the result is round-off of |u| (1e-13 relative leaves a factor 100 over 1e-15).
        assert command.base_force_residual <= 1e-13 * np.abs(command.u).max()
        # u = Gamma_ext^T w_hat is the dual of nu = Gamma_ext v: the same power.
        nu = tick.gamma_ext @ v
        assert command.u @ v == pytest.approx(command.w_hat @ nu, rel=1e-12, abs=1e-12)


def test_pose_forces_are_minus_the_gradient_of_the_potential(panda):
    # Along any motion v, dV/dt = grad V . nu_breve; with no damping and no feed-forward the
    # law's reduced force is -grad V. Central difference through pin.integrate, h = 1e-6:
    # truncation ~h^2 |V'''| ~ 1e-11 against |dV/dt| ~ 10, so 1e-7 relative has margin.
    rng = np.random.default_rng(2)
    core = _core(panda)
    h = 1e-6
    for _ in range(10):
        q, v = _random_state(panda.model, rng)
        target = _random_target(rng)
        state = reduced_state(core.step(q, v), q, v)
        command = coordinated_law(state, target, NO_DAMPING, feed_forward=False,
                                  effort_limit=np.full(7, UNLIMITED),
                                  base_torque_limit=UNLIMITED)
        ends = []
        for sign in (1.0, -1.0):
            q_moved = pin.integrate(panda.model, q, sign * h * v)
            ends.append(potential(reduced_state(core.step(q_moved, v), q_moved, v), target,
                                  NO_DAMPING))
        rate = (ends[0] - ends[1]) / (2.0 * h)
        nu_breve = np.concatenate((state.w_b, state.nu_e_oplus))
        assert -command.w_hat[3:12] @ nu_breve == pytest.approx(rate, rel=1e-7, abs=1e-7)


@pytest.mark.parametrize('angle', [0.0, 0.3, 2.0, np.pi - 1e-6, np.pi])
def test_attitude_error_is_the_quaternion_of_the_relative_rotation(angle):
    # Against Pinocchio's log: angle 2 asin |eps| and axis eps / |eps|, to round-off of the
    # matrix entries (1e-12; near a half turn the axis comes from the symmetric part).
    rng = np.random.default_rng(3)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    target = pin.exp3(rng.normal(size=3))
    eta, eps = attitude_error(target @ pin.exp3(angle * axis), target)
    assert eta >= 0.0
    assert 2.0 * np.arctan2(np.linalg.norm(eps), eta) == pytest.approx(angle, abs=1e-9)
    if angle > 0.0:
        direction = eps / np.linalg.norm(eps)
        assert abs(direction @ axis) == pytest.approx(1.0, abs=1e-9)
        if angle < np.pi:
            assert direction @ axis > 0.0


def test_torques_are_clipped_to_the_limits_and_reported(panda):
    rng = np.random.default_rng(4)
    q, v = _random_state(panda.model, rng)
    state = reduced_state(_core(panda).step(q, v), q, v)
    far = Target(state.base_rotation @ pin.exp3(np.array([1.0, 0.0, 0.0])),
                 state.ee_position + 10.0, state.ee_rotation, np.zeros(3), np.zeros(3))
    limits = panda.model.effortLimit[6:]
    command = coordinated_law(state, far, GAINS, feed_forward=False, effort_limit=limits,
                              base_torque_limit=5.0)
    assert command.clipped.any()
    assert np.all(np.abs(command.joint_torques) <= limits)
    assert np.all(np.abs(command.base_torque) <= 5.0)
    actuated = command.u[3:]
    np.testing.assert_array_equal(np.concatenate((command.base_torque, command.joint_torques))[
        ~command.clipped], actuated[~command.clipped])


def test_circle_reference_is_consistent_and_starts_at_its_start():
    start = np.array([0.1, 0.2, 0.3])
    p0, v0, _ = circle_reference(start, 0.05, 4.0, -1.0)
    np.testing.assert_array_equal(p0, start)
    np.testing.assert_array_equal(v0, 0.0)
    h = 1e-6  # central differences: truncation ~h^2, round-off ~1e-16 / h
    for t in (0.0, 0.7, 3.1):
        p, v, a = circle_reference(start, 0.05, 4.0, t)
        p_up, v_up, _ = circle_reference(start, 0.05, 4.0, t + h)
        p_dn, v_dn, _ = circle_reference(start, 0.05, 4.0, t - h) if t > 0 else (p, v, a)
        scale = 2.0 * h if t > 0 else h
        np.testing.assert_allclose((p_up - p_dn) / scale, v, atol=1e-6)
        np.testing.assert_allclose((v_up - v_dn) / scale, a, atol=1e-6)
        assert np.linalg.norm(p - (start + [0.0, 0.0, 0.05])) == pytest.approx(0.05)


def _run(robot, target_at, feed_forward, seconds, period=0.005):
    """Close the loop in-process: every ``period`` the law's torques held over the steps."""
    core, sim = _core(robot), Simulator(robot)
    sim.reset(HOME_CONFIGURATIONS['panda'])
    out = []
    for k in range(round(seconds / period)):
        q, v = sim.state()
        tick = core.step(q, v)
        state = reduced_state(tick, q, v)
        target = target_at(k * period, state)
        command = coordinated_law(state, target, GAINS, feed_forward=feed_forward,
                                  effort_limit=robot.model.effortLimit[6:],
                                  base_torque_limit=50.0)
        out.append((energy(state, target, GAINS), command, momentum(sim)[0]))
        sim.apply(command.joint_torques, command.base_torque)
        sim.step(round(period / sim.timestep))
    return out


def test_in_process_regulation_converges_with_a_passive_energy(panda):
    start = {}

    def target_at(t, state):
        if not start:
            start.update(base=state.base_rotation @ pin.exp3(np.array([0.0, 0.0, 0.05])),
                         p=state.ee_position + [0.05, 0.0, 0.0],
                         ee=state.ee_rotation @ pin.exp3(np.array([0.1, 0.0, 0.0])))
        return Target(start['base'], start['p'], start['ee'], np.zeros(3), np.zeros(3))

    out = _run(panda, target_at, feed_forward=False, seconds=10.0)
    final = out[-1][1]
    assert np.linalg.norm(final.position_error) < 1e-3
    assert 2.0 * np.arcsin(np.linalg.norm(final.orientation_error)) < 0.01
    assert 2.0 * np.arcsin(np.linalg.norm(final.base_error)) < 0.005
    energies = np.array([e for e, _, _ in out])
    # Held torques over 5 ms: the energy may rise within a step by the work of the force's
    # change over it, which is small against its fall (bounded in the DDS test precisely).
    assert energies[-1] < 1e-3 * energies[0]
    assert np.diff(energies).max() < 1e-3 * energies[0]
    linear = np.array([p for _, _, p in out])
    np.testing.assert_allclose(linear, 0.0, atol=1e-9)
