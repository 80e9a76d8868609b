# SPDX-License-Identifier: Apache-2.0
"""Coordinated control of base attitude and end effectors on the reduced dynamics (no ROS).

ROS-free: imports NumPy and :mod:`ffm_dynamics.core` at most; never rclpy or a message package.
"""

from .law import (
                  Command,
                  Gains,
                  ReducedState,
                  Target,
                  attitude_error,
                  coordinated_law,
                  energy,
                  potential,
                  rotation_from_quaternion,
)
from .reference import circle_reference, circle_references

__all__ = ['Command', 'Gains', 'ReducedState', 'Target', 'attitude_error', 'circle_reference',
           'circle_references', 'coordinated_law', 'energy', 'potential',
           'rotation_from_quaternion']
