# SPDX-License-Identifier: Apache-2.0
"""Build the node's input messages from Pinocchio (q, v), independently of the node's code.

Pinocchio's free-flyer q = [p (3), quaternion x y z w (4), q_arm], v = [v_b; w_b; qdot] with
the base twist in the base frame, which is what nav_msgs/Odometry carries (child = base).
"""

import numpy as np
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState


def stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def odometry(q, v, ns: int, frame_id="world", child="panda_link0") -> Odometry:
    msg = Odometry()
    msg.header.stamp = stamp(ns)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = (float(x) for x in q[0:3])
    o.x, o.y, o.z, o.w = (float(x) for x in q[3:7])
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    lin.x, lin.y, lin.z = (float(x) for x in v[0:3])
    ang.x, ang.y, ang.z = (float(x) for x in v[3:6])
    return msg


def joint_state(names, q, v, ns: int, order=None, extra=()) -> JointState:
    """Arm joints (optionally permuted by ``order``), then ``extra`` (name, pos, vel) joints."""
    order = list(range(len(names))) if order is None else list(order)
    msg = JointState()
    msg.header.stamp = stamp(ns)
    msg.name = [names[i] for i in order] + [e[0] for e in extra]
    msg.position = [float(q[7 + i]) for i in order] + [float(e[1]) for e in extra]
    msg.velocity = [float(v[6 + i]) for i in order] + [float(e[2]) for e in extra]
    return msg


def random_states(model, count, seed, speed=0.5):
    """``count`` random (q, v) within joint limits (finite ones), fixed seed."""
    import pinocchio as pin
    rng = np.random.default_rng(seed)
    # The free flyer's translation limits are +-DBL_MAX: draw the base within a metre.
    lo = np.maximum(model.lowerPositionLimit, -1.0)
    hi = np.minimum(model.upperPositionLimit, 1.0)
    states = []
    for _ in range(count):
        q = pin.randomConfiguration(model, lo, hi)
        states.append((q, speed * rng.standard_normal(model.nv)))
    return states
