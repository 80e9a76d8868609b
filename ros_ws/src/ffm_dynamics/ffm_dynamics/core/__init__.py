# SPDX-License-Identifier: Apache-2.0
"""The coupled dynamics core: NumPy, SciPy, Pinocchio and the compiled tick only (no ROS).

The bottom layer: imports nothing else of the package, and never rclpy or a message package.

The tick is the extension module ``ffm_dynamics_core_cpp`` (C++ against Pinocchio);
:mod:`ffm_dynamics.core.reference` is its NumPy reference.

Typical use::

    from ffm_dynamics.core import DynamicsCore, load_robot, SUGGESTED_THRESHOLDS
    robot = load_robot('panda', base_mass=100.0, base_inertia=[10.0, 10.0, 10.0])
    core = DynamicsCore(robot, **SUGGESTED_THRESHOLDS['panda'])
    tick = core.step(q, v)
    print(tick.sigma_g, tick.tier.name)
"""

from .dynamics import SUGGESTED_THRESHOLDS, DynamicsCore, Tick
from .errors import (
                     InvalidStateError,
                     ParameterError,
                     RobotConfigError,
                     UnknownFrameError,
                     UnknownJointError,
                     UnknownRobotError,
)
from .robot import ROBOTS, RobotDescription, load_robot
from .state import QUATERNION_NORM_TOLERANCE, state_from_ros
from .tiers import Tier

__all__ = [
    'DynamicsCore', 'InvalidStateError', 'ParameterError', 'QUATERNION_NORM_TOLERANCE',
    'RobotConfigError', 'RobotDescription', 'ROBOTS', 'SUGGESTED_THRESHOLDS', 'Tick', 'Tier',
    'UnknownFrameError', 'UnknownJointError', 'UnknownRobotError', 'load_robot',
    'state_from_ros',
]
