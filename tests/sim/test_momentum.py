# SPDX-License-Identifier: Apache-2.0
"""Free floating with zero momentum: the initial base velocity cancels the arm's, and the
physics (internal joint torques only, RK4 at 1 ms) keeps linear and angular momentum at zero.

Momentum is measured twice, independently: by Pinocchio (computeCentroidalMomentum on the
state converted to its conventions) and by MuJoCo (subtree_linvel, subtree_angmom).
"""

import numpy as np
import pinocchio as pin

from ffm_dynamics.sim import ComputedTorqueTracker, Simulator, plan_pass
from helpers.mujoco_physics import momentum

# The figure, absolute [kg m/s, kg m^2/s]. For scale: the base's own linear momentum in
# the 5 s run reaches ~4 kg m/s (the parts move, their sum does not) and the observed drift is
# ~1e-9, RK4's local error at 1 ms during the tracker's 60 N m transient.
MOMENTUM_TOL = 1e-6


def pinocchio_momentum(robot, q, v):
    data = robot.model.createData()
    h = pin.computeCentroidalMomentum(robot.model, data, q, v)
    return h.linear.copy(), h.angular.copy()


def test_reset_gives_zero_momentum_for_any_arm_velocity(any_robot):
    rng = np.random.default_rng(11)
    sim = Simulator(any_robot)
    for _ in range(20):
        sim.reset(rng.uniform(-2.0, 2.0, any_robot.n), rng.normal(size=any_robot.n),
                  base_position=rng.normal(size=3),
                  base_quaternion_xyzw=rng.normal(size=4) / 2.0)
        q, v = sim.state()
        assert np.linalg.norm(v[0:6]) > 1e-3  # the base does move to compensate
        linear, angular = pinocchio_momentum(any_robot, q, v)
        # One 6x6 solve on a well-conditioned block: round-off only.
        assert np.abs(linear).max() < 1e-12 and np.abs(angular).max() < 1e-12
        mj_linear, mj_angular = momentum(sim)
        assert np.abs(mj_linear).max() < 1e-12 and np.abs(mj_angular).max() < 1e-12


def test_momentum_stays_zero_over_5_s_with_the_tracker_active(panda_bus):
    motion = plan_pass(panda_bus, name='panda', period=4.0)
    sim = Simulator(panda_bus, tracker=ComputedTorqueTracker(motion))
    rng = np.random.default_rng(12)
    # Start off the trajectory, moving: the tracker has real work to do.
    sim.reset(motion.home + rng.uniform(-0.2, 0.2, panda_bus.n), rng.normal(size=panda_bus.n))
    worst = 0.0
    largest_torque = 0.0
    largest_base_momentum = 0.0
    while sim.time < 5.0 - 1e-9:
        sim.step(10)
        q, v = sim.state()
        for value in (*pinocchio_momentum(panda_bus, q, v), *momentum(sim)):
            worst = max(worst, np.abs(value).max())
        largest_torque = max(largest_torque, np.abs(sim.effort).max())
        largest_base_momentum = max(
            largest_base_momentum, panda_bus.model.inertias[1].mass * np.linalg.norm(v[0:3]))
    print(f'max |momentum| over 5 s: {worst:.2e}; max torque {largest_torque:.1f} N m; '
          f'max base linear momentum {largest_base_momentum:.2f} kg m/s')
    assert largest_torque > 1.0 and largest_base_momentum > 0.1  # not a trivial run
    assert worst < MOMENTUM_TOL
