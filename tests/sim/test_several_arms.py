# SPDX-License-Identifier: Apache-2.0
"""The simulator with two end effectors (baxter, tiago_pro) and with a continuous joint: the
arms' scripted turns against the core and the tracker, and a continuous joint simulated as its
angle against Pinocchio."""

import numpy as np
import pinocchio as pin
import pytest

from ffm_dynamics.core import DynamicsCore, Tier, load_robot
from ffm_dynamics.core.robot import example_urdf
from ffm_dynamics.sim import ComputedTorqueTracker, Simulator, TakingTurns, own_joints, plan_pass
from helpers.mujoco_physics import mass_matrix, momentum

from .conftest import BUS

THRESHOLDS = {'sigma_c2': 0.04, 'sigma_c3': 0.01, 'lambda_j': 0.01}
# baxter's stretch line bottoms out at sigma_G ~ 0.0066 (its elbow offset keeps the arm off
# an exact singularity): turn just above that, still below sigma_c3 (config/baxter.yaml).
SIGMA_TURN = {'baxter': 0.007, 'tiago_pro': 0.005}
# Exact model, torques held over each 1 ms step: a tracking error of order dt^2 |qddd| per
# step, about 1e-5 rad at the turns of these 4 s passes (the still joints feel the moving
# arm's reaction through the coupled inertia as much); a factor 10 of margin.
TRACKING = 1e-4


def test_own_joints_are_each_arm_without_the_shared_ones():
    # From the kinematic tree: no joint in two lists, tiago_pro's lift (joint 0) in neither.
    for name, expected in (('baxter', (range(0, 7), range(7, 14))),
                           ('tiago_pro', (range(1, 8), range(8, 15)))):
        robot = load_robot(name, **BUS)
        assert own_joints(robot) == tuple(tuple(r) for r in expected)


@pytest.mark.parametrize('name', ['baxter', 'tiago_pro'])
def test_the_arms_take_turns_toward_a_singularity_and_back(name):
    """One cycle: in turn k only arm k moves, its held sigma_min limits sigma_G at the turn,
    the core crosses the three tiers and back, and the momentum stays zero."""
    robot = load_robot(name, **BUS)
    motion = plan_pass(robot, name=name, sigma_turn=SIGMA_TURN[name], period=4.0)
    assert isinstance(motion, TakingTurns) and len(motion.passes) == 2
    sim = Simulator(robot, tracker=ComputedTorqueTracker(motion))
    sim.reset(motion.home)
    core = DynamicsCore(robot, **THRESHOLDS)
    arms = own_joints(robot)
    worst_tracking = worst_momentum = 0.0
    for k in range(2):
        tiers, limiting, still = [], set(), [j for j in range(robot.n) if j not in arms[k]]
        while sim.time < (k + 1) * motion.period - 1e-9:
            sim.step(4)
            q, v = sim.state()
            worst_tracking = max(worst_tracking,
                                 np.abs(q[7:] - motion.sample(sim.time)[0]).max())
            # The other arm and any shared joint hold home: the tracker's error alone.
            assert np.abs(q[7:][still] - motion.home[still]).max() < TRACKING
            tick = core.step(q, v)
            tiers.append(tick.tier)
            if tick.tier == Tier.FROZEN:
                limiting.add(tick.limiting_ee)
            worst_momentum = max(worst_momentum, *(np.abs(h).max() for h in momentum(sim)))
        visited = [tiers[0]] + [b for a, b in zip(tiers, tiers[1:]) if b != a]
        assert visited == [Tier.EXACT, Tier.DAMPED, Tier.FROZEN, Tier.DAMPED, Tier.EXACT], (
            k, visited)
        assert limiting == {k}
    assert worst_tracking < TRACKING
    # Internal torques only: RK4's drift, as the one-arm test_momentum.py bounds it.
    assert worst_momentum < 1e-6


def _continuous_panda():
    text = example_urdf('panda').read_text().replace(
        '<joint name="panda_joint7" type="revolute">',
        '<joint name="panda_joint7" type="continuous">')
    return load_robot(urdf_string=text, ee_frames=['panda_hand_tcp'],
                      locked_joints=['panda_finger_joint1', 'panda_finger_joint2'], **BUS)


def test_a_continuous_joint_is_simulated_as_its_angle():
    robot = _continuous_panda()
    assert robot.continuous_joints == (6,)
    sim = Simulator(robot)
    data = robot.model.createData()
    rng = np.random.default_rng(21)
    for _ in range(20):
        # Angles beyond +-pi too: the hinge has no limit, the state carries the angle itself.
        q = np.concatenate((rng.normal(size=3), rng.normal(size=4), rng.uniform(-4, 4, 7)))
        q[3:7] /= np.linalg.norm(q[3:7])
        v = rng.normal(size=13)
        sim.set_state(q, v)
        q_back, v_back = sim.state()
        np.testing.assert_allclose(q_back, q, rtol=0, atol=1e-15)
        np.testing.assert_allclose(v_back, v, rtol=0, atol=1e-14)
        q_pin = robot.pinocchio_configuration(q)
        expected = pin.crba(robot.model, data, q_pin)
        expected = np.triu(expected) + np.triu(expected, 1).T
        # Two independent assemblies of the same inertias: round-off of entries ~1-10.
        np.testing.assert_allclose(mass_matrix(sim), expected, rtol=0, atol=1e-10)


def test_a_continuous_joint_moves_as_its_revolute_twin():
    """The same torques for 1 s on the continuous and the revolute panda: the same motion,
    the continuous angle going on past pi where the revolute's would (no limits in either)."""
    twin = load_robot('panda', **BUS)
    sims = [Simulator(r) for r in (_continuous_panda(), twin)]
    home = np.array((0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 2.9))
    torques = np.array((1.0, -2.0, 0.5, 1.0, 0.3, 0.2, 0.4))
    for sim in sims:
        sim.reset(home)
        sim.apply(torques, np.zeros(3))
        sim.step(1000)
    (qa, va), (qb, vb) = (s.state() for s in sims)
    assert qa[13] > np.pi
    # The same MuJoCo model up to the joint's name: bit-for-bit physics.
    np.testing.assert_array_equal(qa, qb)
    np.testing.assert_array_equal(va, vb)
