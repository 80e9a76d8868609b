"""Exceptions raised by the core; all are ``ValueError`` subclasses."""


class RobotConfigError(ValueError):
    """A robot description cannot be built as asked (bad source, name, frame or joint)."""


class UnknownRobotError(RobotConfigError):
    """The robot name is not one of :data:`ffm_dynamics.core.robot.ROBOTS`."""


class UnknownFrameError(RobotConfigError):
    """The end-effector frame is not a frame of the model."""


class UnknownJointError(RobotConfigError):
    """A joint to lock is not an arm joint of the model."""


class ParameterError(ValueError):
    """A :class:`~ffm_dynamics.core.dynamics.DynamicsCore` parameter is out of range.

    ``name`` is the parameter's name and ``value`` the rejected value.
    """

    def __init__(self, name, value, allowed):
        super().__init__(f'{name}={value!r} is not allowed: {allowed}')
        self.name = name
        self.value = value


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
