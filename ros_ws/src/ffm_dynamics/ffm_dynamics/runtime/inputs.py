# SPDX-License-Identifier: Apache-2.0
"""The node's decoded inputs and the joint-name matching rule; no ROS module here.

Conventions (REP 103, SI units): a base state's pose is the base in the world frame
(``frame_id``) and its twist is in the base frame, which is Pinocchio's free-flyer velocity.
The inputs are read from CDR bytes by :mod:`ffm_dynamics.runtime.cdr`.
"""

from dataclasses import dataclass

import numpy as np

__all__ = ['BaseStateInput', 'InputError', 'JointStateInput', 'JointStateReader']


class InputError(ValueError):
    """An input message that cannot be used; ``reason`` is a short code counted by the node."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True, slots=True)
class JointStateInput:
    """What the node uses of a ``sensor_msgs/JointState``: names and float64 arrays (those
    of the message, or, read by :class:`~ffm_dynamics.runtime.cdr.CompiledJointStateReader`,
    the robot's arm joints alone, ``name`` the reader's very ``joint_names``)."""

    stamp_ns: int
    """``header.stamp`` [ns]."""
    name: tuple
    position: np.ndarray
    """[rad or m], one per name (unchecked here: :class:`JointStateReader` checks); a
    continuous joint's is its angle [rad], any real number (the core takes it as it is)."""
    velocity: np.ndarray
    """[rad/s or m/s]."""


@dataclass(frozen=True, slots=True)
class BaseStateInput:
    """What the node uses of a ``nav_msgs/Odometry`` base state."""

    stamp_ns: int
    """``header.stamp`` [ns]."""
    frame_id: str
    """The world frame the pose is in."""
    position: np.ndarray
    """(3,) base origin in ``frame_id`` [m]."""
    quaternion: np.ndarray
    """(4,) base orientation in ``frame_id``, x y z w."""
    twist: np.ndarray
    """(6,) ``[linear; angular]`` in the base frame (``child_frame_id``) [m/s, rad/s]."""


class JointStateReader:
    """Pick the arm's joints out of joint states by name.

    Joints may come in any order and extra joints are ignored; the index map is cached for
    the last name list seen, so a publisher that keeps its order costs one comparison.
    """

    def __init__(self, joint_names):
        self.joint_names = tuple(joint_names)
        self._names = None
        self._index = None

    def index_for(self, names: tuple) -> np.ndarray:
        """The position in ``names`` of each of :attr:`joint_names`; raises
        :class:`InputError` when one is missing or a name repeats."""
        if names != self._names:
            lookup = {name: i for i, name in enumerate(names)}
            missing = [name for name in self.joint_names if name not in lookup]
            if missing:
                raise InputError(
                    'joint_state_missing_joint',
                    f'joint_states lacks joint(s) {missing}; expected {list(self.joint_names)}'
                    f', got {list(names)}')
            if len(lookup) != len(names):
                raise InputError('joint_state_shape', f'joint_states repeats a name: {names}')
            self._index = np.fromiter((lookup[n] for n in self.joint_names), dtype=np.intp)
            self._names = names
        return self._index

    def read(self, joints: JointStateInput) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(positions, velocities)`` of the arm joints [rad, rad/s] in model order.

        Raises :class:`InputError` for missing joints or arrays whose lengths do not match
        ``name``; NaN and infinities are left to the core's state validation.
        """
        count = len(joints.name)
        if len(joints.position) != count or len(joints.velocity) != count:
            raise InputError(
                'joint_state_shape',
                f'joint_states has {count} names, {len(joints.position)} positions and '
                f'{len(joints.velocity)} velocities; position and velocity must match name')
        if joints.name is self.joint_names:
            # Already picked in model order (runtime.cdr.CompiledJointStateReader).
            return joints.position, joints.velocity
        index = self.index_for(joints.name)
        return joints.position[index], joints.velocity[index]
