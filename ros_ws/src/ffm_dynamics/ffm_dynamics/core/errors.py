# SPDX-License-Identifier: Apache-2.0
"""Exceptions raised by the core; all are ``ValueError`` subclasses."""


class RobotConfigError(ValueError):
    """A robot description cannot be built as asked (bad source, name, frame or joint).

    ``argument`` names the argument of :func:`~ffm_dynamics.core.robot.load_robot` at fault
    (``'name'``, ``'urdf_path'``, ``'urdf_string'``, ``'ee_frames'`` or ``'ee_frame'``
    (whichever the caller gave), ``'locked_joints'``,
    ``'base_mass'``, ``'base_com'``, ``'base_inertia'``), or None when it is their mix.
    """

    argument = None

    def __init__(self, message: str, argument=None):
        super().__init__(message)
        if argument is not None:
            self.argument = argument


class UnknownRobotError(RobotConfigError):
    """The robot name is not one of :data:`ffm_dynamics.core.robot.ROBOTS`."""

    argument = 'name'


class UnknownFrameError(RobotConfigError):
    """An end-effector frame is not a frame of the model (``argument``: the keyword used)."""

    argument = 'ee_frame'


class UnknownJointError(RobotConfigError):
    """A joint to lock is not an arm joint of the model."""

    argument = 'locked_joints'


class ParameterError(ValueError):
    """A parameter value that is not allowed: the core's thresholds, or any node parameter.

    ``name`` is the parameter's name, ``value`` the rejected value (None when not known) and
    ``reason`` what is allowed; the message is the one line a user reads.
    """

    def __init__(self, name: str, value, reason: str):
        shown = '' if value is None else f'value {value!r} is not allowed: '
        super().__init__(f"parameter '{name}': {shown}{reason}")
        self.name = name
        self.value = value
        self.reason = reason


class InvalidStateError(ValueError):
    """A robot state is unusable.

    ``reason`` is a short machine-usable code: ``'shape'`` (wrong size or not numeric),
    ``'nan'`` (a NaN or an infinity), ``'quaternion'`` (zero or too far from unit norm),
    ``'range'`` (a finite value too large to compute with, see ``MAX_ABS_VALUE``).
    """

    REASONS = ('shape', 'nan', 'quaternion', 'range')

    def __init__(self, reason, message):
        super().__init__(message)
        self.reason = reason
