# SPDX-License-Identifier: Apache-2.0
"""The coordinated law without ROS, on the core's ticks: each property against physics or
Pinocchio, for one end effector (the panda, r = 1) and two (baxter, r = 2), and the loop
closed in-process around the MuJoCo simulator."""

import numpy as np
import pinocchio as pin
import pytest

from ffm_dynamics.control import (
    Gains,
    ReducedState,
    Target,
    attitude_error,
    circle_reference,
    circle_references,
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


BUS = {'base_mass': 100.0, 'base_inertia': [10.0, 10.0, 10.0]}
ROBOTS = ('panda', 'baxter')


@pytest.fixture(scope='module', params=ROBOTS)
def robot(request):
    """The panda (m 1, r 1) and baxter (m 2, r 2) on a 100 kg bus."""
    return request.param, load_robot(request.param, **BUS)


def _core(robot):
    return DynamicsCore(robot, **SUGGESTED_THRESHOLDS['panda'])


def reduced_state(tick, q, v):
    """The law's input from a core tick and the state it was computed at."""
    r_wb = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
    return ReducedState(tick.gamma_ext, tick.m_breve, tick.c_breve, tick.c_c,
                        tick.mu_k_matrix, tick.v_c, v[3:6], tick.nu_e_oplus, tick.zetas,
                        tick.ee_positions_com, tick.ee_rotations, r_wb)


def _random_state(model, rng):
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    q[3:7] = rng.normal(size=4)
    q[3:7] /= np.linalg.norm(q[3:7])
    return q, rng.normal(size=model.nv)


def _random_target(rng, m):
    return Target(pin.exp3(rng.normal(size=3)), rng.normal(size=(m, 3)) * 0.3,
                  np.array([pin.exp3(rng.normal(size=3)) for _ in range(m)]),
                  rng.normal(size=(m, 3)), rng.normal(size=(m, 3)))


def test_base_force_is_zero_to_round_off(robot):
    _, robot = robot
    rng = np.random.default_rng(1)
    core = _core(robot)
    for _ in range(20):
        q, v = _random_state(robot.model, rng)
        tick = core.step(q, v)
        command = coordinated_law(reduced_state(tick, q, v), _random_target(rng, robot.m),
                                  GAINS, feed_forward=True,
                                  effort_limit=np.full(robot.n, UNLIMITED),
                                  base_torque_limit=UNLIMITED)
        # u[0:3] = R_cb^T f_c with f_c = 0: a sum of products whose every term is zero, so
        # the result is round-off of |u| (1e-13 relative leaves a factor 100 over 1e-15).
        assert command.base_force_residual <= 1e-13 * np.abs(command.u).max()
        # u = Gamma_ext^T w_hat is the dual of nu = Gamma_ext v: the same power.
        nu = tick.gamma_ext @ v
        assert command.u @ v == pytest.approx(command.w_hat @ nu, rel=1e-12, abs=1e-12)


def test_pose_forces_are_minus_the_gradient_of_the_potential(robot):
    # Along any motion v, dV/dt = grad V . nu_breve; with no damping and no feed-forward the
    # law's reduced force is -grad V. Central difference through pin.integrate, h = 1e-6:
    # truncation ~h^2 |V'''| ~ 1e-11 against |dV/dt| ~ 10, so 1e-7 relative has margin.
    _, robot = robot
    rng = np.random.default_rng(2)
    core = _core(robot)
    h = 1e-6
    size = 3 + 6 * robot.m
    for _ in range(10):
        q, v = _random_state(robot.model, rng)
        target = _random_target(rng, robot.m)
        state = reduced_state(core.step(q, v), q, v)
        command = coordinated_law(state, target, NO_DAMPING, feed_forward=False,
                                  effort_limit=np.full(robot.n, UNLIMITED),
                                  base_torque_limit=UNLIMITED)
        ends = []
        for sign in (1.0, -1.0):
            q_moved = pin.integrate(robot.model, q, sign * h * v)
            ends.append(potential(reduced_state(core.step(q_moved, v), q_moved, v), target,
                                  NO_DAMPING))
        rate = (ends[0] - ends[1]) / (2.0 * h)
        nu_breve = np.concatenate((state.w_b, state.nu_e_oplus))
        assert -command.w_hat[3:3 + size] @ nu_breve == pytest.approx(rate, rel=1e-7, abs=1e-7)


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


def test_torques_are_clipped_to_the_limits_and_reported(robot):
    _, robot = robot
    rng = np.random.default_rng(4)
    q, v = _random_state(robot.model, rng)
    state = reduced_state(_core(robot).step(q, v), q, v)
    still = np.zeros((robot.m, 3))
    far = Target(state.base_rotation @ pin.exp3(np.array([1.0, 0.0, 0.0])),
                 state.ee_positions + 10.0, state.ee_rotations, still, still)
    limits = robot.model.effortLimit[6:]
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


def test_mirrored_circles_are_mirror_images_in_y():
    # Each EE's circle is circle_reference about its own start; odd EEs mirrored in y.
    starts = np.array([[0.3, 0.4, 0.1], [0.3, -0.4, 0.1]])
    for t in (-1.0, 0.0, 0.9, 2.2):
        p, v, a = circle_references(starts, 0.05, 4.0, t)
        for i, start in enumerate(starts):
            mirror = np.array([1.0, -1.0 if i else 1.0, 1.0])
            single = circle_reference(start, 0.05, 4.0, t)
            np.testing.assert_allclose(p[i] - start, mirror * (single[0] - start), atol=1e-15)
            np.testing.assert_allclose(v[i], mirror * single[1], atol=1e-15)
            np.testing.assert_allclose(a[i], mirror * single[2], atol=1e-15)


def test_every_self_motion_speed_is_damped():
    """Baxter (r = 2) moving in its self-motion alone, v = K_hat zeta_0, at its target pose:
    the law's only reduced force is -d_zeta zeta_0 and its power u . v = -d_zeta |zeta_0|^2,
    for each of the r speeds and any combination."""
    robot = load_robot('baxter', **BUS)
    core = _core(robot)
    q = np.concatenate((np.zeros(6), [1.0], HOME_CONFIGURATIONS['baxter']))
    basis = core.step(q, np.zeros(robot.model.nv)).k_basis
    for zeta_0 in ([1.0, 0.0], [0.0, 1.0], [0.3, -0.7]):
        zeta_0 = np.array(zeta_0)
        v = basis @ zeta_0
        core.reset()
        tick = core.step(q, v)
        state = reduced_state(tick, q, v)
        # Z_a^T K_hat = I: the ruler reads the speeds back (round-off of a 14-term sum).
        np.testing.assert_allclose(tick.zetas, zeta_0, atol=1e-12)
        at_rest = np.zeros((2, 3))
        command = coordinated_law(
            state, Target(state.base_rotation, state.ee_positions, state.ee_rotations,
                          at_rest, at_rest), GAINS, feed_forward=False,
            effort_limit=np.full(robot.n, UNLIMITED), base_torque_limit=UNLIMITED)
        # Gamma K_hat = 0: no pose speed, so no damping of it; no pose error either.
        np.testing.assert_allclose(command.w_hat[:18], 0.0, atol=1e-12)
        np.testing.assert_allclose(command.w_hat[18:], -GAINS.d_zeta * zeta_0, atol=1e-12)
        assert command.u @ v == pytest.approx(-GAINS.d_zeta * zeta_0 @ zeta_0, rel=1e-10)


def _run(name, robot, target_at, feed_forward, seconds, period=0.005):
    """Close the loop in-process: every ``period`` the law's torques held over the steps."""
    core, sim = _core(robot), Simulator(robot)
    sim.reset(HOME_CONFIGURATIONS[name])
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


def test_in_process_regulation_converges_with_a_passive_energy(robot):
    name, robot = robot
    start = {}
    still = np.zeros((robot.m, 3))

    def target_at(t, state):
        if not start:
            start.update(base=state.base_rotation @ pin.exp3(np.array([0.0, 0.0, 0.05])),
                         p=state.ee_positions + [0.05, 0.0, 0.0],
                         ee=np.array([r @ pin.exp3(np.array([0.1, 0.0, 0.0]))
                                      for r in state.ee_rotations]))
        return Target(start['base'], start['p'], start['ee'], still, still)

    out = _run(name, robot, target_at, feed_forward=False, seconds=10.0)
    final = out[-1][1]
    assert np.linalg.norm(final.position_error, axis=1).max() < 1e-3
    assert 2.0 * np.arcsin(np.linalg.norm(final.orientation_error, axis=1).max()) < 0.01
    assert 2.0 * np.arcsin(np.linalg.norm(final.base_error)) < 0.005
    energies = np.array([e for e, _, _ in out])
    # Held torques over 5 ms: the energy may rise within a step by the work of the force's
    # change over it, which is small against its fall (bounded in the DDS test precisely).
    assert energies[-1] < 1e-3 * energies[0]
    assert np.diff(energies).max() < 1e-3 * energies[0]
    linear = np.array([p for _, _, p in out])
    np.testing.assert_allclose(linear, 0.0, atol=1e-9)


def test_in_process_circles_track_better_with_the_feed_forward():
    """Baxter, a 4 cm circle with each hand about the CoM in 4 s: the feed-forward's
    M_breve a_r + C_breve nu_r + C_c v_c cancels what the PD alone lags by."""
    robot = load_robot('baxter', **BUS)
    errors = {}
    for feed_forward in (False, True):
        start = {}

        def target_at(t, state):
            if not start:
                start.update(base=state.base_rotation, p=state.ee_positions.copy(),
                             ee=state.ee_rotations.copy())
            p, v, a = circle_references(start['p'], 0.04, 4.0, t - 0.5)
            return Target(start['base'], p, start['ee'], v, a)

        out = _run('baxter', robot, target_at, feed_forward=feed_forward, seconds=4.5)
        errors[feed_forward] = max(np.linalg.norm(c.position_error, axis=1).max()
                                   for _, c, _ in out[len(out) // 2:])
    print(f'largest EE position error over the second half: {errors}')
    # PD alone lags by about |a_r| m_eff / k_p (~1 cm here); the feed-forward leaves what
    # the 5 ms held torques and the damping of the orientation miss: several times less.
    assert errors[True] < 0.3 * errors[False]
