# SPDX-License-Identifier: Apache-2.0
"""MuJoCo simulation of a free-flying robot (no ROS): model, stepping, scripted motion.

ROS-free: imports MuJoCo, NumPy, Pinocchio and :mod:`ffm_dynamics.core`; never rclpy or a
message package.

Typical use::

    from ffm_dynamics.core import load_robot
    from ffm_dynamics.sim import ComputedTorqueTracker, Simulator, plan_pass
    robot = load_robot('panda', base_mass=100.0, base_inertia=[10.0, 10.0, 10.0])
    motion = plan_pass(robot, name='panda')
    sim = Simulator(robot, tracker=ComputedTorqueTracker(motion))
    sim.reset(motion.home)
    sim.step(1000)
    q, v = sim.state()  # Pinocchio's free-flyer conventions
"""

from .mjcf import MjRobot, build_mujoco, mjcf_from_model
from .simulator import Simulator
from .trajectory import (
                         HOME_CONFIGURATIONS,
                         ComputedTorqueTracker,
                         SingularityPass,
                         TakingTurns,
                         own_joints,
                         plan_pass,
                         turning_depth,
)

__all__ = [
    'ComputedTorqueTracker', 'HOME_CONFIGURATIONS', 'MjRobot', 'Simulator', 'SingularityPass',
    'TakingTurns', 'build_mujoco', 'mjcf_from_model', 'own_joints', 'plan_pass',
    'turning_depth',
]
