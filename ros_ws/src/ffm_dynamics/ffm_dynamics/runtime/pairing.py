# SPDX-License-Identifier: Apache-2.0
"""The node's input rule: each joint state ticks the core with the latest base state.

Shared by the dynamics node (live, over DDS) and ``ffm-analyze`` (offline, from a bag), so
the two pair, refuse and reset identically. No ROS module here: inputs come in (the
:class:`~ffm_dynamics.runtime.inputs.JointStateInput` and
:class:`~ffm_dynamics.runtime.inputs.BaseStateInput` read from CDR bytes by
:mod:`ffm_dynamics.runtime.cdr`),
a core ``Tick`` or an error comes out; :class:`~ffm_dynamics.runtime.session.Session` counts them.

Rules, in the order applied to a joint state:

1. its joints are read by name (:class:`~ffm_dynamics.runtime.inputs.JointStateReader`);
2. a stamp older than the previous joint state's starts a new timeline: the core is reset
   and this joint state is refused (``stamp_backwards``);
3. without a valid base state yet it is not ticked (``no_base_state``: the session reports
   it as waiting for the base state, not as a wrong input);
4. the base state it pairs with is the latest received whose stamp is not after its own
   (the latest received if all are after it): a node running late, with newer base states
   already taken, still pairs it as one keeping up would, and a replayed bag gives the
   pairs of its log order (a joint state that finds the newest base state older than
   itself may first be held for the one of its stamp: ``pair_wait`` of
   :class:`~ffm_dynamics.runtime.session.Session`);
5. a base state more than ``stale_timeout`` [s] from it, either way, is stale
   (``stale_base_state``);
6. the core steps, validating the state (NaN, Inf: ``InvalidStateError``).

A base state is kept when valid (else refused, the previous ones staying in force), with the
last :data:`BASE_HISTORY` of them; one whose stamp goes backwards starts a new timeline (the
earlier ones are forgotten) and is reported.
"""

from collections import deque

import numpy as np

from ffm_dynamics.core import InvalidStateError, state_from_ros

from .inputs import BaseStateInput, InputError, JointStateInput, JointStateReader

__all__ = ['BASE_HISTORY', 'InputError', 'InputPairing', 'InvalidStateError']

#: Base states kept for pairing [messages]: 50 ms of a 1 kHz base state. However late the
#: node, it takes base and joint states alternately in their order of arrival
#: (:mod:`ffm_dynamics.ros.spin`), so a joint state's base state is among the last few taken.
BASE_HISTORY = 50


class InputPairing:
    """Pair joint states with the latest base state and step ``core`` on each pair.

    Errors: :class:`~ffm_dynamics.runtime.inputs.InputError` (``reason`` a counter name) and
    :class:`~ffm_dynamics.core.InvalidStateError` (NaN, Inf, bad quaternion), which callers
    prefix with ``base_state_`` or ``joint_state_`` when counting.
    """

    def __init__(self, core, joint_names, stale_timeout: float):
        self.core = core
        self.reader = JointStateReader(joint_names)
        self.stale_timeout = stale_timeout
        self._stale_timeout_ns = stale_timeout * 1e9
        self.bases = deque(maxlen=BASE_HISTORY)
        """``(stamp [ns], q_base, v_base)`` of the valid base states received, oldest first:
        the base's part of Pinocchio's ``q`` (position [m], quaternion xyzw; 7) and ``v``
        (twist in the base frame [m/s, rad/s]; 6)."""
        self.last_joint_stamp_ns = None
        self.tick_base = None
        """``(q_base, v_base)`` of the base state the last tick was computed with."""
        self.tick_base_stamp_ns = None
        """The stamp [ns] of the base state the last tick was computed with."""
        self.tick_positions = None
        """(n,) the arm joint positions of the last tick, in the robot's joint order."""

    def accept_base(self, base: BaseStateInput):
        """Take a base state as the one in force.

        Returns None, or an :class:`InputError` to report when its stamp went backwards (it
        is kept all the same). Raises :class:`InvalidStateError` for an unusable one, which
        is not kept.
        """
        return self.keep_base(base.stamp_ns, *state_from_ros(base.position, base.quaternion,
                                                             base.twist, (), ()))

    def keep_base(self, stamp_ns: int, q: np.ndarray, v: np.ndarray):
        """:meth:`accept_base` for a base state stamped ``stamp_ns`` [ns] whose ``q_base``
        (7) and ``v_base`` (6) are those :func:`~ffm_dynamics.core.state_from_ros` made of it
        (the compiled base reader's, :func:`ffm_dynamics.runtime.cdr.compiled_base_q_v_from_cdr`);
        returns as :meth:`accept_base`."""
        notice = None
        if self.bases and stamp_ns < self.bases[-1][0]:
            notice = InputError('stamp_backwards', 'base_state stamp went back from '
                                f'{self.bases[-1][0]} to {stamp_ns} ns: new timeline')
            self.bases.clear()
        self.bases.append((stamp_ns, q, v))
        return notice

    def tick(self, joints: JointStateInput):
        """Step the core on a joint state and the base state paired with it; return the Tick."""
        return self.core.step(*self.state(joints))

    def state(self, joints: JointStateInput) -> tuple[np.ndarray, np.ndarray]:
        """The ``(q, v)`` of a joint state and the base state paired with it (rules 1 to 5),
        for the core to step on (rule 6)."""
        q_base, v_base, positions, velocities = self.parts(joints)
        # The base part was validated when accepted; the core's step validates the whole.
        return np.concatenate((q_base, positions)), np.concatenate((v_base, velocities))

    def parts(self, joints: JointStateInput) -> tuple[np.ndarray, ...]:
        """:meth:`state` in its parts, ``(q_base (7), v_base (6), positions (n), velocities
        (n))``, for a core that puts them together itself
        (:meth:`~ffm_dynamics.core.DynamicsCore.step_cdr_parts`)."""
        positions, velocities = self.reader.read(joints)
        self.tick_positions = positions
        q_base, v_base = self.tick_base = self._base_for(joints.stamp_ns)
        return q_base, v_base, positions, velocities

    def _base_for(self, stamp_ns):
        """``(q_base, v_base)`` to pair with a joint state stamped ``stamp_ns``; refuse one
        that goes back in time or has no fresh base state."""
        last, self.last_joint_stamp_ns = self.last_joint_stamp_ns, stamp_ns
        if last is not None and stamp_ns < last:
            self.core.reset()
            raise InputError('stamp_backwards', f'joint_states stamp went back from {last} to '
                             f'{stamp_ns} ns; state reset, next message starts afresh')
        if not self.bases:
            raise InputError('no_base_state', 'no valid base_state received yet')
        base_stamp_ns, q_base, v_base = self.bases[-1]
        for candidate in reversed(self.bases):
            if candidate[0] <= stamp_ns:
                base_stamp_ns, q_base, v_base = candidate
                break
        age_ns = stamp_ns - base_stamp_ns
        if abs(age_ns) > self._stale_timeout_ns:
            raise InputError('stale_base_state', f'base_state is {age_ns * 1e-9:+.3f} s from '
                             f'the joint state (stale_timeout {self.stale_timeout} s)')
        self.tick_base_stamp_ns = base_stamp_ns
        return q_base, v_base

    def behind(self, stamp_ns) -> bool:
        """Whether the newest base state is older than a joint state stamped ``stamp_ns``
        [ns]: the one of its stamp may still be on its way (False before any base state)."""
        return bool(self.bases) and self.bases[-1][0] < stamp_ns
