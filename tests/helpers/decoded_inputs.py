# SPDX-License-Identifier: Apache-2.0
"""Decoded inputs (ffm_dynamics.runtime.inputs) built from Pinocchio (q, v), for in-process
tests."""

import numpy as np
import pinocchio as pin

from ffm_dynamics.runtime.inputs import BaseStateInput, JointStateInput

MS = 1_000_000
T0 = 1_000_000_000


def state(robot, q4=-1.5, base_x=0.0, base_vx=0.0):
    """A panda state: elbow ``q4`` [rad] sets the tier (-1.5 exact, -0.2 damped, 0 frozen)."""
    q = pin.neutral(robot.model)
    q[0] = base_x
    q[7:] = [0.0, 0.0, 0.0, q4, 0.0, 1.5, 0.8]
    v = np.linspace(-0.3, 0.3, robot.model.nv)
    v[0] = base_vx
    return q, v


def base_input(q, v, ns, frame_id="world") -> BaseStateInput:
    """The base part of Pinocchio's (q, v) as the node reads it from a nav_msgs/Odometry."""
    return BaseStateInput(ns, frame_id, q[0:3].copy(), q[3:7].copy(), v[0:6].copy())


def joint_input(robot, q, v, ns, order=None, extra=()) -> JointStateInput:
    """The arm part as a sensor_msgs/JointState: joints permuted by ``order``, then ``extra``
    ``(name, position, velocity)`` joints."""
    order = list(range(robot.n)) if order is None else list(order)
    names = tuple(robot.joint_names[i] for i in order) + tuple(e[0] for e in extra)
    position = np.array([q[7 + i] for i in order] + [e[1] for e in extra])
    velocity = np.array([v[6 + i] for i in order] + [e[2] for e in extra])
    return JointStateInput(ns, names, position, velocity)
