# SPDX-License-Identifier: Apache-2.0
"""Torque commands of the simulator's ``torque`` mode: checked, held, timed out (no ROS).

A command is joint torques by joint name [N m or N] or a base torque in the base frame
[N m]. Each is held until replaced and falls to zero once ``timeout`` [s] of simulated time
has passed since it arrived. The modelled base has no thrusters: a base command with a
non-zero force is refused. A refused command leaves the one in force unchanged.

Times are integer nanoseconds of the simulator's clock (its stamps), so the same rule holds
whether the simulation runs in real time or as fast as possible.
"""

from dataclasses import dataclass

import numpy as np

__all__ = ['AppliedCommand', 'CommandError', 'CommandHold']


class CommandError(ValueError):
    """A command that is refused; ``reason`` is a short code the node counts."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class AppliedCommand:
    """What the simulator applies over its next steps."""

    joint_torques: np.ndarray
    """(n,) [N m or N], in the simulator's joint order; zero when timed out."""
    base_torque: np.ndarray
    """(3,) base frame [N m]; zero when timed out."""
    timed_out: bool
    """Either command missing or older than the timeout (that one is zero)."""
    stamp_ns: int | None
    """Oldest ``header.stamp`` of the two commands in force, None if either is missing."""


class CommandHold:
    """The joint and base commands in force for a robot with arm joints ``joint_names``."""

    def __init__(self, joint_names, timeout: float):
        self.joint_names = tuple(joint_names)
        self._index = {name: i for i, name in enumerate(self.joint_names)}
        self.timeout_ns = round(timeout * 1e9)
        self._joints = None  # (torques, stamp_ns, received_ns)
        self._base = None

    def set_joints(self, names, efforts, stamp_ns: int, now_ns: int):
        """Take joint torques by name; joints not named keep a zero torque."""
        if len(names) != len(efforts):
            raise CommandError('joint_command_shape', f'{len(names)} names but '
                               f'{len(efforts)} efforts; each named joint needs one')
        torques = np.zeros(len(self.joint_names))
        for name, effort in zip(names, efforts):
            i = self._index.get(name)
            if i is None:
                raise CommandError('joint_command_unknown_joint', f'joint {name!r} is not one '
                                   f'of {list(self.joint_names)}')
            torques[i] = effort
        if not np.isfinite(torques).all():
            raise CommandError('joint_command_nan', f'efforts not finite: {list(efforts)}')
        self._joints = (torques, stamp_ns, now_ns)

    def set_base(self, force, torque, stamp_ns: int, now_ns: int):
        """Take a base torque (base frame); a non-zero ``force`` refuses the command."""
        force = np.asarray(force, dtype=float)
        torque = np.asarray(torque, dtype=float)
        if not (np.isfinite(force).all() and np.isfinite(torque).all()):
            raise CommandError('base_command_nan', 'base wrench not finite: force '
                               f'{force.tolist()}, torque {torque.tolist()}')
        if force.any():
            raise CommandError('base_command_force', f'base force {force.tolist()} N refused:'
                               ' the base has no thrusters, only a torque can act on it')
        self._base = (torque, stamp_ns, now_ns)

    def current(self, now_ns: int) -> AppliedCommand:
        """The command to apply at simulated time ``now_ns``; each of the two falls to zero
        on its own when missing or older than the timeout."""
        held = (self._joints, self._base)
        fresh = [c is not None and now_ns - c[2] <= self.timeout_ns for c in held]
        joints = held[0][0] if fresh[0] else np.zeros(len(self.joint_names))
        base = held[1][0] if fresh[1] else np.zeros(3)
        stamp = None if None in held else min(c[1] for c in held)
        return AppliedCommand(joints, base, not all(fresh), stamp)

    def answered(self, stamp_ns: int) -> bool:
        """Whether both commands in force were computed from a state stamped ``stamp_ns``
        or later."""
        return all(c is not None and c[1] >= stamp_ns for c in (self._joints, self._base))
